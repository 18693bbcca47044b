"""Annotating many story files: input checks, parallel workers, atomic outputs.

:func:`collect_inputs` turns command-line arguments (files, folders, ``-`` for standard input)
into :class:`StoryInput` s; :func:`read_story` reads one with a clear one-line error for an
empty, binary or non-UTF-8 file; :func:`annotate_batch` annotates them, in worker processes
when ``jobs > 1`` (each builds its annotator once), writing every output file atomically as
soon as it is done, so an interrupted batch keeps every finished file. A file that fails is
reported in the result and the others carry on.

Two ways to run on several cores: local worker processes (``jobs``, or a reusable
:class:`WorkerPool`), or a Dask distributed cluster (``cluster="tcp://scheduler:8786"`` or
``"local:N"``). On a cluster the workers may be other machines: this process reads each
story and sends its text, the workers send the rendered output back, and this process
writes it, so the files are byte for byte those of the local workers. A large story is cut
at paragraph breaks as for the local workers, its parts spread over the cluster, and their
annotations joined here. A task whose worker
dies is run again elsewhere by the scheduler; a file whose workers keep dying is reported.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import signal
import sys
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Self

from narrob_agent.errors import NarrobError
from narrob_agent.fileio import atomic_open
from narrob_agent.narrate.formats import FORMATS, SUFFIXES, iter_render, render

#: Files above this size are refused (a story is rarely more than a few MB).
MAX_FILE_BYTES = 64 * 1024 * 1024
#: With several workers, a story longer than twice this (characters) is cut into parts of
#: about this size at paragraph breaks, and the parts are spread over the workers.
PART_CHARS = 500_000
STORY_SUFFIXES = (".txt", ".md", ".text", ".story")
_UMASK = os.umask(0o022)
os.umask(_UMASK)


@dataclass(frozen=True)
class StoryInput:
    """One story to annotate: a path (None for standard input) and its output name."""

    name: str  # shown in messages
    path: Path | None
    out_name: str  # relative output path without the format's suffix


@dataclass(frozen=True)
class FileResult:
    name: str
    output: str | None  # the written file, or the rendered text when writing to stdout
    sentences: int
    seconds: float
    error: str | None = None
    warning: str | None = None


def collect_inputs(args: Iterable[str]) -> list[StoryInput]:
    """Files as given, folders expanded to their story files (sorted), ``-`` for stdin."""
    out: list[StoryInput] = []
    for arg in args:
        if arg == "-":
            out.append(StoryInput("<stdin>", None, "stdin"))
            continue
        path = Path(arg)
        if path.is_dir():
            files = sorted(p for p in path.rglob("*") if p.is_file() and p.suffix.lower() in STORY_SUFFIXES
                           and not any(part.startswith(".") for part in p.relative_to(path).parts))
            if not files:
                raise NarrobError(f"{path}: no story files ({', '.join(STORY_SUFFIXES)}) in this folder")
            out += [StoryInput(str(p), p, str(p.relative_to(path).with_suffix(""))) for p in files]
        elif path.exists():
            out.append(StoryInput(str(path), path, path.stem))
        else:
            raise NarrobError(f"{path}: no such file or folder")
    names: dict[str, str] = {}
    for item in out:
        if item.out_name in names:
            raise NarrobError(f"{item.name} and {names[item.out_name]} would both be written as "
                              f"{item.out_name}.*; annotate them in separate runs")
        names[item.out_name] = item.name
    return out


def decode_story(data: bytes, name: str) -> tuple[str, str | None]:
    """The text of a story file and a warning (or None); NarrobError for what is no story."""
    if not data.strip():
        return "", f"{name}: the file is empty; nothing to annotate"
    nul = data.find(b"\x00", 0, 1 << 20)
    if nul >= 0:
        raise NarrobError(f"{name}: looks like a binary file (NUL byte at offset {nul}), not a text story")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise NarrobError(f"{name}: not valid UTF-8 (byte 0x{data[exc.start]:02x} at offset {exc.start}, "
                          f"line {line}); convert it with e.g. iconv -f latin1 -t utf-8") from None
    controls = sum(1 for ch in text[:100_000] if ord(ch) < 32 and ch not in "\n\r\t\f\v")
    if controls > 100:
        raise NarrobError(f"{name}: {controls} control characters in the first 100,000; not a text story")
    return text, None


def _too_big(name: str, size: float | None = None) -> NarrobError:
    what = "more" if size is None else f"{size / 1e6:.0f} MB is more"
    return NarrobError(f"{name}: {what} than the {MAX_FILE_BYTES / 1e6:.0f} MB a story may have")


def read_story(item: StoryInput) -> tuple[str, str | None]:
    # At most MAX_FILE_BYTES + 1 bytes are read: a pipe, standard input or a device such as
    # /dev/zero has no size to check beforehand and must not fill the memory.
    if item.path is None:
        data = sys.stdin.buffer.read(MAX_FILE_BYTES + 1)
    else:
        try:
            size = item.path.stat().st_size
            if size > MAX_FILE_BYTES:
                raise _too_big(item.name, size)
            with open(item.path, "rb") as handle:
                data = handle.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise NarrobError(f"{item.name}: cannot read ({exc.strerror or exc})") from None
    if len(data) > MAX_FILE_BYTES:
        raise _too_big(item.name)
    return decode_story(data, item.name)


# --------------------------------------------------------------------------- workers
_WORKER: dict = {}


def _init_worker(labels: list[dict], config, single_thread: bool = False) -> None:
    from narrob_agent.narrate.pipeline import Annotator

    # The annotator takes seconds to build (parser, WordNet, LSA space): a process that
    # annotates several batches with the same labels and settings builds it once.
    key = (labels, config)
    if _WORKER.get("annotator") is not None and _WORKER.get("key") == key:
        return
    if single_thread:
        # Each worker owns one core: BLAS threads inside several workers only fight each other.
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    try:
        _WORKER["annotator"] = Annotator(labels, config)
        _WORKER["key"] = ([dict(lab) for lab in labels], config)
        _WORKER.pop("error", None)
    except Exception as exc:  # noqa: BLE001 - a worker that dies at start is respawned forever
        _WORKER["annotator"] = None
        _WORKER["error"] = str(exc) if isinstance(exc, NarrobError) else f"{type(exc).__name__}: {exc}"


def _raise_exit(signum, _frame) -> None:
    raise SystemExit(128 + signum)


def _init_pool_worker(labels: list[dict], config) -> None:
    """A pool worker: Ctrl-C is the parent's to handle (it then terminates the pool), and the
    SIGTERM of that termination unwinds the worker (SystemExit), so that an output file it was
    writing is removed instead of leaving its temporary file behind."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_exit)
    _init_worker(labels, config, single_thread=True)


