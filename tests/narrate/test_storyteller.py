"""The storyteller on the real parts (annotator, knowledge base, SimPepper): the timeline
``narrob tell`` gave before it went through the storyteller, events in order, pause and
resume, a sentence forward and back, and a stop that brings the robot to rest within 0.5 s."""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import pytest
from click.testing import CliRunner

from narrob_agent.narrate.storyteller import REPEAT_HEARD_S, StoryEvent, Storyteller
from narrob_agent.robot.joints import JOINT_LIMITS, REST_POSE

DATA = Path(__file__).parent / "data"
SHORT = (DATA / "short_story.txt").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def kb(tmp_path_factory):
    from narrob_agent.ontology import open_kb

    return open_kb(tmp_path_factory.mktemp("st") / "kb")


@pytest.fixture(scope="module")
def story_annotator(kb):
    from narrob_agent.narrate import Annotator

    return Annotator(kb.labels())


@pytest.fixture()
def robot():
    from narrob_agent.robot.sim import SimPepper

    with SimPepper() as sim:
        yield sim


def _teller(robot, kb, annotator, **kwargs) -> tuple[Storyteller, list[StoryEvent]]:
    teller = Storyteller(robot, annotator, recordings=kb, realtime=False, **kwargs)
    events: list[StoryEvent] = []
    teller.subscribe(events.append)
    return teller, events


def test_tell_gives_the_timeline_the_old_code_path_gave(kb, story_annotator, tmp_path):
    """``narrob tell FILE --timeline`` through the storyteller: the timeline the command
    wrote before it did (tests/narrate/data, captured from the old cli/tell.py), and the
    one annotation + sequencing give today."""
    from narrob_agent.cli import main
    from narrob_agent.narrate.sequencer import sequence

    out = tmp_path / "timeline.json"
    result = CliRunner().invoke(main, ["tell", str(DATA / "short_story.txt"), "--kb", str(kb.folder),
                                       "--timeline", str(out)])
    assert result.exit_code == 0, result.output
    assert "told 'short_story': 4 sentences" in result.output
    got = json.loads(out.read_text())
    durations = {g.name: g.duration_s for g in kb.gestures() if g.recording}
    direct = json.loads(json.dumps(sequence(story_annotator.annotate_text(SHORT), durations).to_json()))
    assert got == direct
    # The timeline captured from the old command before the storyteller existed (the
    # sequencer and the recordings have changed since, by other tasks): the same sentences.
    before = json.loads((DATA / "short_story.timeline.json").read_text())
    assert [c["text"] for c in got if c["cue"] == "speech"] == [c["text"] for c in before if c["cue"] == "speech"]


def test_tell_finds_a_story_by_part_of_its_title_and_checks_size_first(kb, tmp_path):
    from narrob_agent.cli import main

    out = tmp_path / "t.json"
    result = CliRunner().invoke(main, ["tell", "the kitten", "--kb", str(kb.folder), "--size", "big",
                                       "--timeline", str(out)])
    assert result.exit_code == 2 and "WIDTHxHEIGHT" in result.output and not out.exists()
    result = CliRunner().invoke(main, ["tell", "no such tale", "--kb", str(kb.folder)])
    assert result.exit_code == 2 and "neither a text file nor a story" in result.output
    assert "The Kitten Who Got Lost" in result.output


def test_a_story_is_told_with_its_events_in_order(robot, kb, story_annotator):
    teller, events = _teller(robot, kb, story_annotator)
    teller.tell(SHORT)
    assert teller.wait(120) and teller.state == "finished"
    kinds = [e.kind for e in events if e.kind != "word"]
    assert kinds[0] == "story_started" and kinds[-1] == "finished"
    sentences = [e for e in events if e.kind == "sentence_started"]
    assert [e.index for e in sentences] == [0, 1, 2, 3] and all(e.total == 4 for e in sentences)
    assert sentences[2].text == "Rowan was frightened and began to cry."
    assert all(e.mood for e in sentences)
    starts = [e.gesture for e in events if e.kind == "gesture_started"]
    ends = [e.gesture for e in events if e.kind == "gesture_ended"]
    assert starts == ends and "CryGesture" in starts
    words = [e for e in events if e.kind == "word" and e.index == 2]
    assert [w.text for w in words] == ["Rowan", "was", "frightened", "and", "began", "to", "cry"]
    assert all(sentences[2].text[w.span[0]:w.span[1]] == w.text for w in words)
    times = [e.t_s for e in events]
    assert times == sorted(times) and times[-1] > 8  # robot time: the story's length
    assert json.dumps([e.to_json() for e in events])  # what a service sends


