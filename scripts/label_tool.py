"""Record hand labels of gesture triggers for every sentence of a shared tale.

    .venv/bin/python scripts/label_tool.py split FILE.txt        # numbered sentences to read
    .venv/bin/python scripts/label_tool.py build DECISIONS OUT.jsonl [--split heldout2]

The labeller reads the numbered sentences and writes a decisions file by hand: a line
``@ FILE.txt`` starts a tale; then ``N Gesture:words | Gesture:words#2`` gives sentence N's
gestures, each at the words that call for it (``#k``: the k-th occurrence of those words in
the sentence; white space in the text may be any run of spaces or line breaks). A sentence
not listed has no gesture; a line ``N -`` says so explicitly; ``#`` starts a comment line. ``build`` turns that into
labels.jsonl lines (file, split, sentence offsets, sha1, gestures with offsets) for EVERY
sentence of each tale, checked so that the offsets slice the file to exactly the sentence.

Sentences are split by a fixed rule (no model, so the split does not move with a library
version): paragraphs at blank lines; inside a paragraph, a sentence ends after ``.``, ``!``
or ``?`` (and any closing quotes or brackets) followed by white space and then a capital
letter, an opening quote or a digit, except after a few abbreviations (Mr., Mrs., Dr., St.).
The title line is a sentence of its own (its label is always "no gesture").
"""

from __future__ import annotations

import hashlib
import json
import re
import sys
from pathlib import Path

from narrob_agent.fileio import atomic_write_text

REPO = Path(__file__).resolve().parents[1]
STORIES = REPO.parent / "shared" / "data" / "stories"

#: The gestures the labelling guide (docs/narration.md) labels; Emphasis is a beat, never a label.
GESTURES = frozenset(
    f"{name}Gesture" for name in (
        "Big", "Bow", "Cheer", "ComeHere", "Cry", "Follow", "Hear", "Knock", "Look", "No", "Point",
        "RaiseHand", "Shrug", "Small", "Stop", "Think", "Thunder", "Wave", "Yes",
    )
)

_PARAGRAPH = re.compile(r"\S(?:.*?\S)?(?=\s*\n\s*\n|\s*\Z)", re.S)
_END = re.compile(r"[.!?]+['\"’”)\]]*(?=\s+['\"‘“(\[]?[A-Z0-9])")
_ABBREVIATIONS = ("Mr.", "Mrs.", "Dr.", "St.")


def sha1_of(sentence: str) -> str:
    """First 12 hex digits of the sentence's sha1, its white space collapsed (labels.jsonl's rule)."""
    return hashlib.sha1(" ".join(sentence.split()).encode("utf-8")).hexdigest()[:12]


def split_sentences(text: str) -> list[tuple[int, int]]:
    """Character spans of every sentence of ``text`` (see the module docstring for the rule)."""
    spans = []
    for para in _PARAGRAPH.finditer(text):
        start, stop = para.start(), para.end()
        for m in _END.finditer(text, start, stop):
            if any(text[max(start, m.start() - len(a) + 1):m.start() + 1] == a for a in _ABBREVIATIONS):
                continue
            spans.append((start, m.end()))
            start = m.end()
            while text[start].isspace():
                start += 1
        spans.append((start, stop))
    return spans


def _words_span(text: str, s: int, e: int, words: str, nth: int, where: str) -> tuple[int, int]:
    pattern = re.compile(r"\s+".join(re.escape(w) for w in words.split()))
    hits = list(pattern.finditer(text, s, e))
    if len(hits) < nth:
        raise SystemExit(f"error: {where}: {words!r} occurs {len(hits)} times in the sentence, not {nth}")
    return hits[nth - 1].start(), hits[nth - 1].end()


def build(decisions: Path, split: str) -> list[dict]:
    """The label rows of every tale named in ``decisions``."""
    tales: dict[str, dict[int, list[tuple[str, str, int]]]] = {}
    current = None
    for number, line in enumerate(decisions.read_text().splitlines(), 1):
        line = line.split("  #", 1)[0].strip()
        where = f"{decisions}:{number}"
        if not line or line.startswith("#"):
            continue
        if line.startswith("@"):
            current = line[1:].strip()
            tales[current] = {}
            continue
        if current is None:
            raise SystemExit(f"error: {where}: a sentence before any '@ FILE' line")
        index, _, rest = line.partition(" ")
        gestures = []
        for item in filter(None, (p.strip() for p in rest.split("|"))):
            if item == "-":
                continue
            name, _, words = item.partition(":")
            name = name if name.endswith("Gesture") else name + "Gesture"
            if name not in GESTURES or not words:
                raise SystemExit(f"error: {where}: {item!r} is not Gesture:words with a known gesture")
            words, _, occurrence = words.partition("#")
            gestures.append((name, words, int(occurrence or 1)))
        if int(index) in tales[current]:
            raise SystemExit(f"error: {where}: sentence {index} of {current} labelled twice")
        tales[current][int(index)] = gestures
    rows = []
    for name, labelled in tales.items():
        text = _read_tale(name)
        spans = split_sentences(text)
        if max(labelled, default=0) >= len(spans):
            raise SystemExit(f"error: {name}: sentence {max(labelled)} but the tale has {len(spans)}")
        covered = "".join(text[s:e] for s, e in spans)
        assert "".join(covered.split()) == "".join(text.split()), name  # every character in a sentence
        for i, (s, e) in enumerate(spans):
            assert text[s:e] == text[s:e].strip() and text[s:e], (name, i)
            if i == 0 and labelled.get(0):
                raise SystemExit(f"error: {name}: the title gets no gesture (guide)")
            found = sorted((_words_span(text, s, e, words, nth, f"{name} sentence {i}"), gesture)
                           for gesture, words, nth in labelled.get(i, []))
            rows.append({"file": name, "split": split, "sentence": [s, e], "sha1": sha1_of(text[s:e]),
                         "gestures": [{"gesture": g, "span": [a, b]} for (a, b), g in found]})
    return rows


def _read_tale(name: str) -> str:
    path = STORIES / name
    if "/" in name or not path.is_file():
        raise SystemExit(f"error: {name}: not a tale in {STORIES}")
    return path.read_text()


def main(argv: list[str]) -> None:
    if len(argv) == 2 and argv[0] == "split":
        text = _read_tale(argv[1])
        for i, (s, e) in enumerate(split_sentences(text)):
            print(f"{i:3d} [{s},{e}] {' '.join(text[s:e].split())}")
    elif len(argv) in (3, 5) and argv[0] == "build":
        split = argv[4] if len(argv) == 5 and argv[3] == "--split" else "heldout2"
        rows = build(Path(argv[1]), split)
        atomic_write_text(argv[2], "".join(json.dumps(r) + "\n" for r in rows))
        print(f"{len(rows)} sentences, {sum(bool(r['gestures']) for r in rows)} with a gesture -> {argv[2]}")
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
