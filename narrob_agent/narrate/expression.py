"""How the robot shows an Ekman emotion: the colour of its eyes and the tilt of its head
(the communicative channels the paper names, beside the voice's rate and pitch)."""

from __future__ import annotations

from types import MappingProxyType

#: Emotion -> (eye LED colour, RGB in [0, 1]; head pitch in rad, + is down).
EXPRESSIONS = MappingProxyType({
    "joy": ((1.0, 0.85, 0.1), -0.15),
    "sadness": ((0.1, 0.2, 0.9), 0.3),
    "anger": ((1.0, 0.05, 0.0), 0.1),
    "fear": ((0.6, 0.1, 0.9), 0.2),
    "surprise": ((1.0, 1.0, 1.0), -0.25),
    "disgust": ((0.2, 0.8, 0.1), 0.15),
    "neutral": ((0.2, 0.6, 1.0), 0.0),
})


def express(robot, emotion: str) -> float:
    """Colour the eyes for ``emotion`` and aim the head; returns the head pitch used."""
    rgb, pitch = EXPRESSIONS.get(emotion, EXPRESSIONS["neutral"])
    robot.set_led("eyes", rgb)
    robot.set_targets("HeadPitch", [pitch])
    return pitch
