"""The kinds the fourth role-play found failing, on the real S-AIML and the built-in knowledge
base (the engine, without a robot): a third person's age and relatives nobody has, why-
questions answered by the sentence that gives the cause, what a character does for a living,
a thanks and a goodbye in one turn, gesture names said inflected or derived, and a
description said while a story is talked about. Phrasings differ from the role-play's."""

from __future__ import annotations

import pytest

from narrob_agent.dialogue.engine import DialogueEngine
from narrob_agent.dialogue.storyqa import StoryProfile


@pytest.fixture(scope="module")
def engine(tmp_path_factory):
    from narrob_agent.dialogue.queries import KBQueries
    from narrob_agent.ontology import open_kb
    from narrob_agent.wordnet import wordnet

    kb = open_kb(tmp_path_factory.mktemp("kb") / "kb")
    return DialogueEngine(query=KBQueries(kb, wordnet))


_n = iter(range(10_000))


def _ask(engine, *turns):
    session = f"r4_{next(_n)}"
    result = None
    for text in turns:
        result = engine.turn(session, text)
    assert result is not None
    return result


@pytest.mark.parametrize("turns, want", [
    (("what age is the old king?",), "does not say how old King Aldric is, but he is an old king"),
    (("tell me about the castle story", "how old was the little girl"), "how old Pip is, but she is a small girl"),
    (("is the grandmother old",), "does not say how old Grandma Nell is, but she is a grandmother"),
    (("how old is Rowan's sister?",), "There is no sister of Princess Rowan"),
    (("does Sam have a brother",), "There is no brother of Sam"),
])
def test_a_third_persons_age_or_a_relative_nobody_is(engine, turns, want):
    result = _ask(engine, *turns)
    assert want in result.reply and result.understood


@pytest.mark.parametrize("turns, want, not_want", [
    (("why did Pip start crying?",), "because she was cold", "stopped crying"),
    (("tell me about the castle story", "why did the girl cry"), "because she was cold", "stopped crying"),
    (("why was the queen weeping",), "sad because she lost", "Your Majesty"),
    (("why did the kitten get lost?",), "cannot find his way back", "Milo is lost"),
    (("why was Milo crying",), "cannot find his way back", "Milo is lost"),  # a feeling: its event first
    (("why did the queen smile",), "Mira gives the shoe", "sad because"),      # not the opposite feeling
])
def test_a_why_question_is_answered_by_its_cause(engine, turns, want, not_want):
    reply = _ask(engine, *turns).reply
    assert want in reply and not_want not in reply


def test_a_why_answer_prefers_the_sentence_with_a_cause_clause():
    sentences = ["The dog barked at the gate.", "Soon the dog stopped barking.",
                 "Then the dog barked again, because he was hungry."]
    lemmas = [["the", "dog", "bark", "at", "the", "gate"], ["soon", "the", "dog", "stop", "bark"],
              ["then", "the", "dog", "bark", "again", "because", "he", "be", "hungry"]]
    pos = [["DET", "NOUN", "VERB", "ADP", "DET", "NOUN"], ["ADV", "DET", "NOUN", "VERB", "VERB"],
           ["ADV", "DET", "NOUN", "VERB", "ADV", "SCONJ", "PRON", "AUX", "ADJ"]]
    prof = StoryProfile("Dog", "The Dog", sentences, lemmas, pos, ["neutral"] * 3, [{}] * 3, [[]] * 3)
    assert prof.answer("why did the dog bark", ["dog"]) == [sentences[2]]


@pytest.mark.parametrize("turns, want", [
    (("what's the guard's job?",), "Tomas the guard is the castle guard"),
    (("tell me about the shoe story", "what does the old man do for work"), "Old Bram is the cobbler"),
    (("who is Tomas", "and what is his occupation?"), "Tomas the guard is the castle guard"),
    (("what is the profession of the cobbler",), "Old Bram is the cobbler"),
    (("what does the king do",), "King Aldric is the old, kind king"),
    (("what job does grandma nell have",), "does not say that Grandma Nell has a job"),
])
def test_what_a_character_does_for_a_living(engine, turns, want):
    assert want in _ask(engine, *turns).reply


