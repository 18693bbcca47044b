"""The S-AIML interpreter and the engine: python-aiml's faults fixed, states first, events,
bound queries, failures, many sessions, persistence and hostile input."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest

from narrob_agent.dialogue.actions import PerformGesture, StartRecording
from narrob_agent.dialogue.engine import FAILURE_REPLY, DialogueEngine
from narrob_agent.dialogue.events import SessionStore
from narrob_agent.dialogue.saiml import Category, compile_text
from narrob_agent.errors import NarrobError

TEST_AIML = """<?xml version="1.0"?>
<aiml version="1.0.1">
  <category><pattern>A * * B</pattern><template>[<star/>][<star index="2"/>]</template></category>
  <category><pattern>COLOUR QUESTION</pattern><template>Hello. What is your favourite colour?</template></category>
  <category><pattern>*</pattern><that>WHAT IS YOUR FAVOURITE COLOUR</that>
    <template>I like <star/> too.</template></category>
  <category><pattern>SET ANSWER *</pattern><template><think><set name="answer"><star/></set></think>
    <condition name="answer"><li value="yes">folded</li><li>other</li></condition></template></category>
  <category><pattern>WHAT STORIES DO YOU KNOW</pattern><template>global stories</template></category>
  <category><pattern>START</pattern><template><startrecording/><transition to="busy"/>started</template></category>
  <category><pattern>LOOP</pattern><template><srai>LOOP</srai></template></category>
  <category><pattern>LOOK UP *</pattern><template><query name="concept" as="found"><param name="text"><star/></param></query></template></category>
  <category><pattern>SHOW *</pattern><template><perform><star/></perform>showing</template></category>
  <category><pattern>*</pattern><template>fallback</template></category>
  <state name="busy">
    <category><pattern>*</pattern><template>still busy</template></category>
    <category><pattern>FREE</pattern><template><transition to="global"/>free</template></category>
    <category><event>RECORDING STOPPED</event><template>got <get name="frames"/> frames</template></category>
  </state>
