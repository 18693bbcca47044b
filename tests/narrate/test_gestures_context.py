"""Gesture choice in context, on the built-in library's labels: word sense, negation,
ceasing, commands, similes, titles, and variety across a story."""

from __future__ import annotations

import pytest

from narrob_agent.narrate import Annotator
from narrob_agent.narrate.gestures import ChoiceConfig, choose


@pytest.fixture(scope="module")
def library_annotator(builtin_kb):
    return Annotator(builtin_kb.labels())


def _performed(annotator, text: str) -> list[list[str]]:
    anns = annotator.annotate_text(text)
    return [[t.gesture for t in tags] for tags in choose(anns)]


def _all(annotator, text: str) -> list[str]:
    return [g for tags in _performed(annotator, text) for g in tags]


@pytest.mark.parametrize("text", [
    "Pip stopped crying, and soon she smiled.",
    "The girl ceased to weep.",
    "When he stopped and looked around, the road was empty.",
])
def test_what_is_ceased_gives_no_gesture_and_no_stop(library_annotator, text):
    got = _all(library_annotator, text)
    assert "StopGesture" not in got and "CryGesture" not in got, got


@pytest.mark.parametrize("text, gone", [
    ("Sam was waiting by the gate.", "StopGesture"),
    ("Nobody was angry at the storm any more; they sang songs.", "ThunderGesture"),
    ("She did not weep.", "CryGesture"),
    ("There was no more crying in the house.", "CryGesture"),
    ("Gretel ran like lightning to Hansel.", "ThunderGesture"),
    ("She never heard the bell.", "HearGesture"),
    ("She heard that the king was coming.", "HearGesture"),
    ("There lay the old woman, looking very strange.", "LookGesture"),
])
def test_negation_aspect_simile_and_sense_remove_the_gesture(library_annotator, text, gone):
    assert gone not in _all(library_annotator, text)


def test_cry_weeps_or_shouts_by_its_frame(library_annotator):
    assert "CryGesture" in _all(library_annotator, "Then she began to cry, and knew not what to do.")
    assert "CryGesture" in _all(library_annotator, "The little girl cried bitterly all night.")
    for shout in ("'Milo is lost!' he cried.", "'Grandmother!' cried the little one.",
                  "A little voice cried out and said: 'Open the door!'"):
        assert "CryGesture" not in _all(library_annotator, shout), shout


@pytest.mark.parametrize("text, gesture", [
    ("The old man raised his hand.", "RaiseHandGesture"),
    ("Look! There is the castle on the hill.", "LookGesture"),
    ("Knock, knock, knock!", "KnockGesture"),
    ("The wolf knocked at the door.", "KnockGesture"),
    ("'Stop!' cried the guard.", "StopGesture"),
    ("'Wait a little,' said Hansel.", "StopGesture"),
    ("She heard a strange noise at the window.", "HearGesture"),
    ("The wolf thought to himself: 'What a tender young creature!'", "ThinkGesture"),
])
def test_new_and_repaired_triggers(library_annotator, text, gesture):
    assert gesture in _all(library_annotator, text)


def test_no_gesture_on_a_title(library_annotator):
    text = "The Storm at Greywater Castle\n\nThe thunder rolled over the castle all night."
    assert _performed(library_annotator, text) == [[], ["ThunderGesture"]]


def test_variety_not_the_same_gesture_within_a_few_sentences(library_annotator):
    text = ("The thunder rolled over the hills. A loud thunder shook the windows. The wind blew. "
            "The rain fell. Then thunder came back.")
    got = _performed(library_annotator, text)
    assert got[0] == ["ThunderGesture"] and got[1] == [] and got[4] == ["ThunderGesture"]
    # A refrain repeats itself, so its gesture may come back at once.
    refrain = "'What big ears you have!' 'What big eyes you have!'"
    assert _all(library_annotator, refrain).count("BigGesture") == 2


def test_two_gestures_in_a_long_sentence_one_in_a_short(library_annotator):
    long = ("The wolf knocked at the door of the little house, and when nobody answered "
            "he thought for a long while about what he should do next.")
    assert _performed(library_annotator, long) == [["KnockGesture", "ThinkGesture"]]
    one = _performed(library_annotator, "The wolf knocked and thought.")
    assert len(one[0]) == 1
    assert _performed(library_annotator, long) != [] and choose([], ChoiceConfig()) == []


