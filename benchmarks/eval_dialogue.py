"""Evaluation of the dialogue on user turns written as varied users write them.

The corpus (benchmarks/dialogue_corpus/{dev,test}.tsv) holds 424 turns of children,
teachers, researchers, rude users and fast typists in 14 kinds, each with the turns said
before it in the same session (its context) and a regular expression the answer must
contain (searched, case-insensitive, in ``reply [Action(...), ...]``). It was written and
split into dev and test (a seeded shuffle within each kind) before anything was tuned;
only dev is looked at while changing the dialogue.

For each turn: a fresh session on a scratch copy of the built-in knowledge base, the
context turns, then the turn. A reply is *good* when the pattern matches and it is not a
fallback; a *fallback* when the engine says it did not understand (the generic apology, a
clarifying question, a state asking again). Actions are returned by the engine, not carried out (no robot, no narration).

Run: .venv/bin/python benchmarks/eval_dialogue.py [--split dev|test|all] [--failures]
"""

from __future__ import annotations

import argparse
import collections
import re
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from _report import REPO

CORPUS = REPO / "benchmarks" / "dialogue_corpus"


@dataclass(frozen=True)
class Item:
    split: str
    category: str
    in_scope: bool
    context: tuple[str, ...]
    turn: str
    expect: str


def read_corpus(split: str) -> list[Item]:
    splits = ("dev", "test") if split == "all" else (split,)
    items = []
    for name in splits:
        path = CORPUS / f"{name}.tsv"
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines()[1:], 2):
            cols = line.split("\t")
            if len(cols) != 5:
                raise SystemExit(f"error: {path}:{number}: expected 5 tab-separated columns")
            category, scope, context, turn, expect = cols
            items.append(Item(name, category, scope == "yes",
                              tuple(t.strip() for t in context.split(" | ") if t.strip()), turn, expect))
    return items


def build_engine(kb_dir: Path):
    from narrob_agent.dialogue.engine import DialogueEngine
    from narrob_agent.dialogue.queries import KBQueries
    from narrob_agent.ontology import open_kb
    from narrob_agent.wordnet import wordnet

    kb = open_kb(kb_dir)
    return DialogueEngine(query=KBQueries(kb, wordnet))


def answer_text(result) -> str:
    # An action's arguments are names ("MagicShoe"): shown with their words apart as well.
    actions = ", ".join(f"{a} {re.sub(r'(?<=[a-z])(?=[A-Z])', ' ', str(a).partition('(')[2])}"
                        for a in result.actions)
    return f"{result.reply} [{actions}]"


def evaluate(items: list[Item]):
    """(rows of (item, answer, good, fallback))."""
    with tempfile.TemporaryDirectory(prefix="narrob-eval-") as tmp:
        kb_dir = Path(tmp) / "kb"
        engine = build_engine(kb_dir)
        rows = []
        for i, item in enumerate(items):
            session = f"eval{i}"
            for text in item.context:
                engine.turn(session, text)
            result = engine.turn(session, item.turn)
            text = answer_text(result)
            good = re.search(item.expect, text, re.IGNORECASE) is not None
            fallback = not getattr(result, "understood", True)
            rows.append((item, text, good, fallback))
        shutil.rmtree(kb_dir, ignore_errors=True)
    return rows


def report(rows) -> str:
    by = collections.defaultdict(list)
    for row in rows:
        by[row[0].category].append(row)
    lines = [f"{'kind':16} {'turns':>5} {'good':>6} {'fallback':>9}"]

    def line(name, group):
        n = len(group)
        good = sum(r[2] for r in group)
        in_scope = [r for r in group if r[0].in_scope]
        fb = sum(r[3] for r in in_scope)
        fb_text = f"{100 * fb / len(in_scope):8.1f}%" if in_scope else "       - "
        return f"{name:16} {n:5d} {100 * good / n:5.1f}% {fb_text}"

    for name in sorted(by):
        lines.append(line(name, by[name]))
    lines.append(line("all", rows))
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # second_a / second_b: 48 phrasings of the second role-play's kinds (descriptions,
    # learner grammar, "and the X one?"), written before that work; b was kept unseen.
    parser.add_argument("--split", default="dev", choices=("dev", "test", "all", "second_a", "second_b"))
    parser.add_argument("--failures", action="store_true", help="list the turns that failed")
    args = parser.parse_args(argv)
    rows = evaluate(read_corpus(args.split))
    print(f"split {args.split}: good = the reply matches its pattern; fallback = of in-scope turns")
    print(report(rows))
    if args.failures:
        for item, text, good, fallback in rows:
            if not good:
                ctx = " | ".join(item.context)
                print(f"\n[{item.category}] {ctx + ' || ' if ctx else ''}{item.turn}\n  want /{item.expect}/"
                      f"\n  got  {text[:220]}{'  (fallback)' if fallback else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