def _annotator():
    if _WORKER.get("annotator") is None:
        raise NarrobError(f"the annotator could not be built: {_WORKER.get('error', 'unknown error')}")
    return _WORKER["annotator"]


def _annotate_one(item: StoryInput, text: str | None, fmt: str, out_dir: str | None,
                  warning: str | None = None) -> FileResult:
    t0 = time.perf_counter()
    try:
        if text is None:
            text, warning = read_story(item)
        output, count = _write(_annotate_in_parts(text, item.name), item, fmt, out_dir)
        return FileResult(item.name, output, count, time.perf_counter() - t0, None, warning)
    except NarrobError as exc:
        return FileResult(item.name, None, 0, time.perf_counter() - t0, str(exc))
    except OSError as exc:  # writing the output (a full disk, a folder that cannot be made)
        return FileResult(item.name, None, 0, time.perf_counter() - t0, _os_error(item.name, exc))
    except Exception as exc:  # noqa: BLE001 - one bad file must not stop the batch
        return FileResult(item.name, None, 0, time.perf_counter() - t0, f"{item.name}: {type(exc).__name__}: {exc}")


def _os_error(name: str, exc: OSError) -> str:
    where = f" ({exc.filename})" if exc.filename else ""
    return f"{name}: cannot write the output{where}: {exc.strerror or exc}"


