"""Atomic file writes: a reader sees the old file or the complete new one, never a part."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", encoding: str | None = "utf-8",
                fsync: bool = True) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on a clean exit fsync it and ``os.replace`` it.

    On an exception the temporary file is removed and ``path`` is left as it was. With
    ``fsync=False`` a reader still never sees a part, but a power cut may lose the new
    content (for files rewritten very often, or when the caller syncs many files once).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    # mkstemp makes the file private; give it the mode a plain open() would (or the old file's).
    try:
        mode_bits = target.stat().st_mode & 0o777
    except FileNotFoundError:
        mode_bits = 0o666 & ~_umask()
    os.chmod(tmp, mode_bits)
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


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def atomic_write_text(path: str | os.PathLike[str], text: str, fsync: bool = True) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_open(path, "w", fsync=fsync) as handle:
        handle.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, fsync: bool = True) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb", encoding=None, fsync=fsync) as handle:
        handle.write(data)
