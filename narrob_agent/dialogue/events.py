"""A session's history as an event log, and its persistence.

A session's state (its interaction state, predicates and the last replies that ``<that>``
looks at) is whatever replaying its events gives: the user said, an outcome was reported,
a rule matched, a predicate was set, the robot said, an action was requested, something
failed. :class:`SessionStore` keeps one JSON file per session, written atomically after
every turn, so a new process resumes a conversation where it stopped.
"""

from __future__ import annotations

import contextlib
import copy
import fcntl
import json
import os
import re
import time
from dataclasses import dataclass, fields
from pathlib import Path

from narrob_agent.errors import NarrobError
from narrob_agent.fileio import atomic_write_text, limit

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
        # Not asdict(): it deep-copies every value and runs for each event of every turn's
        # log. The fields are strings, or an action's JSON-ready dict (copied).
        out: dict = {"event": self.kind}
        for name in _field_names(type(self)):
            value = getattr(self, name)
            out[name] = value if isinstance(value, str) else copy.deepcopy(value)
        return out


_FIELDS: dict[type, tuple[str, ...]] = {}


def _field_names(cls: type) -> tuple[str, ...]:
    names = _FIELDS.get(cls)
    if names is None:
        names = _FIELDS[cls] = tuple(f.name for f in fields(cls))
    return names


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


def compact(events: list[Event], history: int = 10) -> list[Event]:
    """A shorter log that replays to the same session: the current predicates, then the
    last ``history`` exchanges. Used when a log grows past :data:`MAX_EVENTS`."""
    state = replay(events, history)
    out: list[Event] = [PredicateSet(k, v) for k, v in state.predicates.items()]
    out += [UserSaid(t) for t in state.inputs]
    out += [BotSaid(t) for t in state.replies]
    return out


#: A session log longer than this is compacted (by the engine, after a turn).
MAX_EVENTS = 5000