def _star(args) -> FileResult:
    return _annotate_one(*args)


def _annotate_part(args) -> tuple[list, str | None]:
    """Annotations of one part of a large story, with offsets into the whole story."""
    from narrob_agent.narrate.parsing import _shift

    text, offset = args
    try:
        anns = _annotator().annotate_text(text)
    except NarrobError as exc:
        return [], str(exc)
    except Exception as exc:  # noqa: BLE001 - reported for the whole file
        return [], f"{type(exc).__name__}: {exc}"
    return [dataclasses.replace(a, sentence=_shift(a.sentence, offset)) for a in anns], None


def _run_task(task):
    kind, payload = task
    return _star(payload) if kind == "file" else _annotate_part(payload)


def split_for_workers(text: str, target_chars: int | None = None) -> list[tuple[int, str]]:
    """Cut a large story at paragraph breaks into ``(offset, part)`` of about ``target_chars``
    (default :data:`PART_CHARS`)."""
    target_chars = target_chars or PART_CHARS
    parts, start = [], 0
    while len(text) - start > target_chars:
        cut = text.find("\n\n", start + target_chars)
        if cut < 0:
            break
        parts.append((start, text[start:cut]))
        start = cut
    parts.append((start, text[start:]))
    return parts


def labels_as_data(labels: Iterable) -> list[dict]:
    """Plain dicts of a KB's labels (picklable for worker processes)."""
    out = []
    for label in labels:
        get = label.get if isinstance(label, dict) else (lambda k, lab=label: getattr(lab, k, None))
        out.append({k: get(k) for k in ("gesture", "text", "lemma", "synset")})
    return out


def annotate_batch(items: list[StoryInput], labels: Iterable, config=None, fmt: str = "jsonl",
                   out_dir: str | Path | None = None, jobs: int = 1, *, pool: WorkerPool | None = None,
                   cluster: str | None = None) -> Iterator[FileResult]:
    """Annotate ``items``; yields one :class:`FileResult` per item, in input order.

    With ``out_dir`` each result is written to ``out_dir/<name><suffix>`` (atomically) by the
    worker that made it; without it the rendered text is in ``FileResult.output``. ``pool``
    runs the batch on an open :class:`WorkerPool` (made for the same labels and config);
    ``cluster`` on a Dask cluster (``tcp://host:8786`` or ``local:N``) instead of ``jobs``.
    """
    if fmt not in FORMATS:
        raise NarrobError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")
    if jobs < 1:
        raise NarrobError(f"--jobs must be at least 1; got {jobs}")
    from narrob_agent.narrate.pipeline import AnnotatorConfig

    config = config or AnnotatorConfig()
    data = labels_as_data(labels)
    out = None if out_dir is None else str(out_dir)
    if cluster is not None:
        yield from _on_cluster(items, data, config, fmt, out, cluster)
        return
    if pool is not None:
        if pool.labels != data or pool.config != config:
            raise NarrobError("this worker pool was made for other labels or settings")
        jobs = pool.jobs
    # Standard input is read here: worker processes do not share it. Its warning (empty) is
    # passed on; its error is reported in its place among the results.
    tasks: list[tuple] = []
    early: dict[int, FileResult] = {}
    for item in items:
        text = warning = None
        if item.path is None:
            try:
                text, warning = read_story(item)
            except NarrobError as exc:
                early[len(tasks)] = FileResult(item.name, None, 0, 0.0, str(exc))
        tasks.append((item, text, fmt, out, warning))
    big = any(item.path is not None and _size(item.path) > 2 * PART_CHARS for item, *_rest in tasks)
    if not big:
        jobs = min(jobs, max(1, len(tasks)))
    if jobs == 1:
        _init_worker(data, config)
        if _WORKER.get("annotator") is None:
            raise NarrobError(f"the annotator could not be built: {_WORKER.get('error')}")
        for k, task in enumerate(tasks):
            yield early[k] if k in early else _annotate_one(*task)
        return
    # A large story is cut into parts at paragraph breaks, so that it too is spread over the
    # workers; its parts come back in order and are joined, rendered and written here.
    work: list[tuple] = []
    plans: list[tuple] = []
    for k, (item, text, fmt_, out_, warning) in enumerate(tasks):
        if k in early:
            plans.append(("done", early[k]))
            continue
        parts = None
        if item.path is not None and _size(item.path) > 2 * PART_CHARS:
            try:
                text, _warning = read_story(item)
                parts = split_for_workers(text)
            except NarrobError as exc:
                plans.append(("done", FileResult(item.name, None, 0, 0.0, str(exc))))
                continue
        if parts is None or len(parts) < 2:
            work.append(("file", (item, text, fmt_, out_, warning)))
            plans.append(("file", item))
        else:
            work.extend(("part", p[::-1]) for p in parts)
            plans.append(("parts", (item, len(parts))))
    own = pool is None
    if pool is None:
        pool = WorkerPool(jobs, data, config)
    executor = pool.executor
    try:
        futures = iter([executor.submit(_run_task, task) for task in work])

        def result(fallback):
            try:
                return next(futures).result()
            except BrokenProcessPool:
                return fallback

        for kind, plan in plans:
            if kind == "done":
                yield plan
            elif kind == "file":
                yield result(FileResult(plan.name, None, 0, 0.0, f"{plan.name}: {_DIED}"))
            else:
                yield _join_parts(plan[0], (result(([], _DIED)) for _ in range(plan[1])), fmt, out)
    finally:
        if own:
            pool.close()


