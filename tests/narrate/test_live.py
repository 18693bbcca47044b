"""A story told live, with a voice on the wall clock: the timeline is fitted to the voice's own
timing (the gestures at their words, no silent hold beyond the text's pauses), a voice faster
than the estimate is followed by the story's clock, a quotation and its tag are one utterance,
and the joints stay within their speed limits while the clock is re-timed."""

from __future__ import annotations

import shutil
import sys
import threading
import time

import numpy as np
import pytest

from narrob_agent.narrate.sequencer import GestureCue, SpeechCue, speech_seconds
from narrob_agent.narrate.storyteller import Storyteller
from narrob_agent.robot.joints import JOINT_NAMES, VELOCITY_LIMITS

STORY = "The Knock\n\nThe wolf knocked at the door of the little house. Then he bowed low to the old woman."
QUOTE = "The Reply\n\n'Oh, very badly indeed!' she replied. Then she slept."


class ClockVoice:
    """A voice of known length: each utterance takes ``factor`` times the sequencer's estimate
    (wall clock); ``measure`` reports it when ``measures``."""

    available = True

    def __init__(self, factor: float, measures: bool):
        self.factor = factor
        self.spans: list[tuple[float, float, str]] = []
        self._stop = threading.Event()
        if not measures:
            self.measure = None

    def seconds(self, text: str, rate: int) -> float:
        return self.factor * speech_seconds(text, rate)

    def measure(self, cues):  # noqa: F811 - replaced by None on a voice that cannot measure
        return [self.seconds(c.text, c.rate) for c in cues]

    def speak(self, text: str, rate_wpm: float, pitch: float) -> None:
        start = time.perf_counter()
        self._stop.clear()
        self._stop.wait(self.seconds(text, round(rate_wpm / 150.0 * 100)))
        self.spans.append((start, time.perf_counter(), text))

    def stop(self) -> None:
        self._stop.set()


def _silent_hold(voice_spans, gesture_spans, pauses, end) -> float:
    grid = np.arange(0.0, end, 0.01)

    def mask(spans):
        m = np.zeros(len(grid), bool)
        for a, b in spans:
            m |= (grid >= a) & (grid < b)
        return m

    return float((mask(gesture_spans) & ~mask(voice_spans) & ~mask(pauses)).sum() * 0.01)


def _tell(kb, annotator, voice, story=STORY, speed=1.0):
    from narrob_agent.robot.sim import SimPepper

    limits = np.array([VELOCITY_LIMITS[n] for n in JOINT_NAMES])
    seen = {"speed": 0.0, "targets": []}
    events = []
    with SimPepper() as robot:
        teller = Storyteller(robot, annotator, voice=voice, recordings=kb, realtime=True, fps=25.0)
        base = teller.robot

        def watch(_t):
            speeds = np.abs(np.array([base.velocities()[n] for n in JOINT_NAMES])) / limits
            seen["speed"] = max(seen["speed"], float(speeds.max()))
            seen["targets"].append(np.array([base.targets()[n] for n in JOINT_NAMES]))

        teller.on_frame = watch
        teller.subscribe(lambda e: events.append((time.perf_counter(), e)))
        prepared = teller.prepare(story)
        teller.set_speed(speed)
        teller.tell(prepared)
        assert teller.wait(60)
    t0 = next(t for t, e in events if e.kind == "story_started")
    end = next(t for t, e in events if e.kind == "finished") - t0
    gestures, start = [], None
    for t, e in events:
        if e.kind == "gesture_started":
            start = t - t0
        elif e.kind == "gesture_ended" and start is not None:
            gestures.append((start, t - t0))
    spans = [(a - t0, b - t0) for a, b, _ in voice.spans]
    cues = prepared.timeline.of(SpeechCue)
    gaps = [b.start_s - (a.start_s + a.duration_s) for a, b in zip(cues, cues[1:])]
    pauses = [(s[1], s[1] + g) for s, g in zip(spans, gaps)]
    targets = np.array(seen["targets"])
    commanded = float((np.abs(np.diff(targets, axis=0)) * 25.0 / limits).max())
    return prepared, spans, gestures, _silent_hold(spans, gestures, pauses, end), end, seen["speed"], commanded