def _at_rest(robot) -> bool:
    angles = robot.angles()
    moving = max(abs(v) for v in robot.velocities().values())
    arms_head = [n for n in REST_POSE if n.startswith(("L", "R", "Head")) and "Hip" not in n]
    return moving < 0.05 and all(abs(angles[n] - REST_POSE[n]) < 0.02 for n in arms_head)


def test_stop_in_a_gesture_brings_the_robot_to_rest_within_half_a_second(robot, kb, story_annotator):
    teller, events = _teller(robot, kb, story_annotator)
    asked = {}

    def cry_started(event):
        if event.kind == "gesture_started" and event.gesture == "CryGesture":
            asked.setdefault("frames", 0)

    teller.subscribe(cry_started)
    # Sample the robot on every frame to see that it never exceeds its velocity limits.
    from narrob_agent.robot.joints import VELOCITY_LIMITS
    fastest = {"ratio": 0.0}

    def sample(_t):
        for name, speed in robot.velocities().items():
            if name in VELOCITY_LIMITS:
                fastest["ratio"] = max(fastest["ratio"], abs(speed) / VELOCITY_LIMITS[name])
        if "frames" in asked and "robot_t" not in asked:
            asked["frames"] += 1
            if asked["frames"] == 12:  # 0.4 s into the gesture: the arms are moving
                asked["robot_t"] = robot.time
                teller.stop()
    teller.on_frame = sample
    teller.tell(SHORT)
    assert teller.wait(120) and teller.state == "stopped"
    assert events[-1].kind == "stopped"
    assert "robot_t" in asked
    assert robot.time - asked["robot_t"] <= 0.5, "at rest within 0.5 s of robot time"
    assert _at_rest(robot)
    assert fastest["ratio"] <= 1.0
    told = [e.index for e in events if e.kind == "sentence_started"]
    assert told == [0, 1, 2]  # nothing after the stop
    for name, angle in robot.angles().items():
        lo, hi = JOINT_LIMITS[name]
        assert math.isfinite(angle) and lo - 1e-3 <= angle <= hi + 1e-3


def test_pause_and_resume_go_on_from_the_sentence(robot, kb, story_annotator):
    teller, events = _teller(robot, kb, story_annotator)
    paused = threading.Event()

    def pause_in_sentence_one(event):
        if event.kind == "sentence_started" and event.index == 1 and not paused.is_set():
            teller.pause()
        if event.kind == "paused":
            paused.set()

    teller.subscribe(pause_in_sentence_one)
    teller.tell(SHORT)
    assert paused.wait(120)
    for _ in range(200):  # the storyteller's thread settles the robot (legs too), then waits
        before = robot.time
        threading.Event().wait(0.05)
        if teller.state == "paused" and _at_rest(robot) and robot.time == before:
            break
    assert teller.state == "paused" and _at_rest(robot)
    t = robot.time
    threading.Event().wait(0.2)
    assert robot.time == t, "a paused story does not step the robot"
    teller.resume()
    assert teller.wait(120) and teller.state == "finished"
    told = [e.index for e in events if e.kind == "sentence_started"]
    assert told == [0, 1, 1, 2, 3]
    kinds = [e.kind for e in events if e.kind in ("paused", "resumed")]
    assert kinds == ["paused", "resumed"]


