"""Body language while the robot speaks, layered under the gestures.

What a real Pepper does with ALSpeakingMovement's contextual mode, and what BEAT (Cassell,
Vilhjálmsson and Bickmore, 2001) places from the text: the robot breathes and sways a little
all the time (hip and knee, as Pepper balances on them); while it speaks it leans towards the
listener, holds its forearms a little up, strikes a beat with one hand on each word that is
new to the story or stressed, nods at the end of each phrase, and looks away at the start of
an utterance and back at the listener at its end. A gesture's own posture (the bow's hip) is
in its recording, not here: the player adds it on top of this layer.

:func:`plan` reads a :class:`~narrob_agent.narrate.sequencer.Timeline` once (a pure function:
the same story always moves the same way); :meth:`BodyPlan.offsets` gives the joint offsets
at any story time, in :data:`~narrob_agent.robot.joints.JOINT_NAMES` order, as a smooth
function of time (no step, so the player's velocity limits are never the ones doing the work).
"""

from __future__ import annotations

import bisect
import math
import re
from dataclasses import dataclass

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.sequencer import ExpressionCue, SpeechCue, Timeline
from narrob_agent.robot.joints import JOINT_NAMES

_J = {name: i for i, name in enumerate(JOINT_NAMES)}

#: How much each mood animates the body (beats, nods, sway), at full weight.
ENERGY = {"joy": 1.3, "anger": 1.4, "surprise": 1.3, "fear": 1.1, "sadness": 0.55, "disgust": 0.8, "neutral": 1.0}

#: Words that never carry a beat (BEAT puts beats on new information, not on function words).
_FUNCTION_WORDS = frozenset("""a an the and or but if then so as at by for from in into of on onto to with
without over under up down out off about after before again all am are be been being can could did do does
doing had has have having he her hers herself him himself his i is it its itself me my myself no nor not now
our ours she should than that their theirs them themselves there these they this those too very was we were
what when where which while who whom why will would you your yours yourself said says say one once upon""".split())  # noqa: SIM905


@dataclass(frozen=True)
class BodyConfig:
    """Amplitudes (radians) and rhythms of the body language.

    Attributes:
        breath_period_s, breath: a breath's length and how much it lifts the shoulders and head.
        sway_period_s, sway: the slow side-to-side sway of the hip (and knee).
        lean: how far the hip leans towards the listener while speaking.
        beat: the lift of a forearm into a beat (elbow, shoulder) on a new or stressed word.
        beat_s: a beat's length; beat_gap_s: the least time between two beats.
        nod: the head's dip at the end of a phrase; nod_s its length.
        gaze: how far the head turns away at the start of an utterance.
        speaking_arms: the forearms raised a little while speaking (the talking posture).
    """

    breath_period_s: float = 3.8
    breath: float = 0.035
    sway_period_s: float = 9.0
    sway: float = 0.05
    lean: float = 0.06
    beat: float = 0.22
    beat_s: float = 0.45
    beat_gap_s: float = 0.7
    nod: float = 0.11
    nod_s: float = 0.55
    gaze: float = 0.22
    speaking_arms: float = 0.18

    def __post_init__(self) -> None:
        for name in ("breath", "sway", "lean", "beat", "nod", "gaze", "speaking_arms"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 0.6):
                raise NarrobError(f"body language: {name} must be 0 to 0.6 rad; got {value!r}")
        if min(self.breath_period_s, self.sway_period_s, self.beat_s, self.nod_s) <= 0:
            raise NarrobError("body language: periods and lengths must be positive")