_DIED = "a worker process died while annotating it (killed, or out of memory?)"


class WorkerPool:
    """Worker processes with their annotator built, for one or more batches.

    ``annotate_batch`` makes one per batch; a program annotating batch after batch (a test
    suite, a service) keeps one open instead of starting the workers every time. A pool
    whose worker died is broken: its remaining files fail, and a new pool is needed.
    """

    def __init__(self, jobs: int, labels: Iterable, config=None):
        from narrob_agent.narrate.pipeline import AnnotatorConfig

        if jobs < 1:
            raise NarrobError(f"--jobs must be at least 1; got {jobs}")
        self.jobs, self.labels, self.config = jobs, labels_as_data(labels), config or AnnotatorConfig()
        _ensure_shared_caches(self.config)
        ctx = mp.get_context("spawn")  # fork after BLAS/torch threads have started can hang
        # A process pool whose tasks fail when a worker dies (killed, out of memory): with
        # multiprocessing.Pool the lost task was waited for forever.
        self.executor = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_init_pool_worker,
                                            initargs=(self.labels, self.config))

    def close(self) -> None:
        _stop(self.executor)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _stop(executor: ProcessPoolExecutor) -> None:
    """Shut the pool down; on an interrupt (work still pending) terminate the workers, which
    then remove the output they were writing (see :func:`_init_pool_worker`)."""
    procs = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(10)


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


class _PartFailed(Exception):
    pass


def _join_parts(item: StoryInput, parts: Iterator, fmt: str, out_dir: str | None) -> FileResult:
    """Write a large story's parts as they arrive (re-numbered); one failed part fails the
    file, and the partly written temporary file is removed."""
    t0 = time.perf_counter()

    def chunks():
        base = 0
        for anns, err in parts:
            if err:
                raise _PartFailed(err)
            yield [dataclasses.replace(a, index=base + i) for i, a in enumerate(anns)]
            base += len(anns)

    try:
        output, count = _write(chunks(), item, fmt, out_dir)
    except (_PartFailed, NarrobError, OSError) as exc:
        for _rest in parts:  # keep the result stream in step for the files after this one
            pass
        why = _os_error(item.name, exc) if isinstance(exc, OSError) else f"{item.name}: {exc}"
        return FileResult(item.name, None, 0, time.perf_counter() - t0, why)
    return FileResult(item.name, output, count, time.perf_counter() - t0)


