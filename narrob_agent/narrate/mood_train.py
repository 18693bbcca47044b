"""Training the default mood model from the training file the project ships.

The training file (``narrob_agent/narrate/data/mood-train.tsv``; columns source, split, label,
text) holds the GoEmotions development comments of ``../shared/data/emotion-dev`` (Apache-2.0,
see ``data/NOTICE``) and the project's own labelled story sentences of stories 01-05
(``benchmarks/emotion/labelled.tsv``). A fifth of the GoEmotions rows, drawn once with a fixed
seed and stratified by label, are marked ``heldout``: never trained on, never used to choose a
setting; ``benchmarks/eval_emotion.py`` reports them.

:func:`train_default_model` parses the ``train`` rows, chooses the regularisation ``C`` and the
neutral factor by 5-fold cross-validation (the mean macro-F1 of three groups: single-label
comments, majority-label comments with neutral, story sentences, so that no genre dominates),
fits the model on all ``train`` rows and saves it. Everything is seeded: the same file gives
the same model.

Reddit's labels are not a story's: its "anger" is mostly annoyance and disapproval, so words
such as "furious" or "rage" are rare in it and weakly tied to anger. Every word of VADER's
lexicon whose WordNet senses name exactly one emotion (:func:`~narrob_agent.narrate.mood.wordnet_emotions`)
is therefore also a one-word training example of that emotion (:func:`lexicon_examples`,
weight ``LEXICON_EXAMPLE_WEIGHT``): lexical knowledge that holds in every genre. Adding them
leaves the cross-validated comment figures about level and lifts the story sets (see
docs/annotation.md).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.doc import Sentence
from narrob_agent.narrate.mood import CLASSES, MoodModel, decide, featurize, fit_mood_model

__all__ = ["TrainingRow", "cross_validate", "fit_with_lexicon", "import_training_rows", "lexicon_examples", "load_training_file", "macro_f1",
           "parse_units", "train_default_model", "training_file_path"]

GRID_C = (0.5, 1.0)
LEXICON_EXAMPLE_WEIGHT = 1.0
GRID_NEUTRAL = (1.0, 1.5, 2.0)
SEED = 0


@dataclass(frozen=True)
class TrainingRow:
    source: str  # "goemotions-single" | "goemotions-majority" | "narrob-stories"
    split: str  # "train" | "heldout"
    label: str
    text: str


def training_file_path() -> Path:
    return Path(__file__).parent / "data" / "mood-train.tsv"


def load_training_file(path: Path | None = None) -> list[TrainingRow]:
    path = path or training_file_path()
    if not path.is_file():
        raise NarrobError(f"{path}: the mood training file is missing")
    rows = []
    with path.open(encoding="utf-8", newline="") as handle:
        for number, cols in enumerate(csv.reader(handle, delimiter="\t", quoting=csv.QUOTE_MINIMAL), 1):
            if number == 1 and cols[:1] == ["source"]:
                continue
            if len(cols) != 4 or cols[2] not in CLASSES:
                raise NarrobError(f"{path}:{number}: not a training row (source, split, label, text)")
            rows.append(TrainingRow(*cols))
    return rows


def import_training_rows(emotion_dev: Path, stories_tsv: Path) -> list[TrainingRow]:
    """The training rows from the GoEmotions files of ``emotion_dev`` (duplicates across the two
    files kept once) and the stories 01-05 of ``stories_tsv``, with the held-out fifth marked."""
    rows: list[tuple[str, str, str]] = []
    seen: set[str] = set()
    single = emotion_dev / "goemotions-dev-ekman-single.tsv"
    majority = emotion_dev / "goemotions-dev-ekman-majority.tsv"
    for path in (single, majority):
        if not path.is_file():
            raise NarrobError(f"{path}: missing (see ../shared/data/emotion-dev/README.md)")
    for line in single.read_text("utf-8").splitlines()[1:]:
        text, _fine, label = line.split("\t")
        if text not in seen:
            seen.add(text)
            rows.append(("goemotions-single", label, text))
    for line in majority.read_text("utf-8").splitlines()[1:]:
        _id, label, _agree, _n, text = line.split("\t")
        if text not in seen:
            seen.add(text)
            rows.append(("goemotions-majority", label, text))
    rng = np.random.default_rng(SEED)
    held: set[int] = set()
    labels = np.array([r[1] for r in rows])
    for label in CLASSES:  # a fifth of every label, so rare ones are held out too
        idx = np.flatnonzero(labels == label)
        held.update(rng.choice(idx, size=len(idx) // 5, replace=False).tolist())
    out = [TrainingRow(s, "heldout" if k in held else "train", label, text) for k, (s, label, text) in enumerate(rows)]
    for line in stories_tsv.read_text("utf-8").splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        story, label, text = line.split("\t")
        if story <= "05":  # stories 06-12 are the stories' own held-out part
            out.append(TrainingRow("narrob-stories", "train", label.strip(), text.strip()))
    return out


def write_training_file(rows: Sequence[TrainingRow], path: Path | None = None) -> Path:
    from narrob_agent.fileio import atomic_write_text

    path = path or training_file_path()
    buf = io.StringIO()
    writer = csv.writer(buf, delimiter="\t", lineterminator="\n")
    writer.writerow(["source", "split", "label", "text"])
    for r in rows:
        writer.writerow([r.source, r.split, r.label, " ".join(r.text.split())])
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, buf.getvalue())
    return path


def parse_units(texts: Sequence[str]) -> list[Sentence]:
    """Each text parsed (spaCy) as one unit."""
    from narrob_agent.narrate.parsing import SpacyParser, join_sentences

    parser = SpacyParser()
    out = []
    for text, ss in zip(texts, parser.parse_many(texts)):
        out.append(join_sentences(ss, text) if ss else Sentence(text, 0, len(text), ()))
    return out


def lexicon_examples() -> tuple[list[dict[str, float]], list[str]]:
    """One-word training examples: VADER's words whose WordNet senses name one emotion."""
    from narrob_agent.narrate.mood import _vader, wordnet_emotions

    words, labels = [], []
    for word in sorted(_vader().lexicon):
        if word.isalpha() and len(word) > 2:
            emotions = wordnet_emotions(word)
            if len(emotions) == 1:
                words.append(word)
                labels.append(emotions[0])
    sentences = parse_units(words)
    return [featurize(s)[0] for s in sentences], labels


