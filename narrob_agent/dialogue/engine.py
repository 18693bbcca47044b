"""The dialogue engine: many sessions over one shared S-AIML kernel.

A turn goes: clean the user's text, log it, answer each sentence (state first, then
global), log the rules matched, the predicates set and the actions asked for, log the reply,
save the session's log, and return a :class:`TurnResult`. The caller carries the actions
out and reports outcomes back with :meth:`DialogueEngine.report`, which runs the matching
``<event>`` category and returns a further TurnResult (the next thing the robot says).

A failure inside a tag handler (a query that raises, a bug) never escapes a turn: it is
logged, recorded as a ``Failure`` event, and the user gets a fallback reply.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from narrob_agent.dialogue.actions import Action
from narrob_agent.dialogue.events import (MAX_EVENTS, BotSaid, Event, Failure, OutcomeReported,
                                          PredicateSet, SessionStore, UserSaid, check_session_id,
                                          compact, replay)
from narrob_agent.dialogue.kernel import SAimlKernel, TurnContext, clean_text, split_sentences
from narrob_agent.dialogue.saiml import GLOBAL, CompiledKB, compile_dir
from narrob_agent.errors import NarrobError
from narrob_agent.paths import builtin_kb_dir

log = logging.getLogger(__name__)

#: Said when no category matches at all (the shipped kb has its own fallbacks before this).
NO_MATCH_REPLY = "Sorry, I did not understand. You can ask me what I can do."
#: Said when a tag handler fails.
FAILURE_REPLY = "Sorry, something went wrong while I was thinking about that."

QueryRunner = Callable[[str, dict], list]


@dataclass(frozen=True)
class TurnResult:
    """What one turn (or one reported outcome) gives back."""

    reply: str
    actions: tuple[Action, ...]
    state: str


def default_aiml_dir() -> Path:
    return builtin_kb_dir() / "aiml"


class DialogueEngine:
    """Answers turns for any number of sessions.

    Args:
        compiled: the compiled S-AIML (``compile_dir(...)``); default: ``kb/aiml``.
        query: runs named read-only queries for ``<query>`` (``name, params -> rows``).
        store: where session logs persist; default: nowhere (memory only).
        bot_name: the bot's name, matched by ``<bot name="name"/>`` in patterns.
    """

    def __init__(self, compiled: CompiledKB | None = None, query: QueryRunner | None = None,
                 store: SessionStore | None = None, bot_name: str = "NarRob",
                 query_names: Mapping[str, tuple[str, ...]] | None = None):
        if compiled is None:
            compiled = compile_dir(default_aiml_dir(), queries=dict(query_names) if query_names else None)
        self.compiled = compiled
        self.query = query
        self.store = store or SessionStore(None)
        self.kernel = SAimlKernel(bot_name)
        self.kernel.load(compiled.categories)
        self._logs: dict[str, list[Event]] = {}

    @classmethod
    def from_dir(cls, folder: str | Path, **kwargs) -> "DialogueEngine":
        return cls(compile_dir(folder, queries=kwargs.pop("query_names", None)), **kwargs)

    # -- sessions -------------------------------------------------------------------------
    def _session(self, session_id: str) -> list[Event]:
        check_session_id(session_id)
        events = self._logs.get(session_id)
        if events is None:
            events = self.store.load(session_id)
            state = replay(events)
            k = self.kernel
            k._deleteSession(session_id)
            k._addSession(session_id)
            session = k._sessions[session_id]
            session.update(state.predicates)
            session[k._inputHistory] = list(state.inputs)
            session[k._outputHistory] = list(state.replies)
            self._logs[session_id] = events
        return events

    def state(self, session_id: str) -> str:
        with self.kernel._respondLock:
            self._session(session_id)
            return self.kernel.getPredicate("state", session_id) or GLOBAL

    def predicates(self, session_id: str) -> dict[str, str]:
        with self.kernel._respondLock:
            self._session(session_id)
            data = self.kernel._sessions.get(session_id, {})
            return {k: v for k, v in data.items() if not k.startswith("_")}

    def events(self, session_id: str) -> list[Event]:
        with self.kernel._respondLock:
            return list(self._session(session_id))

    def sessions(self) -> list[str]:
        return sorted(set(self._logs) | set(self.store.sessions()))

    def forget(self, session_id: str) -> None:
        """Drop a session from memory (its log on disk stays; the next turn resumes it)."""
        with self.kernel._respondLock:
            self._logs.pop(session_id, None)
            self.kernel._deleteSession(session_id)

    def set_predicates(self, session_id: str, values: Mapping[str, object]) -> None:
        """Set predicates from outside a template (outcomes of actions), logged as events."""
        with self.kernel._respondLock:
            events = self._session(session_id)
            for name, value in values.items():
                if name == "state" or str(name).startswith("_"):
                    raise NarrobError(f"predicate {name!r} cannot be set from outside the dialogue")
                self.kernel.setPredicate(name, str(value), session_id)
                events.append(PredicateSet(name, str(value)))
            self.store.save(session_id, events)

    # -- turns ----------------------------------------------------------------------------
    def turn(self, session_id: str, text: str) -> TurnResult:
        """Answer one user turn."""
        text = clean_text(text)
        return self._run(session_id, "input", text, UserSaid(text),
                         split_sentences(text, self.kernel.getBotPredicate("name")))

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

    def _run(self, session_id: str, kind: str, text: str, first: Event, parts: list[str]) -> TurnResult:
        k = self.kernel
        with k._respondLock:
            events = self._session(session_id)
            events.append(first)
            ctx = TurnContext(query=self.query)
            k._ctx = ctx
            replies: list[str] = []
            try:
                for part in parts:
                    if kind == "input":
                        history = k.getPredicate(k._inputHistory, session_id)
                        history.append(part)
                        del history[:-k._maxHistorySize]
                    reply = k.answer(kind, part, session_id)
                    if reply and (not replies or replies[-1] != reply):
                        replies.append(reply)
                actions = tuple(ctx.actions)
                matched = any(e.kind == "RuleMatched" for e in ctx.events)
                if not replies and not matched and kind == "input" and text:
                    replies.append(NO_MATCH_REPLY)
            except Exception as exc:  # a tag handler failed: log it, answer, carry on
                log.exception("S-AIML turn failed for %r", text[:80])
                ctx.events.append(Failure(f"{type(exc).__name__}: {exc}"[:300]))
                replies, actions = [FAILURE_REPLY], ()
                ctx.actions = []
                ctx.events = [e for e in ctx.events if e.kind != "ActionRequested"]
            finally:
                k._ctx = None
            reply = " ".join(replies)
            events.extend(ctx.events)
            if reply:
                out = k.getPredicate(k._outputHistory, session_id)
                out.append(reply)
                del out[:-k._maxHistorySize]
                events.append(BotSaid(reply))
            if len(events) > MAX_EVENTS:  # bounded memory and file size in long sessions
                events[:] = compact(events)
            self.store.save(session_id, events)
            return TurnResult(reply, actions, k.getPredicate("state", session_id) or GLOBAL)
