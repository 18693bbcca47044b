"""A knowledge base on disk: its folder, the write lock, atomic saves, initialisation.

A KB folder holds ``narrob.owl`` (RDF/XML, the source of truth Protégé opens),
``recordings/`` (one JSON file per gesture) and ``.lock``. Writers take an exclusive
``fcntl.flock`` on ``.lock``; a second writer waits up to a timeout and then gets a clear
error (see LOCK_TIMEOUT_S). Every file is written to a temporary file in the same folder, fsynced and moved into
place with ``os.replace``, recordings before the ontology that names them, so a reader (or a
process killed at any moment) sees the previous knowledge base or the new one, never a mix.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import os
import shutil
import time
from collections.abc import Iterator
from pathlib import Path

from narrob_agent.errors import NarrobError
from narrob_agent.fileio import atomic_path, atomic_write_bytes
from narrob_agent.paths import builtin_kb_dir, data_dir

OWL_NAME = "narrob.owl"
RECORDINGS = "recordings"
LOCK_NAME = ".lock"
#: Seconds a writer waits for the others before giving up: twenty people saving at once each
#: hold the lock for a reload and a write (well under a second each).
LOCK_TIMEOUT_S = 60.0


def builtin_owl_dir() -> Path:
    """``kb/owl/`` of the checkout: the shipped ontology and its recordings (never written)."""
    return builtin_kb_dir() / "owl"


def default_kb_dir() -> Path:
    """The per-user knowledge base (a copy of the built-in one made on first use)."""
    return data_dir() / "kb"


@contextlib.contextmanager
def locked(folder: Path, timeout_s: float = LOCK_TIMEOUT_S) -> Iterator[None]:
    """Hold the exclusive write lock of the KB in ``folder``; NarrobError after ``timeout_s``."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                if time.monotonic() >= deadline:
                    holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "?"
                    raise NarrobError(f"knowledge base {folder} is locked by another process "
                                      f"(pid {holder}) for more than {timeout_s:g} s; try again "
                                      f"when it has finished") from None
                time.sleep(0.02)
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the flock


def signature(path: Path) -> tuple[int, int, int] | None:
    """What identifies one version of a file (inode, size, mtime); None when missing.

    ``os.replace`` gives every save a new inode, so another process's save is always seen.
    """
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return (st.st_ino, st.st_size, st.st_mtime_ns)


def fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, data: bytes, fsync: bool = True) -> None:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``.

    With ``fsync=False`` the caller syncs (once for many files) before relying on them.
    """
    atomic_write_bytes(path, data, fsync=fsync)


CACHE_DIR = ".cache"


def cache_path(folder: Path, key: str) -> Path:
    """The quadstore snapshot of the KB in ``folder`` whose narrob.owl has sha256 ``key``."""
    return folder / CACHE_DIR / f"quadstore-{key[:32]}.sqlite3"


def write_cache(world, folder: Path, key: str) -> None:
    """Snapshot ``world``'s quadstore for narrob.owl of sha256 ``key``; old snapshots go.

    Best effort: a KB folder that cannot hold the snapshot still works, only slower to load.
    """
    import sqlite3

    if folder.resolve() == builtin_owl_dir().resolve():
        return  # the shipped folder gets no files beside the ones in git
    target = cache_path(folder, key)
    try:
        target.parent.mkdir(exist_ok=True)
        world.graph.commit()
        with atomic_path(target) as tmp:
            dst = sqlite3.connect(tmp)
            try:
                world.graph.db.backup(dst)
            finally:
                dst.close()
        for old in target.parent.glob("quadstore-*.sqlite3"):
            if old != target:
                old.unlink(missing_ok=True)
    except OSError:
        pass


def open_cached_world(cache: Path):
    """A World whose in-memory quadstore is a copy of the snapshot ``cache``.

    The copy is private to this process (owlready2's quadstore is single-process); the
    snapshot file itself is only read.
    """
    import sqlite3

    import owlready2

    memory = sqlite3.connect(":memory:", check_same_thread=False)
    source = sqlite3.connect(f"file:{cache}?mode=ro", uri=True)
    try:
        source.backup(memory)
    finally:
        source.close()
    # owlready2 treats a connection with an existing, non-empty file name as a quadstore to open.
    return owlready2.World(filename=str(cache), connection=memory, exclusive=False)


def is_empty_dir(folder: Path) -> bool:
    return folder.is_dir() and not any(p for p in folder.iterdir() if p.name not in (LOCK_NAME, CACHE_DIR))


#: Beside a copy of the built-in KB: the sha256 of the built-in narrob.owl it was copied from.
BUILTIN_STAMP = ".builtin"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def initialise(folder: Path, source: Path | None = None) -> None:
    """Fill an empty or missing ``folder`` with a copy of the built-in KB (``kb/owl/``)."""
    source = source or builtin_owl_dir()
    if not (source / OWL_NAME).is_file():
        raise NarrobError(f"the built-in knowledge base {source / OWL_NAME} is missing; "
                          f"rebuild it with `python scripts/make_gesture_library.py`")
    folder.mkdir(parents=True, exist_ok=True)
    with locked(folder):
        if (folder / OWL_NAME).exists():  # another process initialised it meanwhile
            return
        _copy_builtin(folder, source)


def refresh_builtin(folder: Path, source: Path | None = None) -> bool:
    """Bring an untouched copy of the built-in KB up to a newer built-in one; True if it did.

    A copy the user has changed (a gesture learned, renamed or deleted: its narrob.owl is no
    longer the one it was copied from) is left alone, as is a folder with no stamp.
    """
    source = source or builtin_owl_dir()
    stamp = folder / BUILTIN_STAMP
    try:
        copied_from = stamp.read_text("ascii").strip()
        shipped = _sha256(source / OWL_NAME)
        if copied_from == shipped or _sha256(folder / OWL_NAME) != copied_from:
            return False
    except OSError:
        return False
    with locked(folder):
        if _sha256(folder / OWL_NAME) != copied_from:  # changed by another process meanwhile
            return False
        _copy_builtin(folder, source)
    return True


def _copy_builtin(folder: Path, source: Path) -> None:
    """Copy the built-in KB into ``folder`` (the caller holds its lock): recordings first."""
    (folder / RECORDINGS).mkdir(exist_ok=True)
    for rec in sorted((source / RECORDINGS).glob("*.json")):
        write_atomic(folder / RECORDINGS / rec.name, rec.read_bytes())
    fsync_dir(folder / RECORDINGS)
    # The ontology last: it is what makes the folder a knowledge base.
    tmp = folder / f".{OWL_NAME}.init.tmp"
    shutil.copyfile(source / OWL_NAME, tmp)
    with open(tmp, "rb") as handle:
        os.fsync(handle.fileno())
    os.replace(tmp, folder / OWL_NAME)
    write_atomic(folder / BUILTIN_STAMP, _sha256(source / OWL_NAME).encode("ascii"))
    fsync_dir(folder)