def _bump(x: np.ndarray | float) -> np.ndarray | float:
    """A raised-cosine bump on [0, 1] (0 outside): smooth at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(2 * np.pi * x)


def _ease(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x)


@dataclass(frozen=True)
class _Utterance:
    start: float
    end: float
    energy: float


class BodyPlan:
    """The body language of one timeline; :meth:`offsets` at any story time."""

    def __init__(self, timeline: Timeline, config: BodyConfig | None = None):
        self.config = config or BodyConfig()
        c = self.config
        moods = list(timeline.of(ExpressionCue))
        mood_starts = [m.start_s for m in moods]

        def energy_at(t: float) -> float:
            k = bisect.bisect_right(mood_starts, t) - 1
            if k < 0:
                return 1.0
            m = moods[k]
            return 1.0 + (ENERGY.get(m.emotion, 1.0) - 1.0) * min(max(m.weight, 0.0), 1.0) ** 0.5

        self.utterances: list[_Utterance] = []
        beats: list[tuple[float, float, int]] = []   # (time, amplitude, side: 0 right, 1 left)
        nods: list[tuple[float, float]] = []         # (time, amplitude)
        gazes: list[tuple[float, float, float]] = []  # (start, end, side yaw)
        seen: set[str] = set()
        side = 0
        for n, cue in enumerate(timeline.of(SpeechCue)):
            energy = energy_at(cue.start_s + 1e-6)
            self.utterances.append(_Utterance(cue.start_s, cue.start_s + cue.duration_s, energy))
            text = cue.text
            length = max(len(text), 1)
            last_beat = -1e9
            for m in re.finditer(r"\w+(?:['’]\w+)*", text):
                word = m.group(0)
                low = word.lower()
                when = cue.start_s + cue.duration_s * m.start() / length
                new = low not in seen and low not in _FUNCTION_WORDS and len(low) >= 3
                stressed = len(low) >= 7 or (word[0].isupper() and m.start() > 0 and low not in _FUNCTION_WORDS)
                seen.add(low)
                if (new or stressed) and when - last_beat >= c.beat_gap_s:
                    beats.append((when, c.beat * energy * (1.0 if new else 0.7), side))
                    side = 1 - side if len(beats) % 3 == 0 else side
                    last_beat = when
            for m in re.finditer(r"[,;:.!?]+", text):
                when = cue.start_s + cue.duration_s * m.end() / length
                final = m.end() >= len(text.rstrip("'\"’” ")) - 1
                nods.append((when - c.nod_s * 0.35, c.nod * energy * (1.0 if final or m.group(0)[0] in ".!?" else 0.6)))
            # Look away at the start of an utterance (alternating sides), back at its end.
            away = (1 if n % 2 == 0 else -1) * c.gaze * (0.6 + 0.4 * ((n * 7919) % 5) / 4)
            gazes.append((cue.start_s, cue.start_s + 0.6 * cue.duration_s, away))
        self._beats = sorted(beats)
        self._beat_times = [b[0] for b in self._beats]
        self._nods = sorted(nods)
        self._nod_times = [x[0] for x in self._nods]
        self._gazes = gazes
        self._gaze_starts = [g[0] for g in gazes]
        self._utterance_starts = [u.start for u in self.utterances]

    def speaking(self, t: float) -> float:
        """How much the robot is speaking at ``t`` (0 to 1, eased in and out over 0.3 s)."""
        k = bisect.bisect_right(self._utterance_starts, t + 0.3) - 1
        best = 0.0
        for u in self.utterances[max(k - 1, 0):k + 1]:
            rise = _ease((t - u.start + 0.3) / 0.3)
            fall = _ease((u.end + 0.3 - t) / 0.3)
            best = max(best, min(rise, fall))
        return best

    def energy(self, t: float) -> float:
        k = bisect.bisect_right(self._utterance_starts, t) - 1
        return self.utterances[k].energy if k >= 0 else 1.0

    def offsets(self, t: float, gesture_presence: float = 0.0) -> np.ndarray:
        """Joint offsets at story time ``t`` (JOINT_NAMES order). ``gesture_presence`` (0-1)
        is how much a gesture holds the arms and head now: the arm beats and the talking
        posture give way to it, the head's part shrinks, the legs keep theirs."""
        c = self.config
        out = np.zeros(len(JOINT_NAMES))
        free = 1.0 - min(max(gesture_presence, 0.0), 1.0)
        speak = self.speaking(t)
        energy = self.energy(t)
        # Breathing and sway, always.
        breath = math.sin(2 * math.pi * t / c.breath_period_s)
        out[_J["LShoulderPitch"]] -= c.breath * breath * free
        out[_J["RShoulderPitch"]] -= c.breath * breath * free
        out[_J["HeadPitch"]] -= 0.5 * c.breath * breath
        out[_J["HipPitch"]] -= 0.3 * c.breath * breath
        sway = math.sin(2 * math.pi * t / c.sway_period_s)
        out[_J["HipRoll"]] += c.sway * sway * energy ** 0.5
        out[_J["KneePitch"]] += 0.3 * c.sway * math.sin(2 * math.pi * t / (c.sway_period_s * 0.77) + 1.0)
        out[_J["HeadYaw"]] += 0.4 * c.sway * math.sin(2 * math.pi * t / (c.sway_period_s * 1.3) + 2.0)
        # Leaning in and the talking posture while speaking.
        out[_J["HipPitch"]] -= c.lean * speak
        arms = c.speaking_arms * speak * free * energy
        out[_J["RShoulderPitch"]] -= 0.6 * arms
        out[_J["LShoulderPitch"]] -= 0.4 * arms
        out[_J["RElbowRoll"]] += arms
        out[_J["LElbowRoll"]] -= 0.7 * arms
        # Beats on new and stressed words: the forearm lifts into the word and drops on it.
        k = bisect.bisect_left(self._beat_times, t - c.beat_s)
        while k < len(self._beats) and self._beats[k][0] <= t + c.beat_s:
            when, amp, side = self._beats[k]
            x = (t - (when - 0.6 * c.beat_s)) / c.beat_s
            b = float(_bump(x)) * amp
            if side == 0:
                out[_J["RElbowRoll"]] += b * free
                out[_J["RShoulderPitch"]] -= 0.5 * b * free
            else:
                out[_J["LElbowRoll"]] -= b * free
                out[_J["LShoulderPitch"]] -= 0.5 * b * free
            out[_J["HeadPitch"]] += 0.15 * b
            k += 1
        # Nods at phrase ends.
        k = bisect.bisect_left(self._nod_times, t - c.nod_s)
        while k < len(self._nods) and self._nods[k][0] <= t:
            when, amp = self._nods[k]
            out[_J["HeadPitch"]] += float(_bump((t - when) / c.nod_s)) * amp * (0.5 + 0.5 * free)
            k += 1
        # Gaze: away at an utterance's start, back to the listener by its last third.
        k = bisect.bisect_right(self._gaze_starts, t) - 1
        if k >= 0:
            start, end, away = self._gazes[k]
            if t < end + 0.8:
                g = _ease((t - start) / 0.5) * (1.0 - _ease((t - end) / 0.8))
                out[_J["HeadYaw"]] += away * g * (0.4 + 0.6 * free)
                out[_J["HeadPitch"]] -= 0.15 * abs(away) * g
        return out


def plan(timeline: Timeline, config: BodyConfig | None = None) -> BodyPlan:
    """The body language of ``timeline``."""
    return BodyPlan(timeline, config)


def blink(t: float, period_s: float = 4.2, length_s: float = 0.14) -> float:
    """How closed the eyes are at ``t`` (0 open, 1 shut): a blink every few seconds, at
    irregular but fixed times (the same story blinks the same way)."""
    n = math.floor(t / period_s)
    # A fixed pseudo-random offset per period, so blinks do not tick like a clock.
    offset = ((n * 2654435761) % 1000) / 1000.0 * (period_s - length_s)
    x = (t - n * period_s - offset) / length_s
    return float(_bump(x)) if 0.0 <= x <= 1.0 else 0.0


__all__ = ["ENERGY", "BodyConfig", "BodyPlan", "blink", "plan"]
