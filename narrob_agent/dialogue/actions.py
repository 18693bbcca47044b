"""The typed actions a dialogue turn asks for.

S-AIML action tags (``<startrecording/>``, ``<perform>``, ``<narrate>`` ...) never touch the
robot, the gesture module or the knowledge base: they only append one of these frozen
dataclasses to the turn. The caller (:mod:`narrob_agent.agent`) carries them out and, where
the dialogue needs to know how it went, feeds the outcome back as predicates and an event.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, fields

from narrob_agent.errors import NarrobError


@dataclass(frozen=True)
class Action:
    """Base class of every action; ``name`` is the class name used in scripts and logs."""

    @property
    def name(self) -> str:
        return type(self).__name__

    def to_json(self) -> dict:
        return {"action": self.name, **asdict(self)}

    def __str__(self) -> str:
        """``Name(arg, ...)``: the form scripted dialogues write in ``A:`` lines."""
        args = ", ".join(repr(getattr(self, f.name)) for f in fields(self))
        return f"{self.name}({args})"


@dataclass(frozen=True)
class StartRecording(Action):
    """Start capturing skeleton frames from the configured source."""


@dataclass(frozen=True)
class StopRecording(Action):
    """Stop capturing; the recording becomes the session's last recording."""


@dataclass(frozen=True)
class DiscardRecording(Action):
    """Forget the session's last recording (the user said it was not reproduced well)."""


@dataclass(frozen=True)
class PlayBack(Action):
    """Replay the session's last recording on the robot (mode 2 of the gesture module)."""


@dataclass(frozen=True)
class PerformGesture(Action):
    """Perform a gesture that the knowledge base knows, by name or label."""

    gesture: str


@dataclass(frozen=True)
class LabelLastRecording(Action):
    """Save the last recording in the knowledge base with this label (and its lemma)."""

    label: str


@dataclass(frozen=True)
class StartNarration(Action):
    """Tell a story that the knowledge base knows, by name or title."""

    story: str


@dataclass(frozen=True)
class StopNarration(Action):
    """Stop the story being told."""


@dataclass(frozen=True)
class ExpressEmotion(Action):
    """Show an Ekman emotion (or ``neutral``) with LEDs and posture."""

    emotion: str


#: Every action type by name: the registry the S-AIML tags, scripts and logs use.
ACTIONS: dict[str, type[Action]] = {cls.__name__: cls for cls in (
    StartRecording, StopRecording, DiscardRecording, PlayBack, PerformGesture,
    LabelLastRecording, StartNarration, StopNarration, ExpressEmotion)}

#: The emotions ExpressEmotion accepts.
EMOTIONS = ("anger", "disgust", "fear", "joy", "sadness", "surprise", "neutral")


def action_from_json(obj: dict) -> Action:
    """The inverse of :meth:`Action.to_json` (used when a session log is replayed)."""
    cls = ACTIONS.get(obj.get("action", ""))
    if cls is None:
        raise NarrobError(f"unknown action {obj.get('action')!r} in a session log")
    return cls(**{f.name: obj[f.name] for f in fields(cls)})


_CALL = re.compile(r"^\s*([A-Za-z]+)\s*(?:\((.*)\))?\s*$", re.S)


def parse_action(text: str) -> tuple[str, tuple[str, ...]]:
    """Split ``PerformGesture("come here")`` into its name and string arguments.

    Used by scripted dialogues; arguments are quoted strings (single or double quotes) or
    bare words. Raises NarrobError on anything else.
    """
    m = _CALL.match(text)
    if not m or m.group(1) not in ACTIONS:
        raise NarrobError(f"not an action: {text.strip()!r}; known: {', '.join(ACTIONS)}")
    args_text = (m.group(2) or "").strip()
    args: list[str] = []
    if args_text:
        for part in re.findall(r"\"((?:[^\"\\]|\\.)*)\"|'((?:[^'\\]|\\.)*)'|([^,\s][^,]*)", args_text):
            value = next(p for p in part if p != "") if any(part) else ""
            args.append(value.strip() if part[2] else value)
    return m.group(1), tuple(args)
