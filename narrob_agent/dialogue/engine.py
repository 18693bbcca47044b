"""The dialogue engine: many sessions over one shared S-AIML kernel.

A turn goes: clean the user's text, split it into sentences, and for each sentence try the
readings the understanding layer offers (:mod:`narrob_agent.dialogue.understanding`: the
normalised sentence, then with references resolved, then spelling-corrected) until a
category understands one; a category says it did not understand with
``<set name="understood">no</set>`` (the fallbacks do), and a reply that looked something up
and found nothing ("I do not know a gesture called thundr") with ``understood`` ``weak``:
the next readings are tried, and the weak reply is kept when none does better. When no
reading is understood in the global state, the nearest intent answers instead when it is confident, else a clarifying
question (``CLARIFY``); a state keeps its own re-ask. Each reading is tried on a snapshot
of the session, so a reading not kept leaves nothing behind. Then the discourse memory is
updated, and the turn's events (what was said, rules matched, predicates set, actions asked
for, the reply) are appended to the session's log and saved.

The kernel's lock is held only while sentences are answered; reading and writing a
session's log happens under that session's own lock (and its log's, against other
processes), so 50 sessions do not wait for each other's disk writes. ``turn(...,
wait=False)`` never waits for any of these locks: it raises ``Busy`` before anything
changes, so an event loop can answer a turn itself while nobody else is in the dialogue.
The caller carries actions out and reports outcomes back with
:meth:`DialogueEngine.report`, which runs the matching ``<event>`` category.

A failure inside a tag handler (a query that raises, a bug) never escapes a turn: it is
logged, recorded as a ``Failure`` event, and the user gets a fallback reply.
"""

from __future__ import annotations

import logging
import re
import threading
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from narrob_agent.dialogue.actions import Action
from narrob_agent.dialogue.events import (
    MAX_EVENTS,
    BotSaid,
    Busy,
    Event,
    Failure,
    OutcomeReported,
    PredicateSet,
    SessionStore,
    UserSaid,
    check_session_id,
    compact,
    replay,
)
from narrob_agent.dialogue.kernel import SAimlKernel, TurnContext, clean_text, split_sentences
from narrob_agent.dialogue.saiml import GLOBAL, CompiledKB, compile_dir
from narrob_agent.dialogue.understanding import Understanding
from narrob_agent.errors import NarrobError
from narrob_agent.paths import builtin_kb_dir

log = logging.getLogger(__name__)

#: Said when no category matches at all (the shipped kb has its own fallbacks before this).
NO_MATCH_REPLY = "Sorry, I did not understand. You can ask me what I can do."
#: Said when a tag handler fails.
FAILURE_REPLY = "Sorry, something went wrong while I was thinking about that."
#: The request run when nothing understood a sentence (kb/aiml/fallback.aiml answers it).
CLARIFY = "CLARIFY"
#: The intents file beside the S-AIML files.
INTENTS_FILE = "intents.txt"

QueryRunner = Callable[[str, dict], list]


@dataclass(frozen=True)
class TurnResult:
    """What one turn (or one reported outcome) gives back; ``understood`` is False when the
    reply is a fallback or a clarifying question."""

    reply: str
    actions: tuple[Action, ...]
    state: str
    understood: bool = True


def one_answer(said: list[tuple[str, bool]]) -> tuple[list[str], bool]:
    """The replies of a turn's sentences made into one answer: a fallback is dropped when
    another sentence was understood ("Good morning. Could you maybe ..." is no apology), and
    only the last sentence's reply may end with a question (an earlier "What is your name?"
    is dropped before "Which story would you like?" or a story). Returns (replies, understood)."""
    kept = [(r, ok) for r, ok in said if ok] if any(ok for _r, ok in said) else said
    out: list[str] = []
    for i, (reply, _ok) in enumerate(kept):
        if i < len(kept) - 1:  # a later sentence was answered (a story started has no reply yet)
            reply = re.sub(r"(?:\s*[^.!?]*\?)+\s*$", "", reply).strip()
        if reply and (not out or out[-1] != reply):
            out.append(reply)
    return out, all(ok for _r, ok in kept) if kept else True


def default_aiml_dir() -> Path:
    return builtin_kb_dir() / "aiml"


@dataclass
class _Answer:
    reply: str
    ctx: TurnContext
    reading: str


@contextmanager
def _holding(lock, wait: bool, what: str) -> Iterator[None]:
    """Hold ``lock``; with ``wait=False`` raise :class:`Busy` instead of waiting for it."""
    if not lock.acquire(blocking=wait):
        raise Busy(f"{what} is in use")
    try:
        yield
    finally:
        lock.release()