def _annotate_in_parts(text: str, name: str) -> Iterator[list]:
    """Annotations of ``text`` in consecutive lists; a large story part by part (paragraph
    breaks), so that only one part's annotations are held at a time."""
    if not text.strip():
        return
    annotator = _annotator()
    if len(text) <= 2 * PART_CHARS:
        yield from annotator.annotate_chunks(text, name)
        return
    from narrob_agent.narrate.parsing import _shift

    base = 0
    for offset, part in split_for_workers(text):
        for anns in annotator.annotate_chunks(part, name):
            yield [dataclasses.replace(a, index=base + i, sentence=_shift(a.sentence, offset))
                   for i, a in enumerate(anns)]
            base += len(anns)


def _write(chunks: Iterable[list], item: StoryInput, fmt: str, out_dir: str | None) -> tuple[str, int]:
    """Render the annotation chunks; write them atomically, streamed, to the output folder and
    return the path (or, without a folder, the text) and the number of sentences."""
    count = 0
    if out_dir is None:
        pieces: list[str] = []
        for anns in chunks:
            pieces.append(render(anns, fmt, source=item.name))
            count += len(anns)
        return "".join(pieces), count
    target = Path(out_dir) / (item.out_name + SUFFIXES[fmt])
    with atomic_open(target, "w") as handle:
        for anns in chunks:
            for piece in iter_render(anns, fmt, source=item.name):
                handle.write(piece)
            count += len(anns)
    os.chmod(target, 0o666 & ~_UMASK)  # temporary files are created 0600
    return str(target), count


def _ensure_shared_caches(config) -> None:
    # Build the LSA space once in the parent, so workers only load the cached file; only the
    # paper's mood detector uses it (the default one does not: no seconds spent on it then).
    if "emotion" in config.pipeline and config.mood == "paper":
        from narrob_agent.narrate.emotion import lsa_space

        lsa_space(config.emotion.lsa)



# --------------------------------------------------------------------------- Dask
#: Files in flight on a cluster at once, per worker (the texts wait in the scheduler's memory).
CLUSTER_WINDOW_PER_WORKER = 4
#: Seconds to reach a scheduler, or for a local cluster to start.
CLUSTER_TIMEOUT_S = 60


def _cluster_task(name: str, text: str, fmt: str, labels: list[dict], config) -> tuple[str | None, int, str | None]:
    """On a Dask worker: one story's rendered output and sentence count, or its error."""
    _init_worker(labels, config, single_thread=True)
    try:
        pieces: list[str] = []
        count = 0
        for anns in _annotate_in_parts(text, name):
            pieces.extend(iter_render(anns, fmt, source=name))
            count += len(anns)
        return "".join(pieces), count, None
    except NarrobError as exc:
        return None, 0, str(exc)
    except Exception as exc:  # noqa: BLE001 - one bad file must not stop the batch
        return None, 0, f"{name}: {type(exc).__name__}: {exc}"


def _cluster_part(text: str, offset: int, labels: list[dict], config) -> tuple[list, str | None]:
    """On a Dask worker: the annotations of one part of a large story (offsets into the whole
    story), or its error; joined, rendered and written by the client as with local workers."""
    _init_worker(labels, config, single_thread=True)
    return _annotate_part((text, offset))


def parse_cluster(spec: str) -> tuple[str, int | str]:
    """``("local", N)`` for ``local:N``, ``("remote", address)`` for ``tcp://host:port``."""
    if spec.startswith("local:"):
        count = spec[6:]
        if not count.isdigit() or not 1 <= int(count) <= 256:
            raise NarrobError(f"--cluster {spec}: local:N needs a number of workers from 1 to 256")
        return "local", int(count)
    if spec.startswith(("tcp://", "tls://")) and len(spec) > 6:
        return "remote", spec
    raise NarrobError(f"--cluster {spec!r}: give a Dask scheduler (tcp://host:8786) or local:N")