class SessionStore:
    """One ``<id>.jsonl`` per session in ``folder``; ``None`` folder keeps nothing on disk.

    The first line is a header (``{"format": "narrob-session", "version": 1, ...}``), then
    one event per line. A turn appends its new events (one ``write`` of whole lines), so the
    cost of saving does not grow with the session; a log that the engine compacted, or
    that this store did not write, is rewritten atomically (temp file + ``os.replace``).
    A last line cut short (a process killed mid-write) is ignored on load; damage
    anywhere else is an error naming the file and line.

    Several processes may write one session (two ``narrob say``): every save holds an
    exclusive lock (``flock`` on ``.<id>.lock`` beside the log, waited for up to
    :data:`LOCK_TIMEOUT_S`), and lines another process appended since this one last wrote
    are kept, also when this one compacts the log, so no turn is lost. A log that is a
    symbolic link is refused (never read or appended through the link), and a log larger
    than ``NARROB_MAX_SESSION_BYTES`` is an error.
    """

    def __init__(self, folder: str | Path | None):
        self.folder = Path(folder) if folder is not None else None
        self._saved: dict[str, tuple[int, Event | None]] = {}  # id -> (events on disk, last one)
        # id -> (writes, rewrites, size) after our last read or write: the counters every
        # writer keeps in the lock file (inode numbers and sizes repeat, so they cannot tell).
        self._seen: dict[str, tuple[int, int, int]] = {}
        # id -> events other processes wrote to the log since this store loaded it: kept in
        # every rewrite (compaction) this store makes, so their turns are never dropped.
        self._others: dict[str, list[Event]] = {}

    def path(self, session_id: str) -> Path | None:
        check_session_id(session_id)
        return None if self.folder is None else self.folder / f"{session_id}.jsonl"

    def _check_link(self, path: Path) -> None:
        if path.is_symlink():
            raise NarrobError(f"{path}: the session log is a symbolic link; refusing to use it "
                              "(remove the link, or point --sessions at the real folder)")

    def load(self, session_id: str) -> list[Event]:
        path = self.path(session_id)
        if path is None:
            return []
        self._check_link(path)
        if not path.exists():
            return []
        with self._lock(session_id) as fd:
            data = self._read(path)
            writes, rewrites = _counters(fd)
        events, complete = self._parse(path, data)
        self._seen[session_id] = (writes, rewrites, len(data))
        self._others[session_id] = []
        if not complete:  # a cut-short tail: the next save rewrites the file without it
            self._saved[session_id] = (-1, None)
        else:
            self._saved[session_id] = (len(events), events[-1] if events else None)
        return events

    def _read(self, path: Path) -> bytes:
        size = limit("session")
        try:
            with open(path, "rb") as handle:
                data = handle.read(size + 1)
        except OSError as exc:
            raise NarrobError(f"{path}: cannot read session log ({exc.strerror or exc})") from None
        if len(data) > size:
            raise NarrobError(f"{path}: session log larger than {size:,} bytes "
                              "(set NARROB_MAX_SESSION_BYTES to raise the limit)")
        return data

    def _parse(self, path: Path, data: bytes, header: bool = True, first_line: int = 1
               ) -> tuple[list[Event], bool]:
        try:
            lines = data.decode("utf-8").split("\n")
        except UnicodeDecodeError as exc:
            raise NarrobError(f"{path}: cannot read session log: byte {exc.start}: not UTF-8") from None
        complete = lines[:-1]  # text after the last newline is a cut-short write
        events: list[Event] = []
        for number, line in enumerate(complete, first_line):
            try:
                obj = json.loads(line)
                if header and number == 1:
                    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
                        raise ValueError(f"not a {FORMAT} file")
                    if obj.get("version") != VERSION:
                        raise ValueError(f"version {obj.get('version')!r}, expected {VERSION}")
                    continue
                if not isinstance(obj, dict):
                    raise TypeError("an event is a JSON object")
                events.append(event_from_json(obj))
            except (ValueError, KeyError, TypeError, AttributeError, RecursionError, NarrobError) as exc:
                raise NarrobError(f"{path}:{number}: damaged session log: {exc}") from None
        if header and not complete:
            raise NarrobError(f"{path}:1: damaged session log: no header line")
        return events, not lines[-1]

    @contextlib.contextmanager
    def _lock(self, session_id: str):
        assert self.folder is not None
        lock_path = self.folder / f".{session_id}.lock"
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise NarrobError(f"{lock_path}: cannot lock the session log ({exc.strerror or exc})") from None
        try:
            deadline = time.monotonic() + LOCK_TIMEOUT_S
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise NarrobError(f"session {session_id}: another process has held its log for more "
                                          f"than {LOCK_TIMEOUT_S:g} s; try again") from None
                    time.sleep(0.005)
            yield fd
        finally:
            os.close(fd)  # closing releases the lock

    def save(self, session_id: str, events: list[Event]) -> None:
        path = self.path(session_id)
        if path is None:
            return
        self._check_link(path)
        try:
            with self._lock(session_id) as fd:
                self._save_locked(session_id, path, events, fd)
        except OSError as exc:
            raise NarrobError(f"{path}: cannot write the session log ({exc.strerror or exc})") from None

    def _foreign(self, session_id: str, path: Path, writes: int, rewrites: int) -> None:
        """Note the events other processes wrote to the log since this store last read or
        wrote it (in ``_others``)."""
        seen = self._seen.get(session_id)
        if (seen is not None and seen[:2] == (writes, rewrites)) or not path.exists():
            return
        data = self._read(path)
        others = self._others.setdefault(session_id, [])
        if seen is not None and seen[1] == rewrites and seen[2] <= len(data):
            # Only appends since ours: the lines after what we saw, whole lines only.
            tail = data[seen[2]:]
            events, _ = self._parse(path, tail[:tail.rfind(b"\n") + 1], header=False)
            others.extend(events)
        else:
            # Rewritten by another process (or never read here): all of it is kept.
            events, _ = self._parse(path, data)
            others[:] = events
        if len(others) > MAX_EVENTS:
            others[:] = compact(others, history=MAX_EVENTS // 10)

    def _save_locked(self, session_id: str, path: Path, events: list[Event], fd: int) -> None:
        writes, rewrites = _counters(fd)
        self._foreign(session_id, path, writes, rewrites)
        count, last = self._saved.get(session_id, (-1, None))
        appendable = (0 <= count <= len(events) and path.exists()
                      and (count == 0 or events[count - 1] is last))
        if appendable:
            if count < len(events):
                lines = [json.dumps(e.to_json(), ensure_ascii=False) for e in events[count:]]
                out = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW)
                with os.fdopen(out, "a", encoding="utf-8") as handle:
                    handle.write("\n".join(lines) + "\n")
        else:
            header = json.dumps({"format": FORMAT, "version": VERSION, "session": session_id})
            # Other processes' events stay in the log, after ours (their turns are not lost).
            lines = [json.dumps(e.to_json(), ensure_ascii=False)
                     for e in list(events) + self._others.get(session_id, [])]
            # No fsync: the log is rewritten after every turn, and fsync would cost several
            # milliseconds a turn; a reader or a killed process still never sees a part.
            atomic_write_text(path, "\n".join([header] + lines) + "\n", fsync=False)
            rewrites += 1
        writes += 1
        os.pwrite(fd, f"{writes} {rewrites}\n".ljust(40).encode(), 0)
        self._seen[session_id] = (writes, rewrites, path.stat().st_size)
        self._saved[session_id] = (len(events), events[-1] if events else None)

    def sessions(self) -> list[str]:
        if self.folder is None or not self.folder.is_dir():
            return []
        return sorted(p.stem for p in self.folder.glob("*.jsonl"))


#: How long a save waits for another process's lock on the same session log (s).
LOCK_TIMEOUT_S = 10.0


def _counters(fd: int) -> tuple[int, int]:
    """(writes, rewrites) of a session log, as its writers keep them in the lock file."""
    try:
        writes, rewrites = os.pread(fd, 40, 0).split()[:2]
        return int(writes), int(rewrites)
    except (OSError, ValueError):
        return 0, 0
