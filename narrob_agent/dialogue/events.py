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
import errno
import fcntl
import json
import os
import re
import threading
import time
from collections import OrderedDict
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
        self._handles: OrderedDict[str, _Open] = OrderedDict()  # open lock files, least recent first
        self._handles_lock = threading.Lock()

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
        with self.hold(session_id) as handle:
            data = self._read(path)
            writes, rewrites = _counters(handle.lock_fd)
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
    def hold(self, session_id: str, wait: bool = True):
        """Hold the session's log against other processes (``flock`` on ``.<id>.lock``) and
        other threads, for a while (a whole turn: its load, its answer and its save); yields
        its open handle (None without a folder). Reentrant in one thread.

        Another process's hold is waited for up to :data:`LOCK_TIMEOUT_S`; ``wait=False``
        raises :class:`Busy` at once instead (an event loop must never wait). The lock file
        and the log stay open between turns (a few sessions' worth, the least recently used
        closed first): a turn's save is then a handful of system calls on open descriptors,
        not a dozen path look-ups, which cost milliseconds a turn in the service.
        """
        if self.folder is None:
            yield None
            return
        for _ in range(3):
            handle = self._handle(session_id)
            if not handle.mutex.acquire(blocking=wait):
                raise Busy(f"session {session_id}: its log is in use")
            try:
                if handle.closed:  # closed by another thread making room: open it again
                    continue
                if handle.depth == 0 and not self._flock(session_id, handle, wait):
                    continue
                handle.depth += 1
                try:
                    yield handle
                finally:
                    handle.depth -= 1
                    if handle.depth == 0:
                        fcntl.flock(handle.lock_fd, fcntl.LOCK_UN)
                return
            finally:
                handle.mutex.release()
        raise NarrobError(f"session {session_id}: its lock file keeps disappearing")

    @staticmethod
    def _flock(session_id: str, handle: _Open, wait: bool) -> bool:
        """Take the lock file; False when it turned out deleted (the handle is closed then)."""
        deadline = time.monotonic() + LOCK_TIMEOUT_S
        while True:
            try:
                fcntl.flock(handle.lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if not wait:
                    raise Busy(f"session {session_id}: another process is writing its log") from None
                if time.monotonic() > deadline:
                    raise NarrobError(f"session {session_id}: another process has held its log for more "
                                      f"than {LOCK_TIMEOUT_S:g} s; try again") from None
                time.sleep(0.005)
        if os.fstat(handle.lock_fd).st_nlink == 0:
            # The lock file was deleted (the folder cleared): others lock a new one.
            fcntl.flock(handle.lock_fd, fcntl.LOCK_UN)
            handle.close_locked()
            return False
        return True

    def _handle(self, session_id: str) -> _Open:
        """The session's open lock file (opened, and the folder made, the first time)."""
        assert self.folder is not None
        with self._handles_lock:
            handle = self._handles.get(session_id)
            if handle is not None and not handle.closed:
                self._handles.move_to_end(session_id)
                return handle
            lock_path = self.folder / f".{session_id}.lock"
            try:
                self.folder.mkdir(parents=True, exist_ok=True)
                fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
            except OSError as exc:
                raise NarrobError(f"{lock_path}: cannot lock the session log ({exc.strerror or exc})") from None
            handle = self._handles[session_id] = _Open(fd)
            # Make room: close the least recently used handles nobody holds right now.
            for name in list(self._handles)[:max(0, len(self._handles) - OPEN_SESSIONS)]:
                stale = self._handles[name]
                if stale.mutex.acquire(blocking=False):
                    try:
                        if stale.depth == 0:
                            stale.close_locked()
                            del self._handles[name]
                    finally:
                        stale.mutex.release()
        return handle

    def close(self) -> None:
        """Close the open lock files and logs (the store opens them again when used)."""
        with self._handles_lock:
            handles = list(self._handles.values())
            self._handles.clear()
        for handle in handles:
            handle.close()

    def save(self, session_id: str, events: list[Event]) -> None:
        path = self.path(session_id)
        if path is None:
            return
        try:
            with self.hold(session_id) as handle:
                self._save_locked(session_id, path, events, handle)
        except OSError as exc:
            raise NarrobError(f"{path}: cannot write the session log ({exc.strerror or exc})") from None

    def _foreign(self, session_id: str, path: Path, writes: int, rewrites: int) -> None:
        """Note the events other processes wrote to the log since this store last read or
        wrote it (in ``_others``)."""
        seen = self._seen.get(session_id)
        if seen is not None and seen[:2] == (writes, rewrites):
            return
        self._check_link(path)  # before reading through it
        if not path.exists():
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

    def _save_locked(self, session_id: str, path: Path, events: list[Event], handle: _Open) -> None:
        writes, rewrites = _counters(handle.lock_fd)
        self._foreign(session_id, path, writes, rewrites)
        count, last = self._saved.get(session_id, (-1, None))
        size = None
        if 0 <= count <= len(events) and (count == 0 or events[count - 1] is last):
            size = self._append(path, handle, rewrites, events[count:])
        if size is None:
            self._check_link(path)
            header = json.dumps({"format": FORMAT, "version": VERSION, "session": session_id})
            # Other processes' events stay in the log, after ours (their turns are not lost).
            lines = [json.dumps(e.to_json(), ensure_ascii=False)
                     for e in list(events) + self._others.get(session_id, [])]
            # No fsync: the log is rewritten after every turn, and fsync would cost several
            # milliseconds a turn; a reader or a killed process still never sees a part.
            text = "\n".join([header] + lines) + "\n"
            atomic_write_text(path, text, fsync=False)
            handle.drop_log()  # the old file is gone: the next append opens the new one
            rewrites += 1
            size = len(text.encode("utf-8"))
        writes += 1
        os.pwrite(handle.lock_fd, f"{writes} {rewrites}\n".ljust(40).encode(), 0)
        self._seen[session_id] = (writes, rewrites, size)
        self._saved[session_id] = (len(events), events[-1] if events else None)

    @staticmethod
    def _append(path: Path, handle: _Open, rewrites: int, new: list[Event]) -> int | None:
        """Append ``new`` to the log through its open descriptor; the log's size after, or
        None when the log must be rewritten instead (gone, or replaced since it was opened)."""
        if handle.log_fd is None or handle.log_rewrites != rewrites:
            handle.drop_log()
            try:
                fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW)
            except FileNotFoundError:
                return None
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise NarrobError(f"{path}: the session log is a symbolic link; refusing to use it "
                                      "(remove the link, or point --sessions at the real folder)") from None
                raise
            handle.log_fd, handle.log_rewrites = fd, rewrites
        if new:
            data = ("\n".join(json.dumps(e.to_json(), ensure_ascii=False) for e in new) + "\n").encode("utf-8")
            if os.fstat(handle.log_fd).st_nlink == 0:  # deleted while open: write a new one
                handle.drop_log()
                return None
            view = memoryview(data)
            while view:
                view = view[os.write(handle.log_fd, view):]
        return os.fstat(handle.log_fd).st_size

    def sessions(self) -> list[str]:
        if self.folder is None or not self.folder.is_dir():
            return []
        return sorted(p.stem for p in self.folder.glob("*.jsonl"))


