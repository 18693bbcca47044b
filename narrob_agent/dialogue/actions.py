"""The typed actions a dialogue turn asks for, each declared once.

S-AIML action tags (``<startrecording/>``, ``<perform>``, ``<narrate>`` ...) never touch the
robot, the gesture module or the knowledge base: they only append one of these frozen
dataclasses to the turn. The caller (:mod:`narrob_agent.agent`) carries them out and feeds
the outcome back to the engine as predicates and an ``<event>``.

Everything about an action is in its :func:`declare` line: the S-AIML tag and its
arguments (attribute, ``<param>`` or content), the ``<event>`` reported when it worked, and
the ``<event>`` plus the predicate holding the message when it failed. The compiler
(``saiml.py``), the interpreter (``kernel.py``) and the agent all read :data:`DECLARATIONS`,
so a new action is one class here and one handler in the agent.
"""

from __future__ import annotations

import re
from dataclasses import MISSING, asdict, dataclass, fields

from narrob_agent.emotions import EMOTIONS, NEUTRAL
from narrob_agent.errors import NarrobError


@dataclass(frozen=True)
class Arg:
    """One argument of an action tag.

    ``field`` is the dataclass field, ``attr`` the S-AIML attribute or ``<param>`` name
    (the field's name unless given). With ``choices``, a value outside them becomes
    ``fallback`` at run time (or fails when there is none); a literal attribute outside them
    fails when the file is compiled.
    """

    field: str
    attr: str = ""
    choices: tuple[str, ...] = ()
    fallback: str | None = None

    @property
    def name(self) -> str:
        return self.attr or self.field


@dataclass(frozen=True)
class Declaration:
    """How one action is written in S-AIML and how its outcome is reported."""

    cls: type
    tag: str
    args: tuple[Arg, ...]
    success: str | None        # the <event> reported when it worked (None: nothing)
    failure: str | None        # the <event> reported when it failed (None: only logged)
    error: str | None          # the predicate that holds the failure's message

    @property
    def name(self) -> str:
        return self.cls.__name__

    def kind(self, arg: Arg) -> str:
        """``"bool"`` or ``"str"``: the field's type."""
        for f in fields(self.cls):
            if f.name == arg.field:
                return "bool" if str(f.type) in ("bool", "<class 'bool'>") else "str"
        raise KeyError(arg.field)

    def required(self, arg: Arg) -> bool:
        f = next(f for f in fields(self.cls) if f.name == arg.field)
        return f.default is MISSING

    def make(self, values: dict[str, str]) -> Action:
        """The action from its arguments' text, by S-AIML name (missing optional ones default)."""
        kwargs: dict[str, object] = {}
        for arg in self.args:
            if arg.name not in values:
                if self.required(arg):
                    raise NarrobError(f"<{self.tag}> needs its {arg.name!r} argument")
                continue
            raw = " ".join(str(values[arg.name]).split())
            if self.kind(arg) == "bool":
                kwargs[arg.field] = parse_bool(raw, f"<{self.tag} {arg.name}>")
                continue
            if arg.choices:
                raw = raw.lower()
                if raw not in arg.choices:
                    if arg.fallback is None:
                        raise NarrobError(f"<{self.tag}> {arg.name}={raw!r} is not one of {', '.join(arg.choices)}")
                    raw = arg.fallback
            kwargs[arg.field] = raw
        return self.cls(**kwargs)


def parse_bool(text: str, where: str) -> bool:
    value = text.strip().lower()
    if value in ("true", "yes", "1", "on"):
        return True
    if value in ("false", "no", "0", "off", ""):
        return False
    raise NarrobError(f"{where}: expected true or false, not {text!r}")


#: Every action's declaration by action name, in declaration order.
DECLARATIONS: dict[str, Declaration] = {}


def declare(tag: str, *args: str | Arg, success: str | None = None, failure: str | None = None,
            error: str | None = None):
    """Class decorator: declare an action's tag, arguments and outcomes (see the module doc)."""
    if (failure is None) != (error is None):
        raise ValueError("a failure event and its error predicate go together")

    def deco(cls):
        decl = Declaration(cls, tag, tuple(a if isinstance(a, Arg) else Arg(a) for a in args),
                           success, failure, error)
        names = {f.name for f in fields(cls)}
        if {a.field for a in decl.args} != names:
            raise ValueError(f"{cls.__name__}: declared arguments differ from its fields")
        DECLARATIONS[cls.__name__] = decl
        return cls

    return deco


@dataclass(frozen=True)
class Action:
    """Base class of every action; ``name`` is the class name used in scripts and logs."""

    @property
    def name(self) -> str:
        return type(self).__name__

    @property
    def declaration(self) -> Declaration:
        return DECLARATIONS[self.name]

    def to_json(self) -> dict:
        return {"action": self.name, **asdict(self)}

    def arg_values(self) -> tuple:
        """The arguments in order, without trailing ones left at their default."""
        values = [(getattr(self, f.name), f.default) for f in fields(self)]
        while values and values[-1][1] is not MISSING and values[-1][0] == values[-1][1]:
            values.pop()
        return tuple(v for v, _ in values)

    def __str__(self) -> str:
        """``Name(arg, ...)``: the form scripted dialogues write in ``A:`` lines."""
        return f"{self.name}({', '.join(repr(v) for v in self.arg_values())})"


# -- gesture acquisition ----------------------------------------------------------------------
@declare("startrecording", failure="recording failed", error="recording_error")
@dataclass(frozen=True)
class StartRecording(Action):
    """Start capturing skeleton frames from the configured source."""


@declare("stoprecording", success="recording stopped", failure="recording failed", error="recording_error")
@dataclass(frozen=True)
class StopRecording(Action):
    """Stop capturing; the recording becomes the session's last recording
    (``recording_frames`` says how many frames it has)."""


