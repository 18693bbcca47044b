"""Independent pieces of array work on threads, when processors are idle.

numpy lets go of the interpreter lock inside each operation on a large array, so pieces of
work that share nothing (the blocks of a text file, the blocks of ``narrob map``'s output)
run side by side on threads. Only on processors nothing else is running on: on a busy
machine the threads only fight for the lock (measured on 2 shared processors: a third more
processor time, finished no sooner).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Generator, Sequence
from typing import TypeVar

__all__ = ["each", "each_in_order", "idle_processors"]

T = TypeVar("T")
R = TypeVar("R")

#: Threads used at most (numpy's operations are memory-bound beyond a few).
MOST = 4


def idle_processors() -> int:
    """The processors this process may use that nothing else is running on, this one
    counted as idle (1 to :data:`MOST`); Linux's ``/proc/loadavg`` tells what runs now."""
    try:
        count = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):   # not on Linux
        count = os.cpu_count() or 1
    try:   # the tasks running or ready to run at this moment, this one among them
        with open("/proc/loadavg", "rb") as handle:
            busy = int(handle.read().split()[3].split(b"/")[0]) - 1
    except (OSError, ValueError, IndexError):
        busy = 0
    return max(1, min(count - busy, MOST))


def each(items: Sequence[T], work: Callable[[T], R | None], threads: int | None = None) -> list[R] | None:
    """``work(item)`` of every item, in order, on ``threads`` threads (default: the idle
    processors; the caller's thread is one of them); None as soon as one gives None.
    An exception in any thread is raised again here."""
    count = min(idle_processors() if threads is None else threads, len(items))
    out: list[R | None] = [None] * len(items)
    order = iter(range(len(items)))     # shared: each item is taken once (next() holds the lock)
    failed: list[BaseException | None] = []

    def run() -> None:
        try:
            for i in order:
                got = work(items[i])
                if got is None:
                    failed.append(None)
                if failed:
                    return
                out[i] = got
        except BaseException as exc:  # noqa: BLE001  (raised again in the caller's thread)
            failed.append(exc)

    helpers = [threading.Thread(target=run, daemon=True) for _ in range(count - 1)]
    for thread in helpers:
        thread.start()
    run()
    for thread in helpers:
        thread.join()
    for exc in failed:
        if exc is not None:
            raise exc
    return None if failed else [got for got in out if got is not None]


def each_in_order(items: Sequence[T], work: Callable[[T], R], threads: int | None = None) -> Generator[R, None, None]:
    """``work(item)`` of every item on ``threads`` threads (default: the idle processors),
    yielded in order, each as soon as it and those before it are done: the caller uses the
    first while the next are made, and the threads work at most two items each ahead of it (a
    slow reader does not gather every result in memory). Closing the generator early (a
    reader gone) drops the items not started; an exception in a thread is raised here, in its
    place in the order."""
    count = max(1, min(idle_processors() if threads is None else threads, len(items)))
    results: dict[int, R] = {}
    failed: dict[int, BaseException] = {}
    ready = threading.Condition()
    order = iter(range(len(items)))     # shared: each item is taken once
    stopped = threading.Event()
    ahead = threading.Semaphore(2 * count)   # items started and not yet handed to the caller

    def run() -> None:
        while True:
            ahead.acquire()
            i = next(order, None)
            if i is None or stopped.is_set():
                return
            try:
                got = work(items[i])
            except BaseException as exc:  # noqa: BLE001  (raised again in the caller's thread)
                with ready:
                    failed[i] = exc
                    ready.notify_all()
                return
            with ready:
                results[i] = got
                ready.notify_all()

    workers = [threading.Thread(target=run, daemon=True) for _ in range(count)]
    for thread in workers:
        thread.start()
    try:
        for i in range(len(items)):
            with ready:
                while i not in results and i not in failed:
                    ready.wait()
                if i in failed:
                    raise failed[i]
                value = results.pop(i)
            yield value
            ahead.release()
    finally:
        stopped.set()
        for _ in workers:   # a thread waiting for room wakes and sees the stop
            ahead.release()
        for thread in workers:
            thread.join()