def macro_f1(pred: Sequence[str], gold: Sequence[str]) -> float:
    """Mean F1 over the classes present in ``gold``."""
    p, g = np.asarray(pred), np.asarray(gold)
    scores = []
    for c in CLASSES:
        if not (g == c).any():
            continue
        tp = int(((p == c) & (g == c)).sum())
        scores.append(2 * tp / max(2 * tp + int(((p == c) & (g != c)).sum()) + int(((p != c) & (g == c)).sum()), 1))
    return float(np.mean(scores)) if scores else 0.0


def predict(model: MoodModel, feats: Sequence[dict[str, float]], neutral_bias: float | None = None) -> list[str]:
    bias = model.neutral_bias if neutral_bias is None else neutral_bias
    return [model.classes[decide(p, model.classes, bias)[0]] for p in model.probabilities(feats)]


def fit_with_lexicon(feats: Sequence[dict[str, float]], labels: Sequence[str], c: float,
                     extra: tuple[list[dict[str, float]], list[str]], **kw) -> MoodModel:
    """The model fitted on ``feats`` and the one-word lexicon examples ``extra``."""
    weights = [1.0] * len(feats) + [LEXICON_EXAMPLE_WEIGHT] * len(extra[0])
    return fit_mood_model([*feats, *extra[0]], [*labels, *extra[1]], c=c, sample_weight=weights, **kw)


def cross_validate(feats: Sequence[dict[str, float]], labels: Sequence[str], c: float,
                   biases: Sequence[float], folds: int = 5,
                   extra: tuple[list[dict[str, float]], list[str]] | None = None) -> dict[float, np.ndarray]:
    """Out-of-fold predictions for every neutral factor in ``biases`` (stratified folds, seeded);
    every fold's model also learns from the lexicon examples ``extra``."""
    from sklearn.model_selection import StratifiedKFold

    extra = extra if extra is not None else lexicon_examples()
    y = np.asarray(labels)
    out = {b: np.empty(len(y), dtype=object) for b in biases}
    for train, test in StratifiedKFold(folds, shuffle=True, random_state=SEED).split(np.zeros(len(y)), y):
        model = fit_with_lexicon([feats[i] for i in train], list(y[train]), c, extra)
        part = [feats[i] for i in test]
        for b in biases:
            out[b][test] = predict(model, part, b)
    return {b: v.astype(str) for b, v in out.items()}


def train_default_model(rows: Sequence[TrainingRow] | None = None, out: Path | None = None,
                        log: Callable[[str], None] = print) -> tuple[MoodModel, list[list]]:
    """Choose C and the neutral factor by cross-validation, fit on all ``train`` rows, save.
    Returns the model and the cross-validation table (C, factor, macro-F1 per group, mean)."""
    from narrob_agent.narrate.mood import default_model_path

    rows = [r for r in (rows or load_training_file()) if r.split == "train"]
    log(f"parsing {len(rows)} training sentences")
    sentences = parse_units([r.text for r in rows])
    feats = [featurize(s)[0] for s in sentences]
    labels = np.array([r.label for r in rows])
    extra = lexicon_examples()
    log(f"{len(extra[0])} one-word lexicon examples")
    groups = {name: np.array([r.source == name for r in rows])
              for name in ("goemotions-single", "goemotions-majority", "narrob-stories")}
    table, best = [], None
    for c in GRID_C:
        preds = cross_validate(feats, list(labels), c, GRID_NEUTRAL, extra=extra)
        for b, pred in preds.items():
            per = [macro_f1(pred[m], labels[m]) for m in groups.values()]
            mean = float(np.mean(per))
            table.append([c, b, *[round(x, 3) for x in per], round(mean, 3)])
            log(f"C={c} neutral factor={b}: " + ", ".join(f"{n} {x:.3f}" for n, x in zip(groups, per)) +
                f"; mean {mean:.3f}")
            if best is None or mean > best[0]:
                best = (mean, c, b)
    assert best is not None
    _mean, c, b = best
    info = (f"trained on {len(rows)} rows of mood-train.tsv and {len(extra[0])} one-word lexicon examples; "
            f"C={c}, neutral factor={b} chosen by 5-fold CV (mean macro-F1 {best[0]:.3f})")
    model = fit_with_lexicon(feats, list(labels), c, extra, neutral_bias=b, info=info)
    path = out or default_model_path()
    model.save(path)
    log(f"wrote {path}: {info}")
    return model, table
