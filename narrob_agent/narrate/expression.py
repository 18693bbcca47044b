"""How the robot shows an Ekman emotion: the colour of its eyes, ears and shoulders and the
tilt of its head (the communicative channels the paper names, beside the voice's rate and
pitch), graded by the mood's weight and changing smoothly.

:data:`EXPRESSIONS` is the one table of how each emotion shows at full strength; surprise is
turquoise, not white, so it shows on Pepper's white head. :func:`express` shows one at once
(the agent's ExpressEmotion); :class:`Face` is the player's: colours fade from one mood to the
next, the weight (a confidence in [0, 1]) scales how far the eyes and head go, the shoulders
take a paler shade of the mood, the ears glow while the robot speaks, and the eyes blink.
"""

from __future__ import annotations

import math
from types import MappingProxyType

from narrob_agent.errors import NarrobError

#: Emotion -> (eye LED colour, RGB in [0, 1]; head pitch in rad, + is down).
EXPRESSIONS = MappingProxyType({
    "joy": ((1.0, 0.8, 0.05), -0.15),
    "sadness": ((0.1, 0.2, 0.9), 0.3),
    "anger": ((1.0, 0.05, 0.0), 0.1),
    "fear": ((0.6, 0.1, 0.9), 0.2),
    "surprise": ((0.0, 0.95, 0.75), -0.25),
    "disgust": ((0.35, 0.75, 0.05), 0.15),
    "neutral": ((0.2, 0.6, 1.0), 0.0),
})
#: Pepper's idle ear and shoulder colours.
EARS = (0.2, 0.45, 1.0)
SHOULDERS = (0.9, 0.95, 1.0)


def intensity(emotion: str, weight: float) -> float:
    """How strongly a mood shows (0-1): a faint shade for an unsure mood, all of it for a
    sure one; 0 for neutral."""
    if emotion not in EXPRESSIONS or emotion == "neutral":
        return 0.0
    w = min(max(float(weight), 0.0), 1.0) if math.isfinite(weight) else 0.0
    return 0.35 + 0.65 * w


def _mix(a, b, s: float) -> tuple[float, float, float]:
    return tuple(min(max(x + (y - x) * s, 0.0), 1.0) for x, y in zip(a, b))


def look(emotion: str, weight: float = 1.0) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
    """(eye colour, shoulder colour, head pitch) for ``emotion`` at ``weight``."""
    s = intensity(emotion, weight)
    rgb, pitch = EXPRESSIONS.get(emotion, EXPRESSIONS["neutral"])
    neutral_rgb, _ = EXPRESSIONS["neutral"]
    return _mix(neutral_rgb, rgb, s), _mix(SHOULDERS, rgb, 0.6 * s), pitch * s


def express(robot, emotion: str, weight: float = 1.0) -> float:
    """Colour the eyes (and shoulders) for ``emotion`` at once and aim the head; returns the
    head pitch used."""
    eyes, shoulders, pitch = look(emotion, weight)
    robot.set_led("eyes", eyes)
    try:
        robot.set_led("shoulders", shoulders)
    except NarrobError:
        pass  # a robot without shoulder LEDs shows the eyes only
    robot.set_targets("HeadPitch", [pitch])
    return pitch


class Face:
    """The eyes, ears, shoulders and head pitch over time: :meth:`update` once a frame.

    Colours move towards the mood's over ``fade_s`` seconds (no snap at a sentence boundary);
    an LED is only written when its colour has changed visibly (a real robot's LED calls cost).
    """

    def __init__(self, fade_s: float = 0.8):
        self.fade_s = fade_s
        self.reset()

    def reset(self) -> None:
        neutral = EXPRESSIONS["neutral"][0]
        self._eyes = neutral
        self._shoulders = SHOULDERS
        self._pitch = 0.0
        self._t: float | None = None
        self._sent: dict[str, tuple[float, ...]] = {}

    @property
    def head_pitch(self) -> float:
        return self._pitch

    def update(self, robot, emotion: str, weight: float, t: float, speaking: float = 0.0,
               blink: float = 0.0) -> float:
        """Move the face towards ``emotion`` at ``weight`` for story time ``t``; returns the
        head pitch the mood asks for now (the player adds it to the head's other layers)."""
        eyes, shoulders, pitch = look(emotion, weight)
        dt = 0.0 if self._t is None else max(t - self._t, 0.0)
        self._t = t
        s = 1.0 if self.fade_s <= 0 else min(dt / self.fade_s, 1.0)
        self._eyes = _mix(self._eyes, eyes, s)
        self._shoulders = _mix(self._shoulders, shoulders, s)
        self._pitch += (pitch - self._pitch) * s
        lit = 1.0 - 0.92 * min(max(blink, 0.0), 1.0)
        glow = 0.45 + 0.55 * min(max(speaking, 0.0), 1.0) * (0.75 + 0.25 * math.sin(t * 9.0))
        self._send(robot, "eyes", tuple(c * lit for c in self._eyes))
        self._send(robot, "ears", tuple(c * glow for c in EARS))
        self._send(robot, "shoulders", self._shoulders)
        return self._pitch

    def _send(self, robot, group: str, rgb: tuple[float, ...]) -> None:
        last = self._sent.get(group)
        if last is not None and max(abs(a - b) for a, b in zip(last, rgb)) < 1.5 / 255:
            return
        try:
            robot.set_led(group, rgb)
        except NarrobError:  # a robot without that LED group shows the others
            if group == "eyes":
                raise
            return
        self._sent[group] = rgb