def test_next_back_restart_and_speed(robot, kb, story_annotator):
    teller, events = _teller(robot, kb, story_annotator)
    done = set()

    def steer(event):
        if event.kind != "sentence_started":
            return
        if event.index == 1 and "next" not in done:
            done.add("next")
            teller.next()                # 1 -> 2
        elif event.index == 2 and "back" not in done:
            done.add("back")
            teller.back()                # 2 -> 1
        elif event.index == 3 and "restart" not in done:
            done.add("restart")
            teller.set_speed(5.0)        # clamped to 2
            teller.restart()             # 3 -> 0

    teller.subscribe(steer)
    teller.tell(SHORT)
    assert teller.wait(120) and teller.state == "finished"
    told = [e.index for e in events if e.kind == "sentence_started"]
    assert told == [0, 1, 2, 1, 2, 3, 0, 1, 2, 3]
    assert teller.speed == 2.0
    # Twice as fast: the second telling takes about half the robot time of the first.
    starts = [e.t_s for e in events if e.kind == "sentence_started"]
    assert (starts[9] - starts[6]) < 0.7 * (starts[5] - starts[3]) + 0.5


def test_say_that_again_repeats_the_sentence_just_heard(robot, kb, story_annotator):
    """Asked as a sentence begins, "say that again" means the one before; asked once some of
    it was said, the sentence being told."""
    teller, events = _teller(robot, kb, story_annotator)
    done: dict[str, float] = {}

    def steer(event):
        if event.kind == "sentence_started" and event.index == 2 and "early" not in done:
            done["early"] = event.t_s
            teller.repeat()                  # 2 has just begun: 1 again
        elif event.kind == "sentence_started" and event.index == 1 and "early" in done and "again" not in done:
            done["again"] = event.t_s
        elif event.kind == "word" and event.index == 1 and "again" in done and "late" not in done \
                and event.t_s - done["again"] > REPEAT_HEARD_S + 0.3:
            done["late"] = event.t_s
            teller.repeat()                  # well into 1: 1 once more

    teller.subscribe(steer)
    teller.tell(SHORT)
    assert teller.wait(120) and teller.state == "finished"
    told = [e.index for e in events if e.kind == "sentence_started"]
    assert told == [0, 1, 2, 1, 1, 2, 3]


def test_a_story_that_cannot_be_annotated_fails_as_an_event(robot, kb):
    class Broken:
        def annotate_text(self, text):
            raise RuntimeError("the parser fell over")

    teller, events = _teller(robot, kb, Broken())
    teller.tell(SHORT)
    assert teller.wait(30)
    assert events[-1].kind == "failed" and "parser fell over" in events[-1].text


def test_the_voice_is_found_only_where_it_can_sound(monkeypatch, tmp_path):
    from narrob_agent.narrate import storyteller

    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    monkeypatch.delenv("PULSE_SERVER", raising=False)
    monkeypatch.setattr(storyteller.glob, "glob", lambda pattern: [])
    assert storyteller.sound_servers() == set()
    assert storyteller.default_voice() is None  # no sound device: silent, never an error
    (tmp_path / "pulse").mkdir()
    (tmp_path / "pulse" / "native").touch()
    assert storyteller.sound_servers() == {"pulse"}
    found = storyteller.default_voice()
    import shutil
    if shutil.which("espeak-ng") and shutil.which("paplay"):
        assert found is not None and found.player[0].endswith("paplay")
    monkeypatch.setenv("NARROB_VOICE", "off")
    assert storyteller.default_voice() is None


def test_espeak_speaks_through_a_player_and_stops_at_once():
    import shutil
    import time

    from narrob_agent.narrate.storyteller import EspeakVoice

    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed")
    voice = EspeakVoice(["sh", "-c", "cat > /dev/null"])
    started = time.perf_counter()
    voice.speak("Once upon a time.", 175, 50)   # the whole sentence through the pipe
    assert time.perf_counter() - started < 30
    # A player that plays slowly (one byte at a time), stopped from another thread.
    slow = EspeakVoice(["sh", "-c", "while dd bs=1 count=1 status=none >/dev/null; do sleep 0.01; done"])
    timer = threading.Timer(0.3, slow.stop)
    timer.start()
    started = time.perf_counter()
    slow.speak("This sentence would take a long time to play one byte at a time. " * 3, 175, 50)
    assert time.perf_counter() - started < 5
    timer.join()
