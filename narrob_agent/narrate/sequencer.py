"""From annotated sentences to a timeline: when the robot says each sentence, when each
gesture starts and how long it lasts, and which mood it shows meanwhile.

A pure function of its inputs: it never touches the robot (the player does), so plain
asserts test it. Timing follows ALAnimatedSpeech's ``^start(g) ... ^wait(g)``: a gesture
starts at its trigger word and the next sentence waits until both the speech and the gesture
are done.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.doc import SentenceAnnotation
from narrob_agent.narrate.formats import voice_for


@dataclass(frozen=True)
class SpeechCue:
    """Say ``text`` from ``start_s`` for ``duration_s`` at ``rate`` and ``pitch`` percent."""

    start_s: float
    duration_s: float
    sentence: int
    text: str
    rate: int
    pitch: int


@dataclass(frozen=True)
class GestureCue:
    """Perform ``gesture`` (its recording) from ``start_s``; triggered by the word ``trigger``."""

    start_s: float
    duration_s: float
    sentence: int
    gesture: str
    trigger: str


@dataclass(frozen=True)
class ExpressionCue:
    """Show ``emotion`` (eye colour, head) while sentence ``sentence`` lasts."""

    start_s: float
    duration_s: float
    sentence: int
    emotion: str
    weight: float


Cue = SpeechCue | GestureCue | ExpressionCue


@dataclass(frozen=True)
class Timeline:
    """Every cue of a story, ordered by start time, and the story's length in seconds."""

    cues: tuple[Cue, ...]
    duration_s: float

    def of(self, kind: type) -> tuple:
        return tuple(c for c in self.cues if isinstance(c, kind))

    def to_json(self) -> list[dict]:
        return [{"cue": type(c).__name__.removesuffix("Cue").lower(), **vars(c)} for c in self.cues]


@dataclass(frozen=True)
class SequencerConfig:
    """How fast the robot speaks and how it paces the story.

    Attributes:
        words_per_minute: speaking speed at rate 100 (Pepper's default voice says about 150).
        pause_s: silence between sentences.
        min_sentence_s: the shortest time a sentence takes (a one-word line still gets a beat).
    """

    words_per_minute: float = 150.0
    pause_s: float = 0.35
    min_sentence_s: float = 0.6

    def __post_init__(self) -> None:
        if not 30 <= self.words_per_minute <= 600:
            raise NarrobError(f"words_per_minute must be 30 to 600; got {self.words_per_minute}")
        if not 0 <= self.pause_s <= 10 or not 0 <= self.min_sentence_s <= 10:
            raise NarrobError("pause_s and min_sentence_s must be 0 to 10 seconds")


_WORD = re.compile(r"\w+(?:['’]\w+)*")


def speech_seconds(text: str, rate: int, config: SequencerConfig = SequencerConfig()) -> float:
    """An estimate of how long ``text`` takes to say at ``rate`` percent."""
    words = len(_WORD.findall(text))
    seconds = words / (config.words_per_minute * rate / 100.0 / 60.0)
    return max(seconds, config.min_sentence_s)


def sequence(annotations: Sequence[SentenceAnnotation], gesture_durations: Mapping[str, float],
             config: SequencerConfig = SequencerConfig(),
             speech_durations: Sequence[float] | None = None) -> Timeline:
    """Lay a story's sentences, gestures and moods out in time.

    Args:
        annotations: the annotated sentences, in order.
        gesture_durations: seconds each known gesture lasts (its recording's duration);
            a gesture tag without an entry is not performed.
        speech_durations: the measured length of each sentence's audio, when it was
            synthesised; otherwise the length is estimated from its words and rate.
    """
    if speech_durations is not None and len(speech_durations) != len(annotations):
        raise NarrobError(f"{len(speech_durations)} speech durations for {len(annotations)} sentences")
    cues: list[Cue] = []
    t = 0.0
    for i, ann in enumerate(annotations):
        rate, pitch = voice_for(ann.mood)
        text = " ".join(ann.text.split())
        said = speech_durations[i] if speech_durations is not None else speech_seconds(text, rate, config)
        gesture = _gesture_cue(ann, t, said, gesture_durations)
        # ^wait: a sentence ends when both its speech and its gesture have.
        end = max(t + said, gesture.start_s + gesture.duration_s if gesture else 0.0)
        cues.append(ExpressionCue(t, end - t, ann.index, ann.mood.emotion, ann.mood.weight))
        cues.append(SpeechCue(t, said, ann.index, text, rate, pitch))
        if gesture is not None:
            cues.append(gesture)
        t = end + config.pause_s
    total = max(t - config.pause_s, 0.0) if annotations else 0.0
    # A stable sort keeps an expression before the speech that starts with it.
    return Timeline(tuple(sorted(cues, key=lambda c: c.start_s)), total)


def _gesture_cue(ann: SentenceAnnotation, t: float, said: float,
                 durations: Mapping[str, float]) -> GestureCue | None:
    tag = ann.gesture
    if tag is None or tag.gesture not in durations:
        return None
    tokens = ann.sentence.tokens
    offset = (tokens[tag.trigger_index].start_char - ann.sentence.start_char
              if 0 <= tag.trigger_index < len(tokens) else 0)
    # The gesture starts when the voice reaches the trigger word.
    start = t + said * offset / max(len(ann.sentence.text), 1)
    return GestureCue(start, float(durations[tag.gesture]), ann.index, tag.gesture, tag.trigger_text)
