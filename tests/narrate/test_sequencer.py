"""The narration timeline (pure) and its performance on the simulated Pepper."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.gestures.records import Recording
from narrob_agent.narrate.doc import GestureTag, Mood, Sentence, SentenceAnnotation, Token
from narrob_agent.narrate.expression import EXPRESSIONS
from narrob_agent.narrate.player import perform
from narrob_agent.narrate.sequencer import (ExpressionCue, GestureCue, SequencerConfig, SpeechCue,
                                            sequence, speech_seconds)


def _sentence(index: int, text: str, start: int, trigger: str | None, gesture: str | None,
              emotion: str = "neutral", weight: float = 0.0) -> SentenceAnnotation:
    tokens, pos = [], 0
    for i, word in enumerate(text.split()):
        at = text.index(word, pos)
        tokens.append(Token(i, word, word.lower(), "VERB", 0, "ROOT" if i == 0 else "dep", start + at, start + at + len(word)))
        pos = at + len(word)
    tags = ()
    if gesture is not None:
        k = next(t.i for t in tokens if t.text.strip(".,") == trigger)
        tags = (GestureTag(gesture, k, trigger, 1.0, "test"),)
    return SentenceAnnotation(index, Sentence(text, start, start + len(text), tuple(tokens)), tags,
                              Mood(emotion, weight, {}))


STORY = [
    _sentence(0, "Once upon a time a girl lived by the sea.", 0, None, None),
    _sentence(1, "One night she heard the thunder and cried.", 42, "cried", "CryGesture", "sadness", 0.6),
]


def test_speech_time_follows_words_and_rate():
    config = SequencerConfig(words_per_minute=120)
    assert speech_seconds("one two three four", 100, config) == pytest.approx(2.0)
    assert speech_seconds("one two three four", 200, config) == pytest.approx(1.0)
    assert speech_seconds("Oh!", 100, config) == config.min_sentence_s


def test_gesture_starts_at_its_trigger_word_and_the_next_sentence_waits_for_it():
    long_gesture = {"CryGesture": 5.0}
    story = STORY + [_sentence(2, "The end.", 85, None, None)]
    timeline = sequence(story, long_gesture, SequencerConfig(words_per_minute=150, pause_s=0.5))
    speech = timeline.of(SpeechCue)
    (cry,) = timeline.of(GestureCue)
    assert [s.sentence for s in speech] == [0, 1, 2]
    # "cried" is near the end of sentence 1, so the gesture starts late in its speech.
    fraction = STORY[1].text.index("cried") / len(STORY[1].text)
    assert cry.start_s == pytest.approx(speech[1].start_s + fraction * speech[1].duration_s)
    assert cry.trigger == "cried" and cry.duration_s == 5.0
    # ^wait: sentence 2 starts only after the gesture ends (plus the pause).
    assert speech[2].start_s == pytest.approx(cry.start_s + 5.0 + 0.5)
    # Sad sentences are said slower and lower than neutral ones.
    assert speech[1].rate < speech[0].rate and speech[1].pitch < speech[0].pitch
    moods = timeline.of(ExpressionCue)
    assert [m.emotion for m in moods] == ["neutral", "sadness", "neutral"]
    assert timeline.duration_s == pytest.approx(speech[2].start_s + speech[2].duration_s)
    starts = [c.start_s for c in timeline.cues]
    assert starts == sorted(starts)
    json.dumps(timeline.to_json())  # serialisable


def test_unknown_gestures_are_not_performed_and_bad_durations_refused():
    assert sequence(STORY, {}).of(GestureCue) == ()
    with pytest.raises(NarrobError, match="2 sentences"):
        sequence(STORY, {}, speech_durations=[1.0])
    with pytest.raises(NarrobError, match="words_per_minute"):
        SequencerConfig(words_per_minute=0)


def test_the_robot_performs_the_gesture_and_shows_the_mood():
    from narrob_agent.robot.sim import SimPepper

    times = np.linspace(0, 1.0, 31)
    angles = np.zeros((31, 12))
    angles[:, 0] = np.linspace(1.5, -1.0, 31)   # LShoulderPitch: the left arm rises
    angles[:, 1] = 0.2
    angles[:, 3] = -0.5
    angles[:, 6] = 1.5
    angles[:, 7] = -0.2
    angles[:, 9] = 0.5
    rec = Recording.from_angles(times, angles, source="test")
    timeline = sequence(STORY, {"CryGesture": rec.duration_s}, speech_durations=[1.0, 2.0])
    (cry,) = timeline.of(GestureCue)
    seen = {}
    with SimPepper() as robot:
        def watch(t):
            if abs(t - (cry.start_s + cry.duration_s - 0.05)) < 0.02:
                seen["arm"] = robot.angles(["LShoulderPitch"])["LShoulderPitch"]
                seen["eyes"] = robot.led("eyes")
        frames = perform(timeline, robot, {"CryGesture": rec}, fps=50, on_frame=watch)
        final = robot.angles(["LShoulderPitch"])["LShoulderPitch"]
    assert frames >= int(timeline.duration_s * 50)
    assert seen["arm"] < -0.5                 # the arm was up at the end of the gesture
    assert final > 1.0                        # and back at rest afterwards
    assert seen["eyes"] == pytest.approx(EXPRESSIONS["sadness"][0], abs=1e-6)
    with pytest.raises(NarrobError, match="no recording for gesture CryGesture"):
        with SimPepper() as robot:
            perform(timeline, robot, {})


def test_tell_cli_writes_a_video_and_a_timeline(tmp_path):
    story = tmp_path / "storm.txt"
    story.write_text("The Storm\n\nIt thundered all night. The girl cried bitterly.\n")
    video, timeline = tmp_path / "storm.mp4", tmp_path / "storm.json"
    proc = subprocess.run([sys.executable, "-m", "narrob_agent", "tell", str(story), "--kb", str(tmp_path / "kb"),
                           "--video", str(video), "--timeline", str(timeline), "--size", "160x120", "--fps", "10"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "3 sentences" in proc.stdout and video.stat().st_size > 1000
    cues = json.loads(timeline.read_text())
    gestures = [c["gesture"] for c in cues if c["cue"] == "gesture"]
    assert "ThunderGesture" in gestures and "CryGesture" in gestures
    bad = subprocess.run([sys.executable, "-m", "narrob_agent", "tell", "No Such Story", "--kb", str(tmp_path / "kb")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.startswith("error: No Such Story:") and bad.stderr.count("\n") == 1
