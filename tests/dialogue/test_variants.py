"""Natural variants of each phrase of the acquisition dialogue (politeness, synonyms, case,
punctuation) reach the same step, on the shipped kb/aiml."""

from __future__ import annotations

import pytest

from narrob_agent.dialogue.engine import DialogueEngine


@pytest.fixture(scope="module")
def engine():
    return DialogueEngine()


def _to(engine, session, state_inputs):
    for text in state_inputs:
        engine.turn(session, text)


START = ["NarRob, please pay attention to this new gesture", "pay attention to this new gesture.",
         "PAY ATTENTION TO MY GESTURE!", "Hey NarRob, could you please watch this gesture?",
         "narrob pay attention", "Please watch me", "I want to teach you a new gesture",
         "learn this gesture please", "Record a new gesture, NarRob", "can you look at this gesture",
         "ok, start recording", "Here is a new gesture"]
END = ["End of gesture", "end of gesture.", "END OF THE GESTURE!", "That\u2019s the end of the gesture",
       "done", "I'm done", "finished!", "that's it", "that is all", "stop recording please",
       "the gesture is over", "OK, done"]
YES = ["Yes, it has", "yes", "YES!", "yeah it was great", "yep", "sure", "correct", "It has been reproduced well",
       "that's right", "perfectly", "of course"]
NO = ["No", "no, it hasn't", "Nope.", "not really", "It was not right", "wrong", "it didn't",
      "not at all", "no it was bad"]
LABELS = ["The gesture can be labelled with “come here”", "The gesture can be labeled with 'come here'",
          "call it come here", "Please label it as come here.", "the label is: come here",
          "It means come here", "come here", "It's come here", "name it \"come here\" please",
          "it should be called come here"]


@pytest.mark.parametrize("text", START)
def test_start_variants(engine, text):
    result = engine.turn(f"start-{START.index(text)}", text)
    assert (result.reply, [a.name for a in result.actions], result.state) == \
        ("Ok. I am waiting and recording", ["StartRecording"], "recording")


@pytest.mark.parametrize("text", END)
def test_end_variants(engine, text):
    sid = f"end-{END.index(text)}"
    engine.turn(sid, "pay attention to this new gesture")
    result = engine.turn(sid, text)
    assert [a.name for a in result.actions] == ["StopRecording"]


@pytest.mark.parametrize("text, goes_to", [(t, "labelling") for t in YES] + [(t, "offer_retry") for t in NO])
def test_yes_and_no_variants(engine, text, goes_to):
    sid = f"yn-{abs(hash(text)) % 10**8}"
    _to(engine, sid, ["pay attention to this new gesture", "end of gesture"])
    engine.report(sid, "recording stopped", {"recording_frames": 10})
    assert engine.state(sid) == "confirming"
    assert engine.turn(sid, text).state == goes_to


@pytest.mark.parametrize("text", LABELS)
def test_label_variants(engine, text):
    sid = f"label-{LABELS.index(text)}"
    _to(engine, sid, ["pay attention to this new gesture", "end of gesture"])
    engine.report(sid, "recording stopped", {"recording_frames": 10})
    engine.turn(sid, "yes")
    result = engine.turn(sid, text)
    assert [str(a) for a in result.actions] == ["LabelLastRecording('come here')"]
