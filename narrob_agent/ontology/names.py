"""Safe names: gesture names (ontology individuals) and recording file names from labels.

A label is user text ("come here", ``../../x``, quotes, braces); it never reaches a query
or a path as it is. Gesture names are ASCII identifiers (``ComeHereGesture``); recording file
names are slugs (lowercase ASCII letters, digits and ``-``, capped in length, uniquified) that
are checked to resolve inside the recordings folder.
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Callable
from pathlib import Path

from narrob_agent.errors import NarrobError

#: A gesture (or concept) name: an ASCII identifier, as OWL tools show it.
NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")
#: A recording file name as the knowledge base writes it.
FILE_RE = re.compile(r"^[a-z0-9]+(?:-[a-z0-9]+)*\.json$")
#: Longest slug stem; keeps names readable and far from any file-system limit.
SLUG_MAX = 40
#: Longest label text and evaluator name accepted.
LABEL_MAX = 120
EVALUATOR_MAX = 64
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def slug(text: str, fallback: str = "gesture") -> str:
    """Lowercase ASCII letters, digits and single ``-``: ``"Come here!"`` -> ``"come-here"``."""
    ascii_text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    stem = re.sub(r"[^a-z0-9]+", "-", ascii_text.lower()).strip("-")
    stem = stem[:SLUG_MAX].rstrip("-")
    return stem or fallback


def unique(stem: str, taken: Callable[[str], bool], suffix: str = "") -> str:
    """``stem + suffix``, or ``stem-2 + suffix``, ``stem-3`` ... the first that is not taken."""
    candidate = stem + suffix
    n = 2
    while taken(candidate):
        candidate = f"{stem}-{n}{suffix}"
        n += 1
    return candidate


def gesture_name_from(text: str) -> str:
    """A CamelCase gesture name from a label: ``"come here"`` -> ``"ComeHereGesture"``."""
    words = [w for w in slug(text, fallback="").split("-") if w]
    stem = "".join(w.capitalize() for w in words)[:48]
    if not stem or not stem[0].isalpha():
        stem = "G" + stem
    return stem if stem.endswith("Gesture") else stem + "Gesture"


def check_name(name: str, what: str = "gesture name") -> str:
    """``name`` if it is a valid individual name; NarrobError otherwise."""
    if not isinstance(name, str) or not NAME_RE.match(name):
        shown = name if isinstance(name, str) and len(name) <= 80 else f"{str(name)[:80]}..."
        raise NarrobError(f"{what} {shown!r} is not valid: use an ASCII letter then letters, digits "
                          f"or '_', at most 64 characters (e.g. ComeHereGesture)")
    return name


def clean_text(text: str, what: str, limit: int) -> str:
    """``text`` with runs of white space made single; refuses empty, over-long or control text."""
    if not isinstance(text, str):
        raise NarrobError(f"{what} must be text, not {type(text).__name__}")
    if _CONTROL.search(text.replace("\t", " ").replace("\n", " ")):
        raise NarrobError(f"{what} {text[:40]!r} holds a control character")
    cleaned = " ".join(text.split())
    if not cleaned:
        raise NarrobError(f"{what} is empty")
    if len(cleaned) > limit:
        raise NarrobError(f"{what} is {len(cleaned)} characters long; at most {limit} are kept "
                          f"(starts {cleaned[:30]!r})")
    return cleaned


def clean_label(text: str) -> str:
    """A label as stored: lower case, single spaces, at most :data:`LABEL_MAX` characters."""
    return clean_text(text, "label", LABEL_MAX).lower()


def clean_evaluator(text: str) -> str:
    return clean_text(text, "evaluator", EVALUATOR_MAX)


def recording_path(folder: Path, file_name: str) -> Path:
    """The path of recording ``file_name`` inside ``folder``; refuses anything that could escape."""
    if not isinstance(file_name, str) or not FILE_RE.match(file_name):
        raise NarrobError(f"recording file name {str(file_name)[:80]!r} is not a safe name "
                          f"(lowercase letters, digits and '-', ending .json)")
    base = folder.resolve()
    path = (base / file_name).resolve()
    if path.parent != base:
        raise NarrobError(f"recording file name {file_name!r} resolves outside {base}")
    return path