# Each kind of false positive found over the 12 labelled tales, on sentences of our own; the
# gesture is removed where the kind applies and kept in the nearest sentence where it does not.
@pytest.mark.parametrize("text, gone", [
    # Negation reaches through "without", a negative prepositional object and into the
    # complement of a negated verb.
    ("She walked home without weeping.", "CryGesture"),
    ("He paid for the bread without thinking of the price.", "ThinkGesture"),
    ("The giant listened to nobody.", "HearGesture"),
    ("The miller did not want to weep.", "CryGesture"),
    # Not in the scene: a counterfactual, a condition, an indirect question, backstory.
    ("She would have wept, but the fairy came.", "CryGesture"),
    ("Who could have thought it?", "ThinkGesture"),
    ("If the soldier knocks, open the door.", "KnockGesture"),
    ("The queen asked whether the boy had knocked.", "KnockGesture"),
    ("The old servant, who had wept for his master for seven years, drove the coach.", "CryGesture"),
    ("The fisherman told his wife that the old man had knocked at the window.", "KnockGesture"),
    # Word sense: a plural label ("tears") is a thing, not the verb "tear"; weeping needs
    # someone to weep; a participle describing a noun; a linking verb with an adjective the
    # tagger took for an adverb; words heard as counsel, not as a sound.
    ("The wolves tore the sheep apart.", "CryGesture"),
    ("The wind cried in the chimney all night.", "CryGesture"),
    ("They met a boy leading a donkey.", "FollowGesture"),
    ("The children looked so pretty in their new clothes.", "LookGesture"),
    ("When the prince heard this wise counsel, he set off at once.", "HearGesture"),
    # "cried for" an act or a feeling is calling out; a gathering of people has no size the
    # hands show; a relative clause on anyone at all tells what is generally so.
    ("The drowning man cried for help.", "CryGesture"),
    ("The children cried for joy when their father came home.", "CryGesture"),
    ("A large crowd stood before the palace.", "BigGesture"),
    ("Anyone who knocked at the gate was given bread.", "KnockGesture"),
    # An infinitive on the predicate of a thing: nobody in the scene looks.
    ("The castle was a sight to behold.", "LookGesture"),
    ("The sea was terrible to look at.", "LookGesture"),
    # A verb of contact that strikes (a phrasal verb WordNet knows, a person struck) is no
    # knock; a verb of motion with an abstract object goes nowhere.
    ("The soldier knocked the giant on the head.", "KnockGesture"),
    ("The wind knocked down the old fence.", "KnockGesture"),
    ("They led a merry life together.", "FollowGesture"),
    # A verb of perception with "like" says what something resembles.
    ("He looked like a king in his new coat.", "LookGesture"),
    # A label word that is part of a name.
    ("Little Claus and Big Claus lived in one village.", "BigGesture"),
    ("Then Big Claus went to the market.", "BigGesture"),
    # A weather verb said of a person is a figure of speech.
    ("The giant thundered at his servants.", "ThunderGesture"),
    ("She stormed out of the room.", "ThunderGesture"),
])
def test_kinds_of_false_positive_remove_the_gesture(library_annotator, text, gone):
    assert gone not in _all(library_annotator, text)


@pytest.mark.parametrize("text, kept", [
    ("When the wolf had knocked three times, the door opened.", "KnockGesture"),
    ("The girl said no, she had seen nothing.", "NoGesture"),
    ("Tears ran down her cheeks.", "CryGesture"),
    ("The child cried in the chimney all night.", "CryGesture"),
    ("The boy led the donkey to the market.", "FollowGesture"),
    ("The prince heard a knocking at the gate.", "HearGesture"),
    ("She began to weep, for she did not know the way.", "CryGesture"),
    ("The girl cried for her mother all night.", "CryGesture"),
    ("Gretel wept for joy.", "CryGesture"),
    ("A large stone stood before the palace.", "BigGesture"),
    ("The beggar who knocked at the gate was given bread.", "KnockGesture"),
    ("He was able to follow them.", "FollowGesture"),
    ("The prince knocked at the door three times.", "KnockGesture"),
    ("The shepherd led the sheep into the valley.", "FollowGesture"),
    ("He followed the sound until he came to a cave.", "FollowGesture"),
    ("He looked at the king in his new coat.", "LookGesture"),
    ("Then the big dog went to the market.", "BigGesture"),
    ("It thundered all night.", "ThunderGesture"),
    ("The storm raged over the sea.", "ThunderGesture"),
])
def test_the_same_words_in_the_scene_keep_the_gesture(library_annotator, text, kept):
    assert kept in _all(library_annotator, text)
