"""Real users' phrasings (issue 10's "weaker" part): long polite requests, fillers around a
title, questions about a story's gestures and moods, an age in number words (misspelt
too), follow-ups by a thing's kind, story controls while telling and when no story is
told, and two sentences answered as one.

The rephraser and the names are tested on their own; the controls and the whole path on
the real S-AIML and the built-in knowledge base (the engine, without a robot). Every
sentence here is phrased differently from the examples in kb/aiml/intents.txt and from the
issue's quotes."""

from __future__ import annotations

import re

import pytest

from narrob_agent.dialogue.discourse import Lexicon
from narrob_agent.dialogue.engine import DialogueEngine, one_answer
from narrob_agent.dialogue.names import age, extract, number
from narrob_agent.dialogue.rephrase import Rephraser

ROWS = [
    ("Story", "The Kitten Who Got Lost", "", ""), ("Story", "Mira and the Magic Shoe", "", ""),
    ("Story", "The Storm at Greywater Castle", "", ""),
    ("Character", "Milo the kitten", "The Kitten Who Got Lost", "m"),
    ("Character", "Mira", "Mira and the Magic Shoe", "f"),
    ("Character", "the Queen", "Mira and the Magic Shoe", "f"),
    ("Character", "Princess Rowan", "The Storm at Greywater Castle", "f"),
    ("Character", "the old owl", "The Kitten Who Got Lost", "m"),
    ("Object", "the red ribbon", "The Kitten Who Got Lost", ""),
    ("Gesture", "cry", "CryGesture", ""),
]
KITTEN, SHOE, STORM = "The Kitten Who Got Lost", "Mira and the Magic Shoe", "The Storm at Greywater Castle"


@pytest.fixture(scope="module")
def rephraser():
    return Rephraser(Lexicon(ROWS), wordnet=None)


def _first(rephraser, text, memory=None, state="global"):
    out = rephraser.rewrite(text, memory or {}, state)
    return out[0].text if out else ""


@pytest.mark.parametrize("text, title", [
    ("alright, would you be kind enough to read the pupils the story with the princess", STORM),
    ("so could you possibly tell my little group the tale of the kitten", KITTEN),
    ("i was wondering if you could tell everyone the shoe story now", SHOE),
    ("we would like you to read us the one about Mira", SHOE),
    ("can we hear the castle one please", STORM),
    ("tell the boys and girls the kiten one", KITTEN),          # a misspelt title word
    ("read the lost kitten story to the whole class", KITTEN),  # the audience after "to"
])
def test_polite_requests_with_an_addressee_name_the_story(rephraser, text, title):
    assert _first(rephraser, text) == f"tell story {title}"


@pytest.mark.parametrize("text, title", [
    ("the greywater one then", STORM), ("that kitten one pls", KITTEN), ("the magic shoe one again", SHOE),
])
def test_fillers_around_a_title_are_not_part_of_it(rephraser, text, title):
    assert _first(rephraser, text, state="choosing_story") == f"tell story {title}"


@pytest.mark.parametrize("text", ["tell me about Mira", "tell me a joke", "do you know any songs",
                                  "make me laugh", "tell it again", "the weather is nice then"])
def test_other_requests_are_left_alone(rephraser, text):
    assert [r for r in rephraser.rewrite(text, {}, "global") if r.first] == []


def test_a_story_request_without_a_title_is_the_plain_request(rephraser):
    assert _first(rephraser, "hey could you maybe read us something") == "tell me a story"


@pytest.mark.parametrize("text, canonical", [
    # The story as the user named it when those are its title's words (the reply echoes
    # them), else its title.
    ("which moves do you make during the castle story?", "which gestures does the castle story use"),
    ("what sort of feelings does the kitten tale have", "what is the mood of the kitten tale"),
    ("list the places of the shoe story", "what places are in the shoe story"),
    ("where is the greywater story set", "where does the greywater story take place"),
    ("how long would the storm story take", "how long is the storm story"),
    ("what lesson does the shoe story teach", "what is the moral of the shoe story"),
    ("which gestures go with the kiten story", f"which gestures does {KITTEN} use"),
])
def test_questions_about_a_story_ask_for_that_property(rephraser, text, canonical):
    assert _first(rephraser, text) == canonical


def test_a_property_question_about_it_means_the_last_story(rephraser):
    assert _first(rephraser, "what emotions are there in it", {"last_story": SHOE}) == f"what is the mood of {SHOE}"
    assert _first(rephraser, "which characters are in it", {"last_story": SHOE}) == "who are the characters"



def test_questions_about_every_story_or_without_a_story_are_no_one_storys_property(rephraser):
    assert _first(rephraser, "is the cry gesture used in any of your stories") == "which stories use the cry gesture"
    assert _first(rephraser, "what gestures do you know") == ""
    assert _first(rephraser, "what does the cry gesture mean") == ""



def test_show_requests_name_the_gesture_after_the_sentence_as_said(rephraser):
    out = rephraser.rewrite("could you do the crying one for us", {}, "global")
    assert [(r.text, r.first) for r in out] == [("show me the cry gesture", False)]


def test_nothing_is_rewritten_while_the_robot_waits_for_an_answer(rephraser):
    assert rephraser.rewrite("tell the class the storm story", {}, "labelling") == []


