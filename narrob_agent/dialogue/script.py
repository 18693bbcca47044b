"""Scripted dialogues: a transcript format, its parser and a runner that compares.

A script is a text file of lines (``docs/s-aiml.md`` has the full description)::

    # a comment
    @kb empty                 # directive: start from an empty knowledge base (default: builtin)
    @source demo:come-here    # directive: the skeleton source gestures are recorded from
    U: NarRob, please pay attention to this new gesture
    R: Ok. I am waiting and recording          # one reply, exact (spaces collapsed)
    R~ ^I have acquired .*                     # one reply, a regular expression (fullmatch)
    A: StartRecording()                        # the actions, in order (all of them)
    A: none                                    # ... or: this turn asks for no action
    S: recording                               # the state after the turn
    P: last_lemma = come                       # a predicate after the turn
    @restart                                   # a new process: the session resumes from disk

After each ``U:`` line the following ``R``/``R~`` lines must match the turn's replies one
for one (each reply needs a line); ``A:`` lines, when given, must match every action;
``S:`` and ``P:`` are checked when given. The runner stops at the first mismatch and shows
a unified diff of the expected turn against what happened.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from narrob_agent.dialogue.actions import parse_action
from narrob_agent.errors import NarrobError
from narrob_agent.fileio import read_text


@dataclass
class Turn:
    """One user line and what is expected of it."""

    line: int
    text: str
    replies: list[tuple[str, str, int]] = field(default_factory=list)  # (kind "R"/"R~", text, line)
    actions: list[tuple[str, tuple[str, ...], int]] | None = None
    state: tuple[str, int] | None = None
    predicates: list[tuple[str, str, int]] = field(default_factory=list)
    restart_before: bool = False


@dataclass
class Script:
    path: str
    turns: list[Turn]
    kb: str = "builtin"
    source: str = "demo:come-here"


def parse_script(path: str | Path, text: str | None = None) -> Script:
    """Parse a script; a malformed line fails with ``file:line``."""
    where = str(path)
    if text is None:
        # Bounded (NARROB_MAX_SCRIPT_BYTES); a binary file is one line naming the byte.
        text = read_text(path, "script", where)
    if "\x00" in text:
        raise NarrobError(f"{where}: byte {text.index(chr(0))}: a NUL byte; a script is text")
    script = Script(where, [])
    restart = False
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.rstrip()
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        if stripped.startswith("@"):
            word, _, arg = stripped[1:].partition(" ")
            arg = arg.split(" #")[0].strip()
            if word == "kb" and arg in ("builtin", "empty"):
                script.kb = arg
            elif word == "source" and arg:
                script.source = arg
            elif word == "restart" and not arg:
                restart = True
            else:
                raise NarrobError(f"{where}:{number}: unknown directive {stripped!r} "
                                  "(@kb builtin|empty, @source SPEC, @restart)")
            continue
        m = re.match(r"^(U|R~|R|A|S|P)(:|\s)\s?(.*)$", line)
        if not m or (m.group(1) != "R~" and m.group(2) != ":"):
            raise NarrobError(f"{where}:{number}: expected U:, R:, R~, A:, S:, P:, @directive or # comment; "
                              f"got {line[:60]!r}")
        kind, value = m.group(1), m.group(3)
        if kind == "U":
            script.turns.append(Turn(number, value, restart_before=restart))
            restart = False
            continue
        if not script.turns:
            raise NarrobError(f"{where}:{number}: {kind} before the first U: line")
        turn = script.turns[-1]
        if kind in ("R", "R~"):
            if kind == "R~":
                value = value.removeprefix(":")
                try:
                    re.compile(value.strip())
                except re.error as exc:
                    raise NarrobError(f"{where}:{number}: bad regular expression: {exc}") from None
            turn.replies.append((kind, value.strip(), number))
        elif kind == "A":
            turn.actions = [] if turn.actions is None else turn.actions
            if value.strip().lower() != "none":
                try:
                    name, args = parse_action(value)
                except NarrobError as exc:
                    raise NarrobError(f"{where}:{number}: {exc}") from None
                turn.actions.append((name, args, number))
        elif kind == "S":
            turn.state = (value.strip(), number)
        elif kind == "P":
            name, eq, expected = value.partition("=")
            if not eq or not name.strip():
                raise NarrobError(f"{where}:{number}: expected P: name = value")
            turn.predicates.append((name.strip(), expected.strip(), number))
    if not script.turns:
        raise NarrobError(f"{where}: no U: lines")
    return script


@dataclass(frozen=True)
class ScriptResult:
    path: str
    turns_run: int
    ok: bool
    diff: str = ""
    line: int = 0


def _same_reply(kind: str, expected: str, actual: str) -> bool:
    actual = " ".join(actual.split())
    if kind == "R":
        return " ".join(expected.split()) == actual
    return re.fullmatch(expected, actual) is not None


def _action_matches(expected: tuple[str, tuple[str, ...]], action) -> bool:
    name, args = expected
    if action.name != name:
        return False
    values = tuple(str(v) for v in action.arg_values())
    return not args or tuple(a.casefold() for a in args) == tuple(v.casefold() for v in values)


def check_turn(turn: Turn, replies, actions, state: str, predicates: dict) -> tuple[bool, list[str], list[str]]:
    """Compare one turn; returns (ok, expected lines, actual lines) in script form."""
    expected = [f"U: {turn.text}"]
    actual = [f"U: {turn.text}"]
    ok = True
    replies = list(replies)
    for i in range(max(len(turn.replies), len(replies))):
        want = turn.replies[i] if i < len(turn.replies) else None
        got = replies[i] if i < len(replies) else None
        if want is not None:
            expected.append(f"{want[0]}{':' if want[0] == 'R' else ''} {want[1]}")
        if got is not None:
            if want is not None and _same_reply(want[0], want[1], got):
                actual.append(expected[-1])
            else:
                actual.append(f"R: {' '.join(got.split())}")
        if want is None or got is None or not _same_reply(want[0], want[1], got):
            ok = False
    if turn.actions is not None:
        if not turn.actions:
            expected.append("A: none")
        for name, args, _ in turn.actions:
            expected.append(f"A: {name}({', '.join(repr(a) for a in args)})" if args else f"A: {name}()")
        same = len(turn.actions) == len(actions) and all(
            _action_matches((n, a), act) for (n, a, _), act in zip(turn.actions, actions))
        if same:
            actual += expected[len(expected) - max(len(turn.actions), 1):]
        else:
            ok = False
            actual += [f"A: {a}" for a in actions] or ["A: none"]
    if turn.state is not None:
        expected.append(f"S: {turn.state[0]}")
        actual.append(f"S: {state}")
        ok &= turn.state[0] == state
    for name, value, _ in turn.predicates:
        expected.append(f"P: {name} = {value}")
        got = str(predicates.get(name, ""))
        actual.append(f"P: {name} = {got}")
        ok &= " ".join(got.split()).casefold() == " ".join(value.split()).casefold()
    return ok, expected, actual


def run_script(script: Script, make_agent: Callable[[], Any], session: str | None = None) -> ScriptResult:
    """Run a parsed script against agents from ``make_agent()`` (called again at ``@restart``).

    The agent needs ``handle(session, text)`` -> replies/actions/state and ``engine``.
    """
    session = session or re.sub(r"[^A-Za-z0-9_.-]", "-", Path(script.path).stem)[:60] or "script"
    agent = make_agent()
    history: list[str] = []
    for n, turn in enumerate(script.turns, 1):
        if turn.restart_before:
            agent = make_agent()
            history.append("@restart")
        # A story started in the turn is told to its end first (its sentences are one reply).
        result = getattr(agent, "handle_and_wait", agent.handle)(session, turn.text)
        predicates = agent.engine.predicates(session)
        ok, expected, actual = check_turn(turn, result.replies, result.actions, result.state, predicates)
        if not ok:
            diff = "\n".join(difflib.unified_diff(history + expected, history + actual,
                                                  fromfile=f"{script.path} (expected)",
                                                  tofile=f"{script.path} (actual)", lineterm=""))
            return ScriptResult(script.path, n, False, diff, turn.line)
        history += expected
    return ScriptResult(script.path, len(script.turns), True)