#: How long a save waits for another process's lock on the same session log (s).
LOCK_TIMEOUT_S = 10.0

#: Sessions whose lock file and log a store keeps open (two descriptors each).
OPEN_SESSIONS = 64


class Busy(NarrobError):
    """A session's log, or the dialogue, is in use by another thread or process, or the
    session's log is not read yet, and the caller asked not to wait (``wait=False``).
    ``retry``: whether trying again in a moment may succeed (a lock), or the caller had
    better wait for it elsewhere (a log to read)."""

    def __init__(self, message: str, retry: bool = True):
        super().__init__(message)
        self.retry = retry


class _Open:
    """A session's open lock file and log; ``mutex`` keeps one thread at a time on them
    (``flock`` does not exclude threads sharing one descriptor)."""

    def __init__(self, lock_fd: int):
        self.lock_fd = lock_fd
        self.log_fd: int | None = None
        self.log_rewrites = -1  # the rewrite count when log_fd was opened
        self.mutex = threading.RLock()
        self.depth = 0  # how many times the holding thread has entered the lock
        self.closed = False

    def drop_log(self) -> None:
        if self.log_fd is not None:
            os.close(self.log_fd)
            self.log_fd = None

    def close(self) -> None:
        with self.mutex:
            self.close_locked()

    def close_locked(self) -> None:
        if not self.closed:
            self.closed = True
            self.drop_log()
            os.close(self.lock_fd)


def _counters(fd: int) -> tuple[int, int]:
    """(writes, rewrites) of a session log, as its writers keep them in the lock file."""
    try:
        writes, rewrites = os.pread(fd, 40, 0).split()[:2]
        return int(writes), int(rewrites)
    except (OSError, ValueError):
        return 0, 0