@declare("discardrecording")
@dataclass(frozen=True)
class DiscardRecording(Action):
    """Forget the session's last recording (the user said it was not reproduced well)."""


@declare("playback", success="playback done", failure="playback failed", error="playback_error")
@dataclass(frozen=True)
class PlayBack(Action):
    """Replay the session's last recording on the robot (mode 2 of the gesture module)."""


@declare("labelrecording", "label", "replace", success="gesture saved", failure="gesture not saved",
         error="save_error")
@dataclass(frozen=True)
class LabelLastRecording(Action):
    """Save the last recording in the knowledge base with this label (and its lemma); with
    ``replace`` the gestures that already carry the label are removed first."""

    label: str
    replace: bool = False


# -- gestures by dialog -----------------------------------------------------------------------
@declare("perform", "gesture", failure="gesture failed", error="gesture_error")
@dataclass(frozen=True)
class PerformGesture(Action):
    """Perform a gesture that the knowledge base knows, by name or label."""

    gesture: str


@declare("renamegesture", "gesture", "new_name", success="gesture renamed", failure="gesture not renamed",
         error="rename_error")
@dataclass(frozen=True)
class RenameGesture(Action):
    """Give a gesture (by name or label) a new name."""

    gesture: str
    new_name: str


@declare("addlabel", "gesture", "label", success="label added", failure="label not added",
         error="label_error")
@dataclass(frozen=True)
class AddLabel(Action):
    """Give a gesture (by name or label) one more label."""

    gesture: str
    label: str


@declare("removelabel", "gesture", "label", success="label removed", failure="label not removed",
         error="label_error")
@dataclass(frozen=True)
class RemoveLabel(Action):
    """Take a label off a gesture (by name or label)."""

    gesture: str
    label: str


@declare("deletegesture", "gesture", success="gesture deleted", failure="gesture not deleted",
         error="delete_error")
@dataclass(frozen=True)
class DeleteGesture(Action):
    """Remove a gesture (by name or label) and its recording from the knowledge base."""

    gesture: str


@declare("emotion", Arg("emotion", "name", EMOTIONS, NEUTRAL))
@dataclass(frozen=True)
class ExpressEmotion(Action):
    """Show an Ekman emotion (or ``neutral``) with LEDs and posture."""

    emotion: str


# -- the story being told -----------------------------------------------------------------------
@declare("narrate", "story", success="narration started", failure="narration failed",
         error="narration_error")
@dataclass(frozen=True)
class StartNarration(Action):
    """Start telling a story that the knowledge base knows, by name or title; the turn does
    not wait for it ("narration finished" is reported when it ends)."""

    story: str


@declare("stopnarration", success="narration stopped")
@dataclass(frozen=True)
class StopNarration(Action):
    """Stop the story being told; the robot goes back to rest."""


@declare("pausenarration", success="narration paused", failure="narration not paused",
         error="narration_error")
@dataclass(frozen=True)
class PauseNarration(Action):
    """Pause the story at once (a question in the middle, "wait")."""


@declare("resumenarration", success="narration resumed", failure="narration not resumed",
         error="narration_error")
@dataclass(frozen=True)
class ResumeNarration(Action):
    """Go on with a paused story from the sentence it stopped in."""


@declare("skipsentence")
@dataclass(frozen=True)
class SkipSentence(Action):
    """Skip to the next sentence of the story."""


@declare("backsentence")
@dataclass(frozen=True)
class BackSentence(Action):
    """Go back one sentence (the one before the sentence being told)."""


@declare("repeatsentence")
@dataclass(frozen=True)
class RepeatSentence(Action):
    """Say the sentence just heard again (the one being told, or the one before when it
    has only just begun)."""


@declare("restartnarration")
@dataclass(frozen=True)
class RestartNarration(Action):
    """Tell the story again from its first sentence."""


@declare("narrationspeed", Arg("factor", choices=("slower", "faster")))
@dataclass(frozen=True)
class NarrationSpeed(Action):
    """Tell the story slower or faster."""

    factor: str


#: Every action type by name: the registry the S-AIML tags, scripts and logs use.
ACTIONS: dict[str, type[Action]] = {name: decl.cls for name, decl in DECLARATIONS.items()}
#: Action tag -> declaration (the compiler and the interpreter use it).
TAGS: dict[str, Declaration] = {decl.tag: decl for decl in DECLARATIONS.values()}


def action_from_json(obj: dict) -> Action:
    """The inverse of :meth:`Action.to_json` (used when a session log is replayed)."""
    cls = ACTIONS.get(obj.get("action", ""))
    if cls is None:
        raise NarrobError(f"unknown action {obj.get('action')!r} in a session log")
    return cls(**{f.name: obj[f.name] for f in fields(cls) if f.name in obj})


_CALL = re.compile(r"^\s*([A-Za-z]+)\s*(?:\((.*)\))?\s*$", re.DOTALL)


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


__all__ = [  # noqa: RUF022 - the machinery first, then the actions in declaration order
    "Action", "Arg", "Declaration", "DECLARATIONS", "ACTIONS", "TAGS", "EMOTIONS", "declare",
    "action_from_json", "parse_action", "parse_bool",
    "StartRecording", "StopRecording", "DiscardRecording", "PlayBack", "LabelLastRecording",
    "PerformGesture", "RenameGesture", "AddLabel", "RemoveLabel", "DeleteGesture", "ExpressEmotion",
    "StartNarration", "StopNarration", "PauseNarration", "ResumeNarration", "SkipSentence",
    "BackSentence", "RepeatSentence", "RestartNarration", "NarrationSpeed"]
assert set(__all__) >= set(ACTIONS), "every action is exported"