@pytest.mark.parametrize("text", ["thank you so much, goodbye now", "thank you very much and see you later!",
                                  "thank you kindly, that is all for today"])
def test_a_thanks_and_a_goodbye_in_one_turn_say_goodbye(engine, text):
    result = _ask(engine, text)
    assert "Goodbye" in result.reply and result.understood


def test_thanks_and_bye_during_a_story_stops_it_without_a_question(engine):
    session = f"r4_{next(_n)}"
    engine.turn(session, "tell me the storm story")
    engine.report(session, "narration started")
    result = engine.turn(session, "thanks so much, bye now")
    assert "Goodbye" in result.reply and not result.reply.endswith("?")
    assert "StopNarration" in " ".join(map(str, result.actions)) and result.state == "global"


@pytest.mark.parametrize("text, gesture", [
    ("could you do a cheering one", "CheerGesture"), ("show me the pointing gesture", "PointGesture"),
    ("a knocking gesture please", "KnockGesture"), ("can you shrug your arms", "ShrugGesture"),
    ("do the listening thing", "HearGesture"),
])
def test_an_inflected_gesture_name_is_the_gesture(engine, text, gesture):
    result = _ask(engine, text)
    assert [a.gesture for a in result.actions if hasattr(a, "gesture")] == [gesture]
    assert '"' in result.reply and "ing" not in result.reply.split('"')[1]  # named by its label


@pytest.mark.parametrize("story, text, want", [
    ("the shoe story", "who is the little girl?", "Mira"),
    ("the shoe story", "tell me about the old man", "Old Bram"),
    ("the kitten story", "who is the old woman", "Grandma Nell"),
])
def test_a_description_on_the_story_talked_about_is_its_character(engine, story, text, want):
    assert _ask(engine, f"tell me about {story}", text).reply.startswith(want)


def test_an_age_said_of_nobody_in_the_story_is_not_the_princess(engine):
    assert "Rowan" not in _ask(engine, "tell me about the castle story", "who is the old lady").reply


def test_the_boy_is_never_an_old_man(engine):
    assert "Bram" not in _ask(engine, "tell me about the shoe story", "who is the boy").reply


# -- the kinds the role-play still failed after the first fixes ---------------------------------

@pytest.mark.parametrize("turns, want", [
    (("tell me about the castle story", "is nice story"), "glad you liked it"),
    (("tell me about the kitten story", "that tale was really dull"), "sorry"),
    (("tell me a story", "so boring"), "sorry"),
    (("my little brother loves stories",), "Shall I tell you a story"),
])
def test_a_remark_on_how_a_story_was_liked(engine, turns, want):
    result = _ask(engine, *turns)
    assert want in result.reply and result.understood


@pytest.mark.parametrize("text", ["good evening", "thanks", "it was scary"])
def test_greetings_thanks_and_moods_are_no_liking(engine, text):
    assert "liked it" not in _ask(engine, "tell me about the castle story", text).reply


def test_a_choice_with_a_hedge_after_it(engine):
    result = _ask(engine, "tell me a story", "the kitten one i reckon")
    assert [str(a) for a in result.actions] == ["StartNarration('LostKitten')"]


@pytest.mark.parametrize("first, then, want", [
    ("do a bowing one", "so what does that mean?", 'The gesture "bow" means'),
    ("show me the cry gesture", "what means this", 'The gesture "cry" means'),
])
def test_what_that_means_after_a_gesture(engine, first, then, want):
    assert _ask(engine, "tell me about the castle story", first, then).reply.startswith(want)


