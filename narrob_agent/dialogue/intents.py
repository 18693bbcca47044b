"""Intent matching for a sentence no specific category understood.

Each intent is a canonical request the S-AIML understands ("TELL ME A STORY") with example
phrasings (``kb/aiml/intents.txt``: ``CANONICAL :: example | example | ...``). A sentence is
compared with every example by cosine similarity of TF-IDF vectors over word 1-2-grams and
character 2-4-grams (fitted with scikit-learn; a sentence is then scored with the fitted
analyzers, vocabularies and idf and one product, without transform()'s per-call overhead), so
"can u read me sumthing" still lands near "read me a story". The best example's similarity is
the confidence: at or above :attr:`accept` the canonical request is answered; between
:attr:`ask` and it, the robot asks whether that is what was meant; below, it asks a
clarifying question.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from narrob_agent.errors import NarrobError

#: Default thresholds (chosen on the dev split of benchmarks/dialogue_corpus only).
ACCEPT = 0.45
ASK = 0.35
_WORD = re.compile(r"[a-z0-9]+")


def _near(word: str, known: set[str]) -> bool:
    """A word one edit (or two, for long words) from one of ``known``."""
    from rapidfuzz.distance import DamerauLevenshtein

    limit = 1 if len(word) <= 5 else 2
    return any(abs(len(k) - len(word)) <= limit and DamerauLevenshtein.distance(word, k) <= limit for k in known)


@dataclass(frozen=True)
class Intent:
    canonical: str
    examples: tuple[str, ...]


@dataclass(frozen=True)
class Guess:
    canonical: str
    score: float
    example: str


def read_intents(path: str | Path) -> list[Intent]:
    """Parse an intents file; a malformed line fails with ``file:line``."""
    path = Path(path)
    intents = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        canonical, sep, examples = line.partition("::")
        ex = tuple(e.strip() for e in examples.split("|") if e.strip())
        if not sep or not canonical.strip() or not ex:
            raise NarrobError(f"{path}:{number}: expected 'CANONICAL REQUEST :: example | example'")
        intents.append(Intent(" ".join(canonical.split()), ex))
    return intents


class IntentMatcher:
    """Nearest example phrasing by TF-IDF cosine similarity (see the module docstring)."""

    def __init__(self, intents: Iterable[Intent], accept: float = ACCEPT, ask: float = ASK):
        from sklearn.feature_extraction.text import TfidfVectorizer
        from sklearn.pipeline import FeatureUnion

        self.intents = list(intents)
        self.accept, self.ask = accept, ask
        self._labels: list[str] = []
        self._texts: list[str] = []
        self._words: dict[str, set[str]] = {}
        for intent in self.intents:
            for example in (intent.canonical.lower(), *intent.examples):
                self._labels.append(intent.canonical)
                self._texts.append(example.lower())
                self._words.setdefault(intent.canonical, set()).update(_WORD.findall(example.lower()))
        if not self._texts:
            self._vectorizer = None
            return
        self._vectorizer = FeatureUnion([
            ("words", TfidfVectorizer(analyzer="word", ngram_range=(1, 2), token_pattern=r"(?u)\b\w+\b",
                                      sublinear_tf=True)),
            ("chars", TfidfVectorizer(analyzer="char_wb", ngram_range=(2, 4), sublinear_tf=True)),
        ])
        matrix = self._vectorizer.fit_transform(self._texts)
        # Each half has unit norm; the union's norm is sqrt(2): scale so cosine is in [0, 1].
        # Dense (examples x features, a few hundred by a few thousand): a sentence's few
        # features pick its columns.
        self._matrix = np.asarray((matrix / 2 ** 0.5).todense())
        # What transform() does for one sentence, without its per-call checks (milliseconds
        # a sentence): each half's analyzer, vocabulary and idf, in the union's order.
        self._halves = [(vec.build_analyzer(), vec.vocabulary_, vec.idf_)
                        for _name, vec in self._vectorizer.transformer_list]

    def vector(self, text: str) -> tuple[np.ndarray, np.ndarray]:
        """The sentence's TF-IDF vector as (feature columns, values), as the fitted union
        gives it: sublinear counts times idf, each half of unit length, over sqrt(2)."""
        columns: list[np.ndarray] = []
        values: list[np.ndarray] = []
        offset = 0
        for analyzer, vocabulary, idf in self._halves:
            counts: dict[int, int] = {}
            for gram in analyzer(text):
                j = vocabulary.get(gram)
                if j is not None:
                    counts[j] = counts.get(j, 0) + 1
            if counts:
                cols = np.fromiter(counts, dtype=np.intp, count=len(counts))
                tf = np.fromiter(counts.values(), dtype=np.float64, count=len(counts))
                weights = (np.log(tf) + 1.0) * idf[cols]
                weights /= np.sqrt(np.dot(weights, weights))
                columns.append(cols + offset)
                values.append(weights / 2 ** 0.5)
            offset += len(idf)
        if not columns:
            return np.zeros(0, dtype=np.intp), np.zeros(0)
        return np.concatenate(columns), np.concatenate(values)

    def match(self, text: str) -> Guess | None:
        """The nearest intent with its confidence, or None without intents or words."""
        if self._vectorizer is None or not text.strip():
            return None
        cols, weights = self.vector(text.lower())
        sims = self._matrix[:, cols] @ weights
        best = int(sims.argmax())
        label = self._labels[best]
        # One shared word in a long sentence is no match ("remove the label hello from ..."
        # is not HELLO): the similarity is scaled by the share of the sentence's words that
        # the intent's examples use (a misspelt word counts when it is close to one).
        words = [w for w in _WORD.findall(text.lower()) if len(w) > 1] or _WORD.findall(text.lower())
        known = self._words.get(label, set())
        covered = sum(1 for w in words if w in known or _near(w, known)) / max(1, len(words))
        return Guess(label, float(sims[best]) * covered ** 0.5, self._texts[best])


__all__ = ["ACCEPT", "ASK", "Guess", "Intent", "IntentMatcher", "read_intents"]