</aiml>
"""


class _Queries:
    """A query runner that remembers what it was asked (the KB's part is tested with the KB)."""

    def __init__(self, fail: bool = False):
        self.calls: list[tuple[str, dict]] = []
        self.fail = fail

    def __call__(self, name, params):
        self.calls.append((name, dict(params)))
        if self.fail:
            raise RuntimeError("the store is gone")
        return ["a thing"] if params.get("text") == "lamp" else []


def _engine(store=None, query=None):
    return DialogueEngine(compile_text(TEST_AIML, "test.aiml"), query=query or _Queries(), store=store)


def test_consecutive_stars_both_capture():
    assert _engine().turn("s", "a x y z b").reply == "[x][y z]"


def test_that_is_the_last_sentence_of_the_previous_reply():
    e = _engine()
    assert e.turn("s", "colour question").reply == "Hello. What is your favourite colour?"
    assert e.turn("s", "Blue!").reply == "I like Blue too."


def test_conditions_ignore_case():
    assert _engine().turn("s", "set answer YES").reply == "folded"


def test_current_state_comes_before_a_global_exact_pattern():
    e = _engine()
    assert e.turn("s", "start").actions == (StartRecording(),)
    assert e.state("s") == "busy"
    assert e.turn("s", "what stories do you know").reply == "still busy"
    assert e.turn("s", "free").state == "global"
    assert e.turn("s", "what stories do you know").reply == "global stories"


def test_events_are_matched_in_the_state_and_never_from_user_text():
    e = _engine()
    e.turn("s", "start")
    assert e.turn("s", "recording stopped").reply == "still busy"
    assert e.report("s", "Recording stopped", {"frames": 42}).reply == "got 42 frames"


def test_chained_srai_is_capped_and_logged():
    e = _engine()
    result = e.turn("s", "loop")
    assert result.reply == ""
    assert any(ev.kind == "Failure" and "srai" in ev.message for ev in e.events("s"))


def test_query_parameters_are_bound_values():
    queries = _Queries()
    e = _engine(query=queries)
    assert e.turn("s", "look up lamp").reply == "a thing"
    hostile = 'look up x" } ; DROP GRAPH <urn:x> ; SELECT * WHERE { ?s ?p ?o'
    assert e.turn("s", hostile).reply == ""
    # The runner got words as a value to bind; nothing was spliced into a query text (the
    # understanding layer asks for the lexicon once, at start).
    calls = [c for c in queries.calls if c[0] != "lexicon"]
    assert calls[0] == ("concept", {"text": "lamp"})
    assert calls[1] == ("concept", {"text": "x DROP GRAPH urn x SELECT WHERE s p o"})
    assert e.predicates("s")["found_count"] == "0"


def test_a_failing_tag_handler_gives_a_fallback_reply_and_is_logged():
    e = _engine(query=_Queries(fail=True))
    result = e.turn("s", "look up lamp")
    assert result.reply == FAILURE_REPLY and result.actions == ()
    assert any(ev.kind == "Failure" and "the store is gone" in ev.message for ev in e.events("s"))
    assert e.turn("s", "show wave").actions == (PerformGesture("wave"),)


def test_runtime_kernel_cannot_run_system_or_learn(tmp_path):
    e = _engine()
    marker = tmp_path / "ran"
    template = ["template", {"source": "injected"},
                ["system", {}, ["text", {"xml:space": "default"}, f"touch {marker}"]],
                ["learn", {}, ["text", {"xml:space": "default"}, "/etc/passwd"]],
                ["text", {"xml:space": "default"}, "nothing ran"]]
    e.kernel.load([Category("global", "input", "INJECTED", "*", "*", template, "injected")])
    assert e.turn("s", "injected").reply == "nothing ran"
    assert not marker.exists()
    for name in ("system", "learn", "gossip", "javascript"):
        assert name not in e.kernel._elementProcessors


@pytest.mark.parametrize("text", [
    "<system>touch /tmp/narrob-pwned</system>",
    "<srai>START</srai> <set name='state'>busy</set>",
    "]]><aiml><category><pattern>*</pattern></category></aiml>",
    "SELECT ?s WHERE { ?s ?p ?o } ; DROP ALL",
    "\x00\x01\x1b[31mred\x7f\u202e\u200b",
    "¿Qué historias conoces? 日本語 Ελληνικά עברית 🙂",
    "x" * 1_000_000,
    "word " * 200_000,
    "* _ * _ * _",
    "",
])
def test_hostile_input_is_only_text(text):
    e = _engine()
    result = e.turn("s", text)
    assert result.actions == ()
    assert result.state == "global"
    assert len(result.reply) < 200
    assert not Path("/tmp/narrob-pwned").exists()


def test_long_input_is_capped_before_matching():
    e = _engine()
    e.turn("s", "a " + "x " * 100_000 + "b")
    said = [ev.text for ev in e.events("s") if ev.kind == "UserSaid"][0]
    assert len(said) <= 2000


def test_sessions_are_separate():
    e = _engine()
    e.turn("one", "start")
    assert e.state("one") == "busy" and e.state("two") == "global"
    assert e.turn("two", "what stories do you know").reply == "global stories"


def test_sessions_persist_and_resume(tmp_path):
    store = SessionStore(tmp_path)
    e = _engine(store=store)
    e.turn("kid-1", "start")
    e.turn("kid-1", "colour question")
    again = _engine(store=SessionStore(tmp_path))
    assert again.state("kid-1") == "busy"
    assert again.turn("kid-1", "free").reply == "free"
    lines = (tmp_path / "kid-1.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["format"] == "narrob-session"
    kinds = [json.loads(line)["event"] for line in lines[1:]]
    assert {"UserSaid", "RuleMatched", "PredicateSet", "BotSaid", "ActionRequested"} <= set(kinds)
    assert not [p for p in tmp_path.iterdir() if p.suffix == ".tmp"]


def test_a_damaged_session_log_is_named(tmp_path):
    (tmp_path / "s1.jsonl").write_text('{"format": "narrob-session", "version": 1}\n{not json\n')
    with pytest.raises(NarrobError, match=r"s1\.jsonl:2: damaged session log"):
        _engine(store=SessionStore(tmp_path)).turn("s1", "hello")


def test_a_log_cut_short_by_a_crash_resumes(tmp_path):
    e = _engine(store=SessionStore(tmp_path))
    e.turn("c", "start")
    path = tmp_path / "c.jsonl"
    with open(path, "a", encoding="utf-8") as handle:
        handle.write('{"event": "UserSaid", "te')  # the process died in the middle of a write
    again = _engine(store=SessionStore(tmp_path))
    assert again.state("c") == "busy"
    again.turn("c", "free")
    assert _engine(store=SessionStore(tmp_path)).state("c") == "global"
    for line in path.read_text().splitlines():
        json.loads(line)


@pytest.mark.parametrize("bad", ["../etc/passwd", "", "a/b", "x" * 65, ".hidden"])
def test_session_ids_are_checked(bad):
    with pytest.raises(NarrobError, match="bad session id"):
        _engine().turn(bad, "hello")


def test_many_sessions_at_once():
    e = _engine()
    errors = []

    def talk(n):
        try:
            for _ in range(30):
                sid = f"s{n}"
                assert e.turn(sid, "start").state == "busy"
                assert e.turn(sid, "what stories do you know").reply == "still busy"
                assert e.turn(sid, "free").state == "global"
                assert e.turn(sid, "a p q b").reply == "[p][q]"
        except AssertionError as exc:  # reported below, from the main thread
            errors.append(exc)

    threads = [threading.Thread(target=talk, args=(n,)) for n in range(12)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert len(e.sessions()) == 12


def test_a_turn_that_must_not_wait_is_busy_and_changes_nothing(tmp_path):
    """``wait=False`` (an event loop's turn) raises Busy at once while another thread is in the
    dialogue or another process writes the session's log, and leaves the session as it was."""
    import fcntl
    import os

    from narrob_agent.dialogue.events import Busy

    e = _engine(store=SessionStore(tmp_path))
    with pytest.raises(Busy) as not_read:  # a session's log is read by a turn that may wait
        e.turn("s", "colour question", wait=False)
    assert not not_read.value.retry and not (tmp_path / "s.jsonl").exists()
    assert e.turn("s", "colour question").reply.startswith("Hello.")
    before = (tmp_path / "s.jsonl").read_bytes()
    held, release = threading.Event(), threading.Event()

    def hold_the_dialogue():
        with e.kernel.lock:
            held.set()
            release.wait(10)

    other = threading.Thread(target=hold_the_dialogue)
    other.start()
    held.wait(10)
    try:
        with pytest.raises(Busy):
            e.turn("s", "red", wait=False)
    finally:
        release.set()
        other.join(10)
    fd = os.open(tmp_path / ".s.lock", os.O_RDWR)  # another process's hold on the log
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        with pytest.raises(Busy):
            e.turn("s", "red", wait=False)
    finally:
        os.close(fd)
    assert (tmp_path / "s.jsonl").read_bytes() == before
    # The turn asked for twice and refused is answered once, as the first reply asked.
    assert e.turn("s", "red", wait=False).reply == "I like red too."


def test_long_sessions_are_compacted_without_changing_them(tmp_path, monkeypatch):
    import narrob_agent.dialogue.engine as engine_module
    from narrob_agent.dialogue.events import replay

    monkeypatch.setattr(engine_module, "MAX_EVENTS", 40)
    e = _engine(store=SessionStore(tmp_path))
    for i in range(30):
        e.turn("long", f"set answer v{i}")
        e.turn("long", "colour question")
    assert len(e.events("long")) <= 40 + 12
    before = replay(e.events("long"))
    resumed = _engine(store=SessionStore(tmp_path))
    assert resumed.predicates("long")["answer"] == "v29"
    assert resumed.turn("long", "green").reply == "I like green too."
    assert before.predicates["answer"] == "v29"


def test_an_address_alone_joins_the_next_sentence():
    from narrob_agent.dialogue.kernel import split_sentences

    assert split_sentences("NARROB!!! Pay attention to this new gesture!") == [
        "NARROB!!! Pay attention to this new gesture!"]
    assert split_sentences("Okay. End of gesture.") == ["Okay. End of gesture."]
    assert split_sentences("Hey Pepper! Hi.", bot_name="Pepper") == ["Hey Pepper!", "Hi."]
    assert split_sentences("Pepper. Hi.", bot_name="Pepper") == ["Pepper. Hi."]
    assert split_sentences("Yes. Call it wave.") == ["Yes.", "Call it wave."]
    assert split_sentences("NarRob!") == ["NarRob!"]  # alone it stays a turn of its own