@pytest.mark.parametrize("turns, want", [
    (("tell me about the shoe story", "who is the man old"), "Old Bram"),      # the adjective after its noun
    (("tell me about the kitten story", "who is the boy in story"), "Sam"),    # "in story": the one talked about
    (("where went Mira",), "Mira"),                                            # the verb before its subject
    (("tell me about the castle story", "who is the lady young"), "Pip"),
    (("why the king was worried",), "lake was rising"),                        # the auxiliary after the subject
])
def test_learner_word_order(engine, turns, want):
    assert want in _ask(engine, *turns).reply


@pytest.mark.parametrize("text, gesture", [("please make knocking", "KnockGesture"),
                                           ("you can show me gesture of thinking", "ThinkGesture")])
def test_a_learners_gesture_request(engine, text, gesture):
    assert [a.gesture for a in _ask(engine, text).actions if hasattr(a, "gesture")] == [gesture]


def test_a_trailing_lol_is_dropped(engine):
    assert "because she was cold" in _ask(engine, "why did pip cry lol").reply


@pytest.mark.parametrize("text", ["whatever", "meh", "idc"])
def test_indifference_is_offered_something_not_an_apology(engine, text):
    result = _ask(engine, "hello", text)
    assert result.understood and "story" in result.reply


@pytest.mark.parametrize("text, want", [
    ("could you like sing or something", "sing"),             # a filler "like" and a tail hedge
    ("who is the guard i guess", "Tomas the guard"),
])
def test_fillers_and_tail_hedges_are_dropped(engine, text, want):
    result = _ask(engine, text)
    assert result.understood and want in result.reply.lower() + result.reply


@pytest.mark.parametrize("text, want", [("do you like me", "like you"), ("would you like a story", "Which story")])
def test_like_as_a_verb_stays(engine, text, want):
    assert want in _ask(engine, text).reply


@pytest.mark.parametrize("turns, want", [
    (("how did Princess Rowan feel",), "In the story Princess Rowan feels afraid"),
    (("tell me about the kitten story", "what feelings does the boy have"), "In the story Sam feels sad"),
    (("how does Sam feel when the kitten is lost",), "Sam feels sad then"),
])
def test_how_a_character_feels_from_the_story_moods(engine, turns, want):
    assert _ask(engine, *turns).reply.startswith(want)


def test_how_you_feel_is_still_the_robots_own(engine):
    assert "In the story" not in _ask(engine, "how are you feeling").reply


@pytest.mark.parametrize("text, want", [
    ("which of your stories is the scariest?", "The scariest of my stories is The Storm at Greywater Castle"),
    ("what is the most frightening tale", "The most frightening of my stories is The Storm at Greywater Castle"),
])
def test_the_story_with_the_most_of_a_mood(engine, text, want):
    assert _ask(engine, text).reply.startswith(want)


def test_a_gesture_by_its_mood_for_an_audience(engine):
    result = _ask(engine, "could you show the pupils a sad gesture")
    assert [a.gesture for a in result.actions if hasattr(a, "gesture")] == ["cry"]


@pytest.mark.parametrize("text, want", [
    ("my grandson is asking how old the king is", "he is an old king"),  # a question passed on
    ("my pupils ask why Pip cried", "because she was cold"),              # put back in order
])
def test_a_question_passed_on_for_someone_else(engine, text, want):
    result = _ask(engine, text)
    assert result.understood and want in result.reply


@pytest.mark.parametrize("text, want", [("what's the angry move", "To show angry"),
                                        ("which gesture looks happy", "To show happy")])
def test_a_gesture_asked_for_by_its_feeling(engine, text, want):
    assert _ask(engine, text).reply.startswith(want)


def test_something_calm_is_the_calmest_story(engine):
    result = _ask(engine, "do you have anything peaceful for the kids")
    assert [str(a) for a in result.actions] == ["StartNarration('LostKitten')"]


@pytest.mark.parametrize("text", ["thanks, sweet dreams", "thank you robot, nighty night"])
def test_a_bedtime_farewell_after_thanks(engine, text):
    assert "Goodbye" in _ask(engine, text).reply
