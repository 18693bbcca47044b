"""Kinds of gesture-choice mistake found on the second held-out set's development tales
(opinions taken for thinking, a thing as the agent of a motion, a sound taken for an act,
an exhortation taken for a call, "could not help", speech tags before a colon, kinds of
looking, not knowing what to do, a refusal said, an invitation), each checked on sentences of our own with the same
words kept where the scene has the act."""

from __future__ import annotations

import pytest

from narrob_agent.narrate import Annotator
from narrob_agent.narrate.gestures import choose


@pytest.fixture(scope="module")
def library_annotator(builtin_kb):
    return Annotator(builtin_kb.labels())


def _all(annotator, text: str) -> list[str]:
    return [t.gesture for tags in choose(annotator.annotate_text(text)) for t in tags]


@pytest.mark.parametrize("text, gone", [
    ("'I think the miller is a rogue,' said the cat.", "ThinkGesture"),
    ("The queen thought the dress very ugly.", "ThinkGesture"),
    ("The path led the children deep into the wood.", "FollowGesture"),
    ("In the night the two brothers heard a terrible cry.", "CryGesture"),
    ("'Come, eat this bread before it gets cold,' said the baker.", "ComeHereGesture"),
    ("As she kissed the baby, the mother cried that she was happy.", "CryGesture"),
    ("The giant cried in a voice like thunder: 'Who is there?'", "CryGesture"),
    ("These were the finest songs that had ever been heard in the land.", "HearGesture"),
    ("The queen invited the tailor to sit at her table.", "ComeHereGesture"),
    ("The mother followed the ship with her eyes until it was gone.", "FollowGesture"),
    ("'I cannot get up,' said the old man.", "NoGesture"),
    ("'Will you not stay with us?' asked the dwarfs.", "NoGesture"),
])
def test_kinds_of_false_positive_remove_the_gesture(library_annotator, text, gone):
    got = _all(library_annotator, text)
    assert gone not in got, got


@pytest.mark.parametrize("text, kept", [
    ("The miller sat by the fire and thought about his three sons.", "ThinkGesture"),
    ("He thought he would rest under the tree for an hour.", "ThinkGesture"),
    ("The old shepherd led the children deep into the wood.", "FollowGesture"),
    ("The girl began to cry bitterly.", "CryGesture"),
    ("'Come here and sit by me,' said the grandmother.", "ComeHereGesture"),
    ("The boy knocked at the door and called: 'Let me in!'", "KnockGesture"),
    ("The shepherd heard a sweet tune in the valley.", "HearGesture"),
    ("The soldier could not help staring at the golden bird.", "LookGesture"),
    ("Then the old wolf glared at the three little pigs.", "LookGesture"),
    ("The poor tailor did not know what to do.", "ShrugGesture"),
    ("The king invited all the people of the town to the feast.", "ComeHereGesture"),
    ("The old shepherd followed the children into the wood.", "FollowGesture"),
    ("'We will not open the gate,' cried the soldiers.", "NoGesture"),
    ("'I shall not marry him,' said the princess.", "NoGesture"),
    ("'Thou art tired,' said the fairy; 'go and look under the bed.'", "LookGesture"),
    ("The children were so happy that they danced with joy.", "CheerGesture"),
    ("The old servant conducted the guests to the great hall.", "FollowGesture"),
])
def test_the_same_words_in_the_scene_keep_the_gesture(library_annotator, text, kept):
    got = _all(library_annotator, text)
    assert kept in got, got


def test_a_sense_of_leading_needs_a_person_taken_somewhere(library_annotator):
    assert "FollowGesture" not in _all(library_annotator, "The old servant conducted the business of the house.")
    assert "FollowGesture" not in _all(library_annotator, "The miller took the sack to the mill.")


def test_not_knowing_a_fact_or_a_person_is_no_shrug(library_annotator):
    for text in ("The king did not know the old beggar.", "She did not know that the wolf was wicked."):
        assert "ShrugGesture" not in _all(library_annotator, text), text