# -- ages -------------------------------------------------------------------------------
@pytest.mark.parametrize("word, digits", [("6", "6"), ("six", "6"), ("sixx", "6"), ("sevn", "7"),
                                          ("eigth", "8"), ("twenty-two", "22"), ("fine", ""), ("nice", "")])
def test_number_words_and_their_misspellings(word, digits):
    assert number(word) == digits


@pytest.mark.parametrize("text, years, name", [
    ("i am fiive", "5", ""), ("im nien years old", "9", ""), ("I'm seventeen", "17", ""),
    ("my name is Ada and i am sevenn", "7", "Ada"), ("i am fine", "", None),
    ("im 8", "8", ""),  # digits: an age too
])
def test_an_age_is_an_age_and_not_a_name(text, years, name):
    assert age(text) == years
    found = extract(text)
    assert (found.name if found is not None else None) == name


# -- one answer per turn ------------------------------------------------------------------
def test_an_earlier_question_and_a_fallback_give_way_to_the_answer():
    assert one_answer([("Hi! I am NarRob. What is your name?", True), ("Sorry, I did not get that.", False),
                       ("Which story would you like? I know two.", True)]) == \
        (["Hi! I am NarRob.", "Which story would you like? I know two."], True)
    assert one_answer([("Sorry, I did not get that.", False)]) == (["Sorry, I did not get that."], False)


# -- the whole path, on the built-in knowledge base ---------------------------------------
@pytest.fixture(scope="module")
def engine(tmp_path_factory):
    from narrob_agent.dialogue.queries import KBQueries
    from narrob_agent.ontology import open_kb
    from narrob_agent.wordnet import wordnet

    kb = open_kb(tmp_path_factory.mktemp("kb") / "kb")
    return DialogueEngine(query=KBQueries(kb, wordnet))


def _telling(engine, session):
    engine.turn(session, "tell me the storm story")
    engine.report(session, "narration started")
    assert engine.state(session) == "telling"


@pytest.mark.parametrize("text, action", [
    ("okay you may carry on", "ResumeNarration"), ("could you speak a bit more slowly", "NarrationSpeed"),
    ("halt!", "StopNarration"), ("hang on a second", "PauseNarration"),
    ("can we go back a little", "BackSentence"), ("read it a bit quicker please", "NarrationSpeed"),
    ("please start again from the beginning", "RestartNarration"),
])
def test_story_controls_while_telling(engine, text, action):
    session = re.sub(r"\W", "", text)[:20]
    _telling(engine, session)
    result = engine.turn(session, text)
    assert [a.name for a in result.actions] == [action], result.reply


@pytest.mark.parametrize("text", ["ok keep going", "talk a little slower please", "go back a bit more",
                                  "resume the story"])
def test_story_controls_when_no_story_is_told_say_so_and_offer_one(engine, text):
    session = "idle" + re.sub(r"\W", "", text)[:16]
    result = engine.turn(session, text)
    assert "not telling a story" in result.reply and result.understood, result.reply
    assert engine.state(session) == "offer_story"


def test_halt_with_no_story_is_no_gesture(engine):
    result = engine.turn("halt", "halt")
    assert [a.name for a in result.actions] == ["StopNarration"]


@pytest.mark.parametrize("follow, label", [("and what about the cat?", "Milo the kitten"),
                                           ("what about the bird", "The old owl")])
def test_a_follow_up_finds_a_character_by_its_kind(engine, follow, label):
    session = "kind" + label.split()[-1]
    engine.turn(session, "what is the kitten story about")
    assert engine.turn(session, follow).reply.startswith(f"{label}:")


@pytest.mark.parametrize("text, title", [
    ("we were wondering if you could read the kids a tale about the queen after lunch", SHOE),
    ("maybe the storm one would be lovely, if you do not mind", STORM),
    ("would you be happy to share the story of the kitten with my students as well", KITTEN),
    ("can i have the shue story", SHOE),                      # one letter off, as typed
])
def test_more_ways_round_a_request(rephraser, text, title):
    assert _first(rephraser, text) == f"tell story {title}"


def test_a_gesture_shown_by_its_verb_or_misspelt(rephraser):
    assert [r.text for r in rephraser.rewrite("could you show the children how you cry", {}, "global")] == \
        ["show me the cry gesture"]
    assert [r.text for r in rephraser.rewrite("do the cryy one", {}, "global")] == ["show me the cry gesture"]


@pytest.mark.parametrize("text, answer", [
    ("hang on, who is Tomas?", "Tomas the guard"),      # a pause word, then a question
    ("wait a second, where is the golden bell?", "bell"),
])
def test_a_question_after_a_pause_word_is_answered_with_the_story_paused(engine, text, answer):
    session = "pauseq" + re.sub(r"\W", "", text)[:14]
    _telling(engine, session)
    result = engine.turn(session, text)
    assert [a.name for a in result.actions] == ["PauseNarration"], result.reply
    assert answer in result.reply and result.reply.endswith("Shall I go on?"), result.reply


def test_and_before_a_question_of_its_own_is_no_follow_up(engine):
    engine.turn("andq", "tell me about Mira")
    result = engine.turn("andq", "and who is Old Bram?")
    assert result.reply.startswith("Old Bram:"), result.reply
    result = engine.turn("andq", "and what does the queen want?")
    assert "do not know anything about" not in result.reply and "Queen" in result.reply, result.reply
