"""Shared by the benchmarks: the machine's description and writing a section of
``docs/benchmarks.md`` (between markers, atomically, so benchmarks can run in any order).
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import os
import platform
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from narrob_agent.fileio import atomic_write_text  # noqa: E402

DOC = REPO / "docs" / "benchmarks.md"
_HEADER = """# Benchmarks

Speed is measured here, never in timed tests. Run them all with `make bench`
(or one with `.venv/bin/python benchmarks/bench_NAME.py`); each rewrites its own section
below with the machine and the date.
"""


def machine() -> str:
    """CPU model, core count, Python and OS, in one line."""
    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()} {platform.release()}"


def shared_dir() -> Path | None:
    path = Path(os.environ.get("NARROB_SHARED_DIR", REPO.parent / "shared"))
    return path if path.is_dir() else None


def write_section(key: str, title: str, body: str) -> None:
    """Replace (or append) the section ``key`` of docs/benchmarks.md with ``body``."""
    stamp = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    section = (f"<!-- begin {key} -->\n## {title}\n\n_Measured {stamp} on {machine()}._\n\n"
               f"{body.strip()}\n<!-- end {key} -->")
    DOC.parent.mkdir(parents=True, exist_ok=True)
    with open(DOC.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        text = DOC.read_text() if DOC.exists() else _HEADER
        pattern = re.compile(rf"<!-- begin {re.escape(key)} -->.*?<!-- end {re.escape(key)} -->", re.S)
        if pattern.search(text):
            text = pattern.sub(lambda _m: section, text)
        else:
            text = text.rstrip() + "\n\n" + section + "\n"
        atomic_write_text(DOC, text)
    print(f"wrote section {key!r} of {DOC}")


def table(headers: list[str], rows: list[list]) -> str:
    """A Markdown table."""
    out = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)
