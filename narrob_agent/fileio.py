"""Atomic file writes: a reader sees the old file or the complete new one, never a part.

Two shapes of the same mechanism: :func:`atomic_open` for content written through a file
handle, :func:`atomic_path` for content that another program or library writes to a path
(a video encoder, SQLite, ffmpeg). Both put a temporary file beside the target, give it the
mode an ordinary file would have, and ``os.replace`` it only when it is complete.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


def _umask() -> int:
    """The process's umask, read without changing it (``os.umask`` would, for all threads)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


def _temp_beside(target: Path, suffix: str) -> tuple[int, Path]:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    # mkstemp makes the file private; give it the mode a plain open() would (or the old file's).
    try:
        mode_bits = target.stat().st_mode & 0o777
    except FileNotFoundError:
        mode_bits = 0o666 & ~_umask()
    os.chmod(tmp, mode_bits)
    return fd, Path(tmp)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", encoding: str | None = "utf-8",
                fsync: bool = True) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on a clean exit fsync it and ``os.replace`` it.

    On an exception the temporary file is removed and ``path`` is left as it was. With
    ``fsync=False`` a reader still never sees a part, but a power cut may lose the new
    content (for files rewritten very often, or when the caller syncs many files once).
    """
    target = Path(path)
    fd, tmp = _temp_beside(target, ".tmp")
    binary = "b" in mode
    try:
        with os.fdopen(fd, mode, encoding=None if binary else encoding) as handle:
            yield handle
            handle.flush()
            if fsync:
                os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def temp_path_beside(path: str | os.PathLike[str]) -> Path:
    """A new empty file beside ``path``, with its suffix and an ordinary file's mode; the
    caller fills it and ``os.replace``s it over ``path``, or removes it."""
    target = Path(path)
    fd, tmp = _temp_beside(target, target.suffix)
    os.close(fd)
    return tmp


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix, so tools that go by it pick the format);
    on a clean exit it replaces ``path``, on an exception it is removed."""
    target = Path(path)
    tmp = temp_path_beside(target)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str, fsync: bool = True) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_open(path, "w", fsync=fsync) as handle:
        handle.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, fsync: bool = True) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb", encoding=None, fsync=fsync) as handle:
        handle.write(data)
