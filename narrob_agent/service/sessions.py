"""Running turns: the dialogue on the event loop, the robot's part in a thread pool, one turn
at a time within a session.

A turn has two halves (:meth:`Agent.begin` and :meth:`Agent.finish`): the dialogue's answer,
well under a millisecond, and the actions it asks for, which may take seconds (a gesture
played back on the robot). The answer is computed on the event loop itself, without waiting
for any lock (``wait=False``: when another thread is in the dialogue, it is tried again a
moment later, and after a few tries the whole turn goes to a pool); only the actions go to
a pool of motion threads, so one session's slow turn does not hold up another's, and a turn
that moves nothing never changes threads (each hand-over between threads cost about a
millisecond on a busy 2-core machine). Until the agent has loaded what answering loads on
first use (WordNet takes seconds: :meth:`Agent.prepare`, run in the pool at start), and
for an agent without the two halves, whole turns go to the pool. A session's log is read
(its first turn in this process) on threads of its own before its answer. Within a session
the turns keep their order (an asyncio lock per session; asyncio's locks are first come,
first served). A token bucket per session bounds how fast one client may send turns.

The threads that carry out answered turns' actions run at a lower CPU priority than the
event loop (Linux: ``MOTION_NICE`` steps of nice, inherited by the threads they start, such
as a story's); whole turns and a stop run on a pool at the loop's priority. On the fast clock
a mood's head motion is a millisecond of physics at once; at normal priority the kernel's
scheduler let it run out its time slice while the event loop, woken by another session's
question, waited behind it (on 2 cores, with the clients beside it, that was most of the
p99 of turns that move nothing). A nice value, rather than the idle class, keeps the
motions' share bounded when other programs fill the processors: a motion thread holding the
interpreter lock or the robot is never starved for long.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import os
import sys
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from narrob_agent.dialogue.events import Busy, check_session_id
from narrob_agent.errors import NarrobError
from narrob_agent.service.config import ServiceConfig


log = logging.getLogger(__name__)

#: Pauses (s) before the answer on the event loop is tried again while another thread is in
#: the dialogue (a turn holds it for about 0.3 ms); after the last, the turn goes to the pool.
RETRY_S = (0.0002, 0.0005, 0.001, 0.002)
#: An answer on the event loop slower than this (s) is logged: it held up every session.
SLOW_ANSWER_S = 0.05
#: How many steps of nice the motion threads (turns' actions) sit below the event loop.
MOTION_NICE = 10


def lower_priority() -> None:
    """Lower the calling thread's CPU priority by ``MOTION_NICE`` steps of nice (Linux, where
    nice is per thread; elsewhere nothing). Only ever lowered: raising it again needs privileges."""
    if not sys.platform.startswith("linux"):
        return
    tid = threading.get_native_id()
    try:
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + MOTION_NICE))
    except OSError as exc:  # a sandbox that forbids it: the motions still run, at equal priority
        log.debug("the motion threads keep the event loop's priority: %s", exc)


def settle_heap() -> None:
    """Take what is built by now (the knowledge base, the spelling dictionary, the kernel's
    pattern trees, WordNet: objects that live as long as the process) out of the garbage
    collector's full passes. A full pass over them takes 0.1-0.2 s, long enough to hold up
    every turn in flight; after this it looks only at what was made since."""
    gc.collect()
    gc.freeze()


class LimitError(NarrobError):
    """A client asked for more than its share; ``status`` is the HTTP status to answer with."""

    def __init__(self, message: str, status: int = 429, retry_after: float | None = None):
        super().__init__(message)
        self.status, self.retry_after = status, retry_after


@dataclass
class _Bucket:
    tokens: float
    stamp: float


@dataclass(frozen=True)
class TurnReply:
    """A turn's outcome as the API sends it (JSON-ready)."""

    session: str
    replies: list[str]
    actions: list[dict]
    state: str
    seconds: float

    def to_json(self) -> dict:
        return {"session": self.session, "replies": self.replies, "actions": self.actions,
                "state": self.state, "seconds": round(self.seconds, 6)}