def _connect(spec: str):
    """A Dask client (and the local cluster it owns, or None) for ``spec``."""
    import logging

    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise NarrobError("--cluster needs Dask distributed: pip install 'dask[distributed]'") from None
    kind, where = parse_cluster(spec)
    if kind == "local":
        cluster = LocalCluster(n_workers=int(where), threads_per_worker=1, processes=True, host="127.0.0.1",
                               scheduler_port=0, dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
        try:
            return Client(cluster, timeout=CLUSTER_TIMEOUT_S), cluster
        except BaseException:
            cluster.close()
            raise
    try:
        return Client(str(where), timeout=CLUSTER_TIMEOUT_S), None
    except (OSError, TimeoutError) as exc:
        raise NarrobError(f"--cluster {spec}: cannot reach the Dask scheduler ({exc})") from None


def _write_text(text: str, item: StoryInput, fmt: str, out_dir: str | None) -> str:
    if out_dir is None:
        return text
    target = Path(out_dir) / (item.out_name + SUFFIXES[fmt])
    with atomic_open(target, "w") as handle:
        handle.write(text)
    os.chmod(target, 0o666 & ~_UMASK)
    return str(target)


def _on_cluster(items: list[StoryInput], data: list[dict], config, fmt: str, out: str | None,
                spec: str) -> Iterator[FileResult]:
    """:func:`annotate_batch` on a Dask cluster (see the module docstring)."""
    from distributed import KilledWorker

    _ensure_shared_caches(config)  # a local cluster's workers then load the cached space
    client, cluster = _connect(spec)
    try:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        window = workers * CLUSTER_WINDOW_PER_WORKER
        queue: list = []  # (item, future or None, early result, seconds)
        started: dict[int, float] = {}

        def submit(k: int, item: StoryInput):
            started[k] = time.perf_counter()
            try:
                text, warning = read_story(item)
            except NarrobError as exc:
                return item, None, FileResult(item.name, None, 0, 0.0, str(exc)), None
            # A large story is cut at paragraph breaks as for local workers (the same rule),
            # so its parts are spread over the cluster instead of one worker doing it all.
            parts = split_for_workers(text) if item.path is not None and _size(item.path) > 2 * PART_CHARS else []
            if len(parts) > 1:
                futures = [client.submit(_cluster_part, part, offset, data, config, pure=False,
                                         key=f"narrob-annotate-{k}-{n}-{os.getpid()}")
                           for n, (offset, part) in enumerate(parts)]
                return item, futures, None, warning
            # pure=False: the same text twice (two copies of a tale) is still two tasks.
            future = client.submit(_cluster_task, item.name, text, fmt, data, config, pure=False,
                                   key=f"narrob-annotate-{k}-{os.getpid()}")
            return item, future, None, warning

        def part_results(futures: list) -> Iterator[tuple[list, str | None]]:
            for future in futures:
                try:
                    yield future.result()
                except KilledWorker:
                    yield [], "the Dask workers running a part of it died (killed, or out of memory?)"
                except (OSError, TimeoutError) as exc:
                    yield [], f"lost the Dask scheduler ({exc})"

        pending = iter(enumerate(items))
        for k, item in pending:
            queue.append((k, *submit(k, item)))
            if len(queue) >= window:
                break
        while queue:
            k, item, future, early, warning = queue.pop(0)
            following = next(pending, None)
            if following is not None:
                queue.append((following[0], *submit(*following)))
            if early is not None:
                yield early
                continue
            if isinstance(future, list):
                started.pop(k)
                yield _join_parts(item, part_results(future), fmt, out)
                continue
            try:
                text, count, error = future.result()
            except KilledWorker:
                text, count, error = None, 0, f"{item.name}: the Dask workers running it died (killed, or out of memory?)"
            except (OSError, TimeoutError) as exc:
                text, count, error = None, 0, f"{item.name}: lost the Dask scheduler ({exc})"
            seconds = time.perf_counter() - started.pop(k)
            if error is None and text is not None:
                try:
                    output = _write_text(text, item, fmt, out)
                except OSError as exc:
                    yield FileResult(item.name, None, 0, seconds, _os_error(item.name, exc))
                    continue
                yield FileResult(item.name, output, count, seconds, None, warning)
            else:
                yield FileResult(item.name, None, 0, seconds, error)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