class DialogueEngine:
    """Answers turns for any number of sessions.

    Args:
        compiled: the compiled S-AIML (``compile_dir(...)``); default: ``kb/aiml``.
        query: runs named read-only queries for ``<query>`` (``name, params -> rows``).
        store: where session logs persist; default: nowhere (memory only).
        bot_name: the bot's name, matched by ``<bot name="name"/>`` in patterns.
        understanding: the understanding layer; default: built from the patterns' words, the
            ``lexicon`` query's names and ``intents.txt`` beside the S-AIML files.
    """

    def __init__(self, compiled: CompiledKB | None = None, query: QueryRunner | None = None,
                 store: SessionStore | None = None, bot_name: str = "NarRob",
                 query_names: Mapping[str, tuple[str, ...]] | None = None,
                 understanding: Understanding | None = None):
        if compiled is None:
            compiled = compile_dir(default_aiml_dir(), queries=dict(query_names) if query_names else None)
        self.compiled = compiled
        self.query = query
        self.store = store or SessionStore(None)
        self.kernel = SAimlKernel(bot_name)
        self.kernel.load(compiled.categories)
        self.understanding = understanding or self._build_understanding()
        self._logs: dict[str, list[Event]] = {}
        self._locks: dict[str, threading.Lock] = {}
        self._locks_guard = threading.Lock()

    def _build_understanding(self) -> Understanding:
        rows: list[tuple[str, str, str, str]] = []
        if self.query is not None:
            try:
                for row in self.query("lexicon", {}):
                    parts = (str(row).split("\t") + ["", "", "", ""])[:4]
                    rows.append((parts[0], parts[1], parts[2], parts[3]))
            except Exception as exc:  # noqa: BLE001 - any runner's failure: talk on without memory
                log.warning("no lexicon for the discourse memory: %s", exc)
        folders = {str(Path(f).parent) for f in self.compiled.files}
        intents = next((Path(d) / INTENTS_FILE for d in sorted(folders) if (Path(d) / INTENTS_FILE).is_file()), None)
        return Understanding.build({w.lower() for w in self.kernel.vocabulary()}, rows, intents)

    # -- sessions -------------------------------------------------------------------------
    def _lock(self, session_id: str) -> threading.Lock:
        with self._locks_guard:
            lock = self._locks.get(session_id)
            if lock is None:
                lock = self._locks[session_id] = threading.Lock()
            return lock

    def _session(self, session_id: str, wait: bool = True) -> list[Event]:
        """The session's log, read from the store the first time (call with its lock held)."""
        check_session_id(session_id)
        events = self._logs.get(session_id)
        if events is None:
            if not wait:  # reading a long log (up to MAX_EVENTS lines) is waiting too
                raise Busy(f"session {session_id}: its log is not read yet", retry=False)
            events = self.store.load(session_id)  # disk I/O: not under the kernel lock
            state = replay(events)
            with self.kernel.lock:
                self.kernel.install_session(session_id, state.predicates, state.inputs, state.replies)
            self._logs[session_id] = events
        return events

    def open_session(self, session_id: str) -> None:
        """Read the session's log now (a turn with ``wait=False`` does not read it)."""
        with self._lock(session_id):
            self._session(session_id)

    def state(self, session_id: str) -> str:
        with self._lock(session_id):
            self._session(session_id)
            with self.kernel.lock:
                return self.kernel.predicate("state", session_id) or GLOBAL

    def predicates(self, session_id: str) -> dict[str, str]:
        with self._lock(session_id):
            self._session(session_id)
            with self.kernel.lock:
                return self.kernel.predicates(session_id)

    def events(self, session_id: str) -> list[Event]:
        with self._lock(session_id):
            return list(self._session(session_id))

    def sessions(self) -> list[str]:
        return sorted(set(self._logs) | set(self.store.sessions()))

    def set_predicates(self, session_id: str, values: Mapping[str, object]) -> None:
        """Set predicates from outside a template (outcomes of actions), logged as events."""
        for name in values:
            if name == "state" or str(name).startswith("_"):
                raise NarrobError(f"predicate {name!r} cannot be set from outside the dialogue")
        with self._lock(session_id):
            events = self._session(session_id)
            with self.kernel.lock:
                for name, value in values.items():
                    self.kernel.setPredicate(name, str(value), session_id)
                    events.append(PredicateSet(name, str(value)))
            self.store.save(session_id, events)

    # -- turns ----------------------------------------------------------------------------
    def turn(self, session_id: str, text: str, wait: bool = True) -> TurnResult:
        """Answer one user turn.

        ``wait=False``: raise :class:`Busy` at once, before anything changes, when another
        thread is in this session or in the dialogue (or another process in its log), or
        the session's log has not been read in this process yet, instead of waiting; an
        event loop answers turns this way.
        """
        text = clean_text(text)
        return self._run(session_id, "input", text, UserSaid(text),
                         split_sentences(text, self.kernel.bot_name), wait)

    def prepare(self) -> None:
        """Load what answering may load on first use (WordNet, the stories' profiles), so no
        later turn waits for it; the query runner's ``prepare``, when it has one."""
        prepare = getattr(self.query, "prepare", None)
        if prepare is not None:
            prepare()
        self.understanding.prepare()
        self.understanding.readings("helo, what is the castle?", {})  # its caches and dictionaries

    def report(self, session_id: str, outcome: str, predicates: Mapping[str, object] | None = None
               ) -> TurnResult:
        """Report an action's outcome (``"recording stopped"``) and answer it.

        ``predicates`` are set first (``recording_frames=120``); the ``<event>`` category
        whose name matches ``outcome`` runs, in the current state first.
        """
        if predicates:
            self.set_predicates(session_id, predicates)
        name = " ".join(outcome.split()).lower()
        return self._run(session_id, "event", name, OutcomeReported(name), [name])

    def _run(self, session_id: str, kind: str, text: str, first: Event, parts: list[str],
             wait: bool = True) -> TurnResult:
        # The locks in one order: the session's, its log's (against other processes, so two
        # processes' turns never interleave), the dialogue's.
        with _holding(self._lock(session_id), wait, f"session {session_id}"), \
                self.store.hold(session_id, wait):
            events = self._session(session_id, wait)
            new: list[Event] = [first]
            replies: list[str] = []
            actions: list[Action] = []
            understood = True
            k = self.kernel
            with _holding(k.lock, wait, "the dialogue"):
                try:
                    said: list[tuple[str, bool]] = []
                    for part in parts:
                        answer, ok = self._answer(session_id, kind, part)
                        new.extend(answer.ctx.events)
                        actions.extend(answer.ctx.actions)
                        said.append((answer.reply, ok))
                    replies, understood = one_answer(said)
                    if not replies and kind == "input" and text and \
                            not any(e.kind == "RuleMatched" for e in new):
                        replies.append(NO_MATCH_REPLY)
                        understood = False
                except Exception as exc:  # a tag handler failed: log it, answer, carry on
                    log.exception("S-AIML turn failed for %r", text[:80])
                    new = [e for e in new if e.kind != "ActionRequested"]
                    new.append(Failure(f"{type(exc).__name__}: {exc}"[:300]))
                    replies, actions, understood = [FAILURE_REPLY], [], False
                reply = " ".join(replies)
                if reply:
                    k.remember_reply(session_id, reply)
                    new.append(BotSaid(reply))
                state = k.predicate("state", session_id) or GLOBAL
            events.extend(new)
            if len(events) > MAX_EVENTS:  # bounded memory and file size in long sessions
                events[:] = compact(events)
            self.store.save(session_id, events)  # the kernel lock is free again here
            return TurnResult(reply, tuple(actions), state, understood)

    def _attempt(self, session_id: str, kind: str, text: str) -> _Answer:
        ctx = TurnContext(query=self.query)
        with self.kernel.running(ctx):
            if kind == "input":
                self.kernel.remember_input(session_id, text)
            reply = self.kernel.answer(kind, text, session_id)
        if kind == "input" and not any(e.kind == "RuleMatched" for e in ctx.events):
            ctx.understood = False
        return _Answer(reply, ctx, text)

    def _answer(self, session_id: str, kind: str, part: str) -> tuple[_Answer, bool]:
        """One sentence answered: the first reading understood, else an intent or a
        clarifying question (see the module docstring). Called with the kernel lock held."""
        k = self.kernel
        if kind != "input":
            return self._attempt(session_id, kind, part), True
        memory = k.predicates(session_id)
        state = memory.get("state") or GLOBAL
        readings = self.understanding.readings(part, memory, state)
        before = k.snapshot(session_id)
        first: tuple[_Answer, dict] | None = None
        weak: tuple[_Answer, dict] | None = None
        chosen: _Answer | None = None
        for reading in readings:
            answer = self._attempt(session_id, kind, reading)
            if answer.ctx.understood and not answer.ctx.weak:
                chosen = answer
                break
            if answer.ctx.understood and weak is None:
                weak = (answer, k.snapshot(session_id))
            elif first is None:
                first = (answer, k.snapshot(session_id))
            k.restore(session_id, before)
        if chosen is None and weak is not None:
            chosen = weak[0]
            k.restore(session_id, weak[1])
        understood = chosen is not None
        if chosen is None:
            assert first is not None
            chosen = first[0]
            if state == GLOBAL:
                guess = self.understanding.guess(part)
                intents = self.understanding.intents
                if guess is not None and intents is not None and guess.score >= intents.accept:
                    answer = self._attempt(session_id, kind, guess.canonical)
                    if answer.ctx.understood:
                        chosen, understood = answer, True
                    else:
                        k.restore(session_id, before)
                if not understood:
                    wanted = guess.canonical.lower() if guess is not None and intents is not None \
                        and guess.score >= intents.ask else ""
                    k.setPredicate("guess", wanted, session_id)
                    answer = self._attempt(session_id, kind, CLARIFY)
                    answer.ctx.events.insert(0, PredicateSet("guess", wanted))
                    if answer.reply:
                        chosen = answer
                    else:
                        k.restore(session_id, first[1])
            else:
                k.restore(session_id, first[1])
        self._remember(session_id, chosen)
        return chosen, understood

    def _remember(self, session_id: str, answer: _Answer) -> None:
        """Update the discourse memory from the turn (predicates, so they are logged)."""
        updates = self.understanding.remember(answer.reading, answer.reply, answer.ctx.actions)
        current = self.kernel.predicates(session_id)
        for name, value in updates.items():
            if current.get(name) != value:
                self.kernel.setPredicate(name, value, session_id)
                answer.ctx.events.append(PredicateSet(name, value))
