"""Evaluation of the mood detector: the LSA detector against the plain NRC lexicon-count
baseline on hand-labelled sentences (accuracy, macro-F1 and per-class F1), with a paired
bootstrap of the differences and a few ablations. Writes its tables into docs/annotation.md.

Run: .venv/bin/python benchmarks/eval_emotion.py [--data FILE.tsv] [--tales] [--no-write]

A second, independent check set: benchmarks/emotion/tales_labels.tsv labels sentences of the
public-domain tales in ../shared/data/stories by reference only (file, character start, end,
label); the sentences are read from there at run time and the set is skipped with a message when
the tales are absent. With the default data its rows are added to the main table ("tales"
split); ``--tales`` evaluates on that set alone.

The default data is benchmarks/emotion/labelled.tsv (story, label, sentence; dev = stories
01-05, used for tuning; test = the rest, held out). ``--data`` takes any other labelled set as
TSV with the label in the first column and the sentence in the last (labels: anger, disgust,
fear, joy, sadness, surprise, neutral; also accepted: happiness/happy -> joy, sad -> sadness,
angry -> anger, none/no emotion -> neutral); it is all treated as test data.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

import numpy as np

from _report import REPO, table

from narrob_agent.fileio import atomic_write_text  # noqa: E402
from narrob_agent.narrate.doc import EKMAN, NEUTRAL, Sentence  # noqa: E402

DATA = REPO / "benchmarks" / "emotion" / "labelled.tsv"
TALES = REPO / "benchmarks" / "emotion" / "tales_labels.tsv"
TALES_DIR = REPO.parent / "shared" / "data" / "stories"
DOC = REPO / "docs" / "annotation.md"
CLASSES = (*EKMAN, NEUTRAL)
_ALIASES = {"happiness": "joy", "happy": "joy", "sad": "sadness", "angry": "anger", "fearful": "fear",
            "surprised": "surprise", "disgusted": "disgust", "none": "neutral", "no emotion": "neutral",
            "noemo": "neutral", "fear ": "fear"}


def load(path: Path) -> tuple[list[str], list[str], np.ndarray]:
    """Sentences, labels and a dev mask."""
    texts, labels, dev = [], [], []
    own = path.resolve() == DATA.resolve()
    for number, line in enumerate(path.read_text("utf-8").splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        cols = line.split("\t")
        if own:
            story, label, text = cols
        else:
            story, label, text = "", cols[0], cols[-1]
        label = _ALIASES.get(label.strip().lower(), label.strip().lower())
        if label not in CLASSES:
            raise SystemExit(f"{path}:{number}: unknown label {label!r}")
        texts.append(text.strip())
        labels.append(label)
        dev.append(own and story <= "05")
    return texts, labels, np.array(dev)


def load_tales(path: Path = TALES, root: Path = TALES_DIR) -> tuple[list[str], list[str]] | None:
    """The tales check set: sentences read from ``root`` by (file, start, end), with labels;
    None (and a message) when the tales are not there."""
    if not root.is_dir():
        print(f"tales check set skipped: {root} is absent")
        return None
    texts, labels, cache = [], [], {}
    for number, line in enumerate(path.read_text("utf-8").splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        name, start, end, label = line.split("\t")
        if name not in cache:
            file = root / name
            if not file.is_file():
                print(f"tales check set skipped: {file} is absent")
                return None
            cache[name] = file.read_text("utf-8")
        label = _ALIASES.get(label.strip().lower(), label.strip().lower())
        if label not in CLASSES:
            raise SystemExit(f"{path}:{number}: unknown label {label!r}")
        texts.append(" ".join(cache[name][int(start):int(end)].split()))
        labels.append(label)
    return texts, labels


def metrics(pred: np.ndarray, gold: np.ndarray) -> tuple[float, float, dict[str, float]]:
    acc = float((pred == gold).mean()) if len(gold) else 0.0
    f1 = {}
    for c in CLASSES:
        tp = int(((pred == c) & (gold == c)).sum())
        fp = int(((pred == c) & (gold != c)).sum())
        fn = int(((pred != c) & (gold == c)).sum())
        f1[c] = 2 * tp / max(2 * tp + fp + fn, 1)
    present = [c for c in CLASSES if (gold == c).any()]
    return acc, float(np.mean([f1[c] for c in present])), f1


def bootstrap(pred_a, pred_b, gold, n=2000, seed=0) -> dict[str, tuple[float, float, float]]:
    """Paired bootstrap of (a - b) for accuracy and macro-F1: mean, 2.5 % and 97.5 % points,
    and the share of resamples where a beats b."""
    rng = np.random.default_rng(seed)
    diffs = {"accuracy": [], "macro-F1": []}
    for _ in range(n):
        idx = rng.integers(0, len(gold), len(gold))
        a, b = metrics(pred_a[idx], gold[idx]), metrics(pred_b[idx], gold[idx])
        diffs["accuracy"].append(a[0] - b[0])
        diffs["macro-F1"].append(a[1] - b[1])
    return {k: (float(np.mean(v)), float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5)),
                float(np.mean(np.array(v) > 0))) for k, v in diffs.items()}


def parse(texts: list[str]) -> list[Sentence]:
    from narrob_agent.narrate.parsing import SpacyParser

    parser = SpacyParser()
    out = []
    for text, sentences in zip(texts, parser.parse_many(texts)):
        # A labelled line is one unit even when the parser splits it.
        out.append(Sentence(text, 0, len(text), tuple(t for s in sentences for t in s.tokens)))
    return out


def main() -> None:
    args = sys.argv[1:]
    path = Path(args[args.index("--data") + 1]) if "--data" in args else DATA
    tales = load_tales() if path.resolve() == DATA.resolve() or "--tales" in args else None
    if "--tales" in args:
        if tales is None:
            return
        path = TALES
        texts, labels, dev = *tales, np.zeros(len(tales[0]), bool)
        tales = None
    else:
        texts, labels, dev = load(path)
    gold = np.array(labels)
    sentences = parse(texts)
    tales_sentences = parse(tales[0]) if tales else []

    from narrob_agent.narrate.emotion import EmotionConfig, EmotionDetector, LexiconBaseline

    detector = EmotionDetector()
    cfg = detector.config
    systems = {"LSA detector (default)": detector, "NRC lexicon-count baseline": LexiconBaseline()}
    ablations = {
        "LSA, no lexicon boost in the sentence vector": dataclasses.replace(cfg, lexicon_boost=0.0),
        "LSA, no negation handling": dataclasses.replace(cfg, negation_weight=1.0),
        "LSA, no intensifiers": dataclasses.replace(cfg, intensifier_weight=1.0),
        "LSA, beacons unweighted": dataclasses.replace(cfg, beacon_specificity=0.0),
        "LSA, nearest 5 beacons per set": dataclasses.replace(cfg, top_k=5),
        "LSA, no single-word peak (word_peak 0)": dataclasses.replace(cfg, word_peak=0.0),
        "LSA, no damping without an NRC word": dataclasses.replace(cfg, unlexical_factor=1.0),
    }
    for name, c in ablations.items():
        systems[name] = EmotionDetector(c, detector.space)
    preds = {name: np.array([m.emotion for m in s.moods(sentences)]) for name, s in systems.items()}

    splits = [("test (held out)", ~dev)] if dev.any() else [("all", np.ones(len(gold), bool))]
    if dev.any():
        splits += [("dev (tuning)", dev), ("all", np.ones(len(gold), bool))]
    lines = [f"Data: `{path.relative_to(REPO) if path.is_relative_to(REPO) else path}`, {len(gold)} sentences "
             f"({', '.join(f'{c} {int((gold == c).sum())}' for c in CLASSES)}). "
             f"Space: {detector.space.term_vectors.shape[0]:,} terms x {detector.space.term_vectors.shape[1]} "
             f"dimensions; th_e = {cfg.th_e}, top_k = {cfg.top_k}, word_peak = {cfg.word_peak}, "
             f"unlexical_factor = {cfg.unlexical_factor}."]
    rows = []
    main_names = ["LSA detector (default)", "NRC lexicon-count baseline"]
    for split, mask in splits:
        for name in main_names:
            acc, macro, f1 = metrics(preds[name][mask], gold[mask])
            rows.append([split, name, f"{acc:.3f}", f"{macro:.3f}", *(f"{f1[c]:.2f}" for c in CLASSES)])
    if tales:
        tales_gold = np.array(tales[1])
        for name in main_names:
            pred = np.array([m.emotion for m in systems[name].moods(tales_sentences)])
            acc, macro, f1 = metrics(pred, tales_gold)
            rows.append(["tales (check)", name, f"{acc:.3f}", f"{macro:.3f}", *(f"{f1[c]:.2f}" for c in CLASSES)])
        lines.append(f"Tales check set: `{TALES.relative_to(REPO)}`, {len(tales_gold)} sentences of "
                     f"{len({ln.split(chr(9))[0] for ln in TALES.read_text('utf-8').splitlines() if ln and ln[0] != '#'})} "
                     f"public-domain tales read from ../shared ("
                     f"{', '.join(f'{c} {int((tales_gold == c).sum())}' for c in CLASSES)}).")
    lines.append(table(["split", "system", "accuracy", "macro-F1", *(f"F1 {c}" for c in CLASSES)], rows))
    test_mask = splits[0][1]
    boot = bootstrap(preds[main_names[0]][test_mask], preds[main_names[1]][test_mask], gold[test_mask])
    lines.append("Paired bootstrap on the " + splits[0][0] + " split (2,000 resamples), LSA minus baseline: " +
                 "; ".join(f"{k} {m:+.3f} (95 % interval {lo:+.3f} to {hi:+.3f}, LSA ahead in {p:.0%})"
                           for k, (m, lo, hi, p) in boot.items()) + ".")
    abl = []
    for name in systems:
        if name in main_names[1:]:
            continue
        acc, macro, _ = metrics(preds[name][test_mask], gold[test_mask])
        abl.append([name, f"{acc:.3f}", f"{macro:.3f}"])
    lines.append(f"Ablations on the {splits[0][0]} split:")
    lines.append(table(["variant", "accuracy", "macro-F1"], abl))
    conf = [[g] + [int(((gold[test_mask] == g) & (preds[main_names[0]][test_mask] == p)).sum()) for p in CLASSES]
            for g in CLASSES]
    lines.append(f"Confusion of the LSA detector on the {splits[0][0]} split (rows: label, columns: predicted):")
    lines.append(table(["label", *CLASSES], conf))
    import datetime

    lines.insert(0, f"_Run {datetime.datetime.now():%Y-%m-%d %H:%M}; space key {detector.space.key}._")
    report = "\n\n".join(lines)
    print(report)
    if "--no-write" not in args and path.resolve() == DATA.resolve():
        _write_doc(report)


def _write_doc(report: str) -> None:
    key = "emotion-eval"
    block = f"<!-- begin {key} -->\n{report}\n<!-- end {key} -->"
    text = DOC.read_text("utf-8") if DOC.exists() else "# Story annotation\n"
    pattern = re.compile(rf"<!-- begin {key} -->.*?<!-- end {key} -->", re.S)
    text = pattern.sub(lambda _m: block, text) if pattern.search(text) else text.rstrip() + "\n\n" + block + "\n"
    atomic_write_text(DOC, text)
    print(f"wrote the evaluation into {DOC}")


if __name__ == "__main__":
    main()
