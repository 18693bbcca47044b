"""A session's history as an event log, and its persistence.

A session's state (its interaction state, predicates and the last replies that ``<that>``
looks at) is whatever replaying its events gives: the user said, an outcome was reported,
a rule matched, a predicate was set, the robot said, an action was requested, something
failed. :class:`SessionStore` keeps one JSON file per session, written atomically after
every turn, so a new process resumes a conversation where it stopped.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path

from narrob_agent.errors import NarrobError
from narrob_agent.fileio import atomic_write_text

FORMAT = "narrob-session"
VERSION = 1
_SESSION_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class Event:
    """Base of every session event; ``kind`` names it in the JSON log."""

    @property
    def kind(self) -> str:
        return type(self).__name__

    def to_json(self) -> dict:
        return {"event": self.kind, **asdict(self)}


@dataclass(frozen=True)
class UserSaid(Event):
    text: str


@dataclass(frozen=True)
class OutcomeReported(Event):
    """The agent reported how an action went (``recording stopped``); never user text."""

    name: str


@dataclass(frozen=True)
class RuleMatched(Event):
    source: str
    state: str
    pattern: str


@dataclass(frozen=True)
class PredicateSet(Event):
    name: str
    value: str


@dataclass(frozen=True)
class BotSaid(Event):
    text: str


@dataclass(frozen=True)
class ActionRequested(Event):
    action: dict


@dataclass(frozen=True)
class Failure(Event):
    message: str


EVENTS: dict[str, type[Event]] = {c.__name__: c for c in (
    UserSaid, OutcomeReported, RuleMatched, PredicateSet, BotSaid, ActionRequested, Failure)}


def event_from_json(obj: dict) -> Event:
    cls = EVENTS.get(obj.get("event", ""))
    if cls is None:
        raise NarrobError(f"unknown event {obj.get('event')!r}")
    data = {k: v for k, v in obj.items() if k != "event"}
    return cls(**data)


def check_session_id(session_id: str) -> str:
    """Session ids become file names: letters, digits, ``_.-``, at most 64 characters."""
    if not isinstance(session_id, str) or not _SESSION_ID.match(session_id):
        raise NarrobError(f"bad session id {session_id!r}: use letters, digits, '_', '.', '-' "
                          "(at most 64, starting with a letter or digit)")
    return session_id


@dataclass(frozen=True)
class Replayed:
    """What replaying a log gives: predicates (including ``state``) and the recent exchanges."""

    predicates: dict
    inputs: list
    replies: list


def replay(events: list[Event], history: int = 10) -> Replayed:
    """Rebuild a session's predicates and recent history from its events."""
    predicates: dict[str, str] = {}
    inputs: list[str] = []
    replies: list[str] = []
    for ev in events:
        if isinstance(ev, PredicateSet):
            predicates[ev.name] = ev.value
        elif isinstance(ev, UserSaid):
            inputs.append(ev.text)
        elif isinstance(ev, BotSaid):
            replies.append(ev.text)
    return Replayed(predicates, inputs[-history:], replies[-history:])


class SessionStore:
    """One ``<id>.json`` per session in ``folder``; ``None`` folder keeps nothing on disk."""

    def __init__(self, folder: str | Path | None):
        self.folder = Path(folder) if folder is not None else None

    def path(self, session_id: str) -> Path | None:
        check_session_id(session_id)
        return None if self.folder is None else self.folder / f"{session_id}.json"

    def load(self, session_id: str) -> list[Event]:
        path = self.path(session_id)
        if path is None or not path.exists():
            return []
        try:
            obj = json.loads(path.read_text(encoding="utf-8"))
            if obj.get("format") != FORMAT:
                raise ValueError(f"not a {FORMAT} file")
            if obj.get("version") != VERSION:
                raise ValueError(f"version {obj.get('version')!r}, expected {VERSION}")
            return [event_from_json(e) for e in obj["events"]]
        except (ValueError, KeyError, TypeError, AttributeError, NarrobError) as exc:
            raise NarrobError(f"{path}: damaged session log: {exc}") from None

    def save(self, session_id: str, events: list[Event]) -> None:
        path = self.path(session_id)
        if path is None:
            return
        body = {"format": FORMAT, "version": VERSION, "session": session_id,
                "events": [e.to_json() for e in events]}
        atomic_write_text(path, json.dumps(body, ensure_ascii=False, indent=0) + "\n")

    def sessions(self) -> list[str]:
        if self.folder is None or not self.folder.is_dir():
            return []
        return sorted(p.stem for p in self.folder.glob("*.json"))