class TurnRunner:
    """Runs ``agent.handle(session, text)`` turns for many sessions at once.

    Must be used from one event loop (the server's); :meth:`close` stops the pool.
    """

    def __init__(self, agent, config: ServiceConfig):
        self.agent, self.config = agent, config
        # Whole turns (before the agent is prepared, or when the dialogue stayed busy) and
        # blocking calls (a stop, a knowledge-base read) at the loop's priority; the actions of
        # answered turns, the robot's motions, on threads below it.
        self.pool = ThreadPoolExecutor(config.workers, thread_name_prefix="narrob-turn")
        self.motions = ThreadPoolExecutor(config.workers, thread_name_prefix="narrob-motion",
                                          initializer=lower_priority)
        # Sessions seen, least recently used first: their locks and buckets.
        self._sessions: OrderedDict[str, tuple[asyncio.Lock, _Bucket]] = OrderedDict()
        # A session's log is read (its first turn here) on threads of their own, so a new
        # session is not held up by the robot's motions on the turn threads.
        self.readers = ThreadPoolExecutor(2, thread_name_prefix="narrob-read")
        self.answers_on_loop = False  # True once the agent is prepared (see the module)
        if all(hasattr(agent, name) for name in ("begin", "finish", "prepare", "open_session")):
            self.pool.submit(self._prepare)

    def _prepare(self) -> None:
        try:
            self.agent.prepare()
        except Exception:  # noqa: BLE001 - turns still run, all of them in the pool
            log.warning("the agent could not be prepared; every turn runs in the pool", exc_info=True)
            return
        settle_heap()  # WordNet and the profiles, loaded after the service's start, too
        self.answers_on_loop = True

    def session(self, session_id: str) -> tuple[asyncio.Lock, _Bucket]:
        check_session_id(session_id)
        entry = self._sessions.get(session_id)
        if entry is None:
            if len(self._sessions) >= self.config.max_sessions:
                # Forget the least recently used idle session's limits (its dialogue lives on
                # in the agent and its log); refuse only when every session is busy.
                idle = next((k for k, (lock, _b) in self._sessions.items() if not lock.locked()), None)
                if idle is None:
                    raise LimitError(f"this service already has {self.config.max_sessions} sessions "
                                     "with turns running; try again later", 503)
                del self._sessions[idle]
            entry = (asyncio.Lock(), _Bucket(float(self.config.turn_burst), time.monotonic()))
            self._sessions[session_id] = entry
        self._sessions.move_to_end(session_id)
        return entry

    @property
    def session_count(self) -> int:
        """Sessions seen lately (at most ``max_sessions``)."""
        return len(self._sessions)

    def _take(self, session_id: str, bucket: _Bucket) -> None:
        now = time.monotonic()
        rate, burst = self.config.turn_rate, self.config.turn_burst
        bucket.tokens = min(float(burst), bucket.tokens + (now - bucket.stamp) * rate)
        bucket.stamp = now
        if bucket.tokens < 1.0:
            wait = (1.0 - bucket.tokens) / rate
            raise LimitError(f"session {session_id}: more than {rate:g} turns a second "
                             f"(bursts of {burst}); wait {wait:.2f} s", 429, wait)
        bucket.tokens -= 1.0

    def check_text(self, text) -> str:
        if not isinstance(text, str):
            raise LimitError("the turn needs a 'text' string", 422)
        if len(text) > self.config.max_turn_chars:
            raise LimitError(f"the turn has {len(text)} characters; at most {self.config.max_turn_chars} "
                             "are taken", 413)
        if not text.strip():
            raise LimitError("the turn's text is empty", 422)
        return text

    async def turn(self, session_id: str, text: str) -> TurnReply:
        """Run one turn (after the turns this session sent before it)."""
        lock, bucket = self.session(session_id)
        self.check_text(text)
        self._take(session_id, bucket)
        loop = asyncio.get_running_loop()
        async with lock:
            t0 = time.perf_counter()
            result = await self._begin(session_id, text) if self.answers_on_loop else None
            if result is None:
                turn = await loop.run_in_executor(self.pool, self.agent.handle, session_id, text)
            elif result.actions:
                turn = await loop.run_in_executor(self.motions, self.agent.finish, session_id, result)
            else:
                turn = self.agent.finish(session_id, result)  # nothing to carry out
            seconds = time.perf_counter() - t0
        return TurnReply(session_id, list(turn.replies), [a.to_json() for a in turn.actions], turn.state,
                         seconds)

    async def _begin(self, session_id: str, text: str):
        """The dialogue's answer, computed here on the event loop without waiting; None when
        another thread kept the dialogue busy through every try."""
        for pause in (*RETRY_S, None):
            try:
                t0 = time.perf_counter()
                result = self.agent.begin(session_id, text, wait=False)
                took = time.perf_counter() - t0
                if took > SLOW_ANSWER_S:  # every session waited for it: something loaded late
                    log.warning("an answer took %.0f ms on the event loop (%r)", took * 1000, text[:60])
                return result
            except Busy as exc:
                if not exc.retry:  # the session's first turn here: its log is read first
                    await asyncio.get_running_loop().run_in_executor(self.readers, self.agent.open_session,
                                                                     session_id)
                    continue
                if pause is None:
                    return None
                await asyncio.sleep(pause)
        return None

    async def call(self, fn, *args):
        """Run a blocking call of the agent (stop, a KB read) on the pool."""
        return await asyncio.get_running_loop().run_in_executor(self.pool, fn, *args)

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)
        self.motions.shutdown(wait=False, cancel_futures=True)
        self.readers.shutdown(wait=False, cancel_futures=True)