def test_the_timeline_follows_a_voice_that_can_time_itself(builtin_kb, annotator_kb):
    voice = ClockVoice(0.6, measures=True)  # 40 % faster than the estimate
    prepared, spans, gestures, silent, end, peak, commanded = _tell(builtin_kb, annotator_kb, voice)
    cues = prepared.timeline.of(SpeechCue)
    assert [c.duration_s for c in cues] == pytest.approx([voice.seconds(c.text, c.rate) for c in cues])
    assert {c.gesture for c in prepared.timeline.of(GestureCue)} >= {"KnockGesture", "BowGesture"}
    assert len(gestures) == len(prepared.timeline.of(GestureCue))
    # Each utterance is said when its cue says (within the voice thread's start-up), and the
    # story is not held for the voice nor left waiting after it.
    for (a, _b), cue in zip(spans, cues):
        assert abs(a - cue.start_s) < 0.4, cue.text
    assert silent <= 0.3
    assert end < prepared.timeline.duration_s + 1.2
    assert peak <= 1.0 and commanded <= 0.9 + 1e-6


def test_a_voice_faster_than_the_estimate_is_caught_up_with(builtin_kb, annotator_kb):
    # No measure(): the timeline is the estimate and the voice says it all in 60 % of the time.
    voice = ClockVoice(0.4, measures=False)
    prepared, spans, gestures, silent, end, peak, commanded = _tell(builtin_kb, annotator_kb, voice)
    cues = prepared.timeline.of(SpeechCue)
    early = sum(c.duration_s - (b - a) for c, (a, b) in zip(cues, spans))
    assert early > 1.5
    # Without re-timing the whole of that would be silence; the clock catches up at 3x.
    assert end < prepared.timeline.duration_s - 0.5 * early
    assert silent < 0.45 * early
    assert peak <= 1.0 and commanded <= 0.9 + 1e-6


def test_a_quotation_and_its_tag_are_one_utterance_and_speed_keeps_joints_within_limits(builtin_kb, annotator_kb):
    voice = ClockVoice(0.5, measures=False)
    *_rest, peak, commanded = _tell(builtin_kb, annotator_kb, voice, story=QUOTE,
                                    speed=2.0)
    # Twice the story's pace and a catch-up on top: still within 90 % per second of robot time.
    assert peak <= 1.0 and commanded <= 0.9 + 1e-6
    said = [text for _a, _b, text in voice.spans]
    assert said[-3:] == ["The Reply", "'Oh, very badly indeed!' she replied.", "Then she slept."]


PACED = ("import struct, sys, time\n"
         "out = open(sys.argv[1], 'ab'); h = sys.stdin.buffer.read(44); out.write(h)\n"
         "rate = struct.unpack('<I', h[24:28])[0] * 2; t0 = time.perf_counter(); n = 0\n"
         "while chunk := sys.stdin.buffer.read(4096):\n"
         "    out.write(chunk); n += len(chunk)\n"
         "    time.sleep(max(0.0, n / rate - (time.perf_counter() - t0)))\n")


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_espeak_voice_is_timed_before_the_story_and_heard_as_laid_out(builtin_kb, annotator_kb, tmp_path):
    from narrob_agent.narrate.storyteller import EspeakVoice

    class Timed(EspeakVoice):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.spans = []

        def speak(self, text, rate_wpm, pitch):
            start = time.perf_counter()
            super().speak(text, rate_wpm, pitch)
            self.spans.append((start, time.perf_counter(), text))

    out = tmp_path / "heard.raw"
    voice = Timed([sys.executable, "-S", "-c", PACED, str(out)], voice="en-us+f3")
    prepared, spans, _gestures, silent, _end, peak, _commanded = _tell(builtin_kb, annotator_kb, voice, story=QUOTE)
    cues = prepared.timeline.of(SpeechCue)
    # The timeline holds the audio's own lengths, each heard for that long, all of it played
    # (espeak-ng: 22050 samples of 2 bytes a second, a 44-byte header an utterance).
    for cue, (a, b) in zip(cues, spans):
        assert b - a == pytest.approx(cue.duration_s, abs=0.6), cue.text  # a player's start-up under load
    heard_s = (out.stat().st_size - 44 * len(cues)) / (22050 * 2)
    assert heard_s == pytest.approx(sum(c.duration_s for c in cues), rel=0.03)
    assert silent <= 0.35
    assert peak <= 1.0


@pytest.fixture(scope="module")
def annotator_kb(builtin_kb):
    from narrob_agent.narrate import Annotator

    return Annotator(builtin_kb.labels())
