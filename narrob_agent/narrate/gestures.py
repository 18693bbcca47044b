"""Gesture tags: which words of a sentence trigger which gesture of the knowledge base.

The method of the paper (section 4): first a direct match of the sentence's words and
phrases against the gesture labels (on lemmas, multi-word labels too); otherwise its verbs,
each lemmatised and scored against the knowledge base's lemmas with WordNet's shortest-path
similarity over the is-a relation between their most frequent senses, kept when the best
score reaches ``t_sim``. The tags are then ranked by the dependency graph, breadth first from
the root, so the root verb comes first (the paper's Cinderella example).

:class:`GestureLexicon` is the data (built from any knowledge base's label list);
:class:`GestureMatcher` finds matches in a :class:`~narrob_agent.narrate.doc.Sentence`;
writing them onto the document is the pipeline component's job.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.doc import GestureTag, Sentence

#: Parts of speech never matched directly by a one-word label: a label "no" (a head shake)
#: should fire on "No, said the king" (INTJ) but not on "there was no one" (DET).
_SKIP_POS = frozenset({"PUNCT", "SPACE", "SYM", "X", "DET", "ADP", "PRON", "AUX", "CCONJ", "SCONJ",
                       "PART", "NUM"})


@dataclass(frozen=True)
class GestureConfig:
    """Thresholds of the gesture stage.

    Attributes:
        t_sim: the paper's T_sim in [0, 1]: the least WordNet path similarity between a verb's
            most frequent sense and a label's sense for the verb to trigger that gesture. 0.5 is
            a direct is-a neighbour (weep -> sob's parent), 1.0 the same sense; the paper gives
            no number, 0.5 keeps "went" from triggering "come" only when a direct match exists.
        similarity_only_without_direct: the paper's "otherwise": score verbs only in sentences
            where no label matched directly.
        phrase_senses: let multi-word labels take part in the similarity stage through their
            head word's sense. Off by default: a label "come here" (sense come.v.01) would
            otherwise turn every "came" and "went" of a story into a beckoning gesture.
        general_verbs: let a verb more general than a label's sense (its is-a ancestor, such
            as "go" for follow.v.01 or "behave" for ramp.v.01) trigger that label. Off by
            default: a more specific verb ("sob" under weep) is a kind of the labelled action,
            a more general one is not.
        max_tags: keep at most this many tags per sentence (best priority first).
    """

    t_sim: float = 0.5
    similarity_only_without_direct: bool = True
    phrase_senses: bool = False
    general_verbs: bool = False
    max_tags: int = 8

    def __post_init__(self) -> None:
        if not 0.0 <= self.t_sim <= 1.0:
            raise NarrobError(f"t_sim must be in [0, 1]; got {self.t_sim}")
        if self.max_tags < 1:
            raise NarrobError(f"max_tags must be at least 1; got {self.max_tags}")


@dataclass(frozen=True)
class LabelEntry:
    """One label of one gesture: the words to match and the verb sense to compare with."""

    gesture: str
    text: str
    words: tuple[str, ...]  # lower-case lemmas of the label
    synset: str | None  # a verb sense name (e.g. "weep.v.01") for the similarity stage


def _field(label, name: str):
    if isinstance(label, Mapping):
        return label.get(name)
    return getattr(label, name, None)


class GestureLexicon:
    """The gesture labels of a knowledge base, indexed for matching.

    Build it with :meth:`from_labels` from ``kb.labels()`` (objects or mappings with
    ``gesture``, ``text``, ``lemma`` and optional ``synset``).
    """

    def __init__(self, entries: Iterable[LabelEntry]) -> None:
        self.entries: tuple[LabelEntry, ...] = tuple(entries)
        self.phrases: dict[tuple[str, ...], list[LabelEntry]] = {}
        for entry in self.entries:
            self.phrases.setdefault(entry.words, []).append(entry)
        self.max_words = max((len(k) for k in self.phrases), default=0)
        # One entry per distinct verb sense, first label wins (keeps ties deterministic);
        # ``word_senses`` leaves out the head-word senses of multi-word labels.
        self.senses: dict[str, LabelEntry] = {}
        self.word_senses: dict[str, LabelEntry] = {}
        for entry in self.entries:
            if entry.synset and entry.synset not in self.senses:
                self.senses[entry.synset] = entry
            if entry.synset and len(entry.words) == 1 and entry.synset not in self.word_senses:
                self.word_senses[entry.synset] = entry

    @classmethod
    def from_labels(cls, labels: Iterable, lemmatize: Callable[[str], list[str]] | None = None,
                    resolve_senses: bool = True) -> GestureLexicon:
        """Index a knowledge base's labels.

        A one-word label matches its lemma (and its text); a multi-word label ("come here",
        "i don't know") matches the lemmas of all its words in order, never its head word
        alone. ``lemmatize`` turns a label's text into lemmas the way sentences are
        lemmatised (the :class:`Annotator` passes its parser); by default WordNet's morphy.
        A label's verb sense is its ``synset`` when that is a verb sense, else the most
        frequent verb sense of its lemma when ``resolve_senses``; labels without a verb sense
        ("hello", "big") match directly only.
        """
        entries = []
        wn = None
        if lemmatize is None:
            lemmatize = _morphy_words
        for label in labels:
            gesture = _field(label, "gesture")
            text = " ".join((_field(label, "text") or "").split())
            lemma = " ".join((_field(label, "lemma") or text).split())
            if not gesture or not (text or lemma):
                raise NarrobError(f"gesture label without a gesture name or text: {label!r}")
            phrase = text or lemma
            if len(phrase.split()) > 1:
                keys = [tuple(w.lower() for w in lemmatize(phrase))]
            else:
                keys = [(lemma.lower(),), (phrase.lower(),)]
            synset = _field(label, "synset")
            if resolve_senses:
                if wn is None:
                    from narrob_agent.wordnet import wordnet

                    wn = wordnet()
                synset = _verb_sense(wn, synset, lemma)
            seen = set()
            for words in keys:
                if words and words not in seen:
                    seen.add(words)
                    entries.append(LabelEntry(str(gesture), phrase, words, synset if len(seen) == 1 else None))
        return cls(entries)

    def __len__(self) -> int:
        return len(self.entries)

    def gestures(self) -> list[str]:
        return sorted({e.gesture for e in self.entries})


def _morphy_words(text: str) -> list[str]:
    from narrob_agent.narrate.emotion import _morphy

    return [_morphy(w) for w in text.lower().split()]


def _verb_sense(wn, synset: str | None, lemma: str) -> str | None:
    if synset:
        try:
            found = wn.synset(synset)
        except Exception:  # noqa: BLE001 - NLTK raises several types for a bad name
            found = None
        if found is not None and found.pos() == "v":
            return found.name()
    words = lemma.lower().split()
    for candidate in ("_".join(words), words[0] if words else ""):
        if candidate:
            senses = wn.synsets(candidate, "v")
            if senses:
                return senses[0].name()
    return None


class WordNetScorer:
    """Path similarity between verb senses, fast: ancestor distances are computed once per sense.

    Gives the same numbers as NLTK's ``Synset.path_similarity`` for verbs (which simulates a
    root above WordNet's verb trees), about 50 times faster on repeated senses.
    """

    def __init__(self) -> None:
        from narrob_agent.wordnet import wordnet

        self.wn = wordnet()
        self._ancestors = functools.lru_cache(maxsize=None)(self._ancestor_distances)
        self.first_sense = functools.lru_cache(maxsize=None)(self._first_sense)

    def _first_sense(self, lemma: str) -> str | None:
        senses = self.wn.synsets(lemma, "v")
        return senses[0].name() if senses else None

    def _ancestor_distances(self, name: str) -> dict[str, int]:
        start = self.wn.synset(name)
        dist: dict[str, int] = {}
        queue = deque([(start, 0)])
        while queue:
            syn, depth = queue.popleft()
            key = syn.name()
            if key in dist:
                continue
            dist[key] = depth
            queue.extend((h, depth + 1) for h in syn.hypernyms())
            queue.extend((h, depth + 1) for h in syn.instance_hypernyms())
        dist["*ROOT*"] = max(dist.values()) + 1
        return dist

    def is_ancestor(self, a: str, b: str) -> bool:
        """Whether sense ``a`` is a proper is-a ancestor of sense ``b``."""
        return a != b and a in self._ancestors(b)

    def similarity(self, a: str, b: str) -> float:
        """Path similarity 1 / (1 + shortest is-a path) between two verb senses."""
        if a == b:
            return 1.0
        da, db = self._ancestors(a), self._ancestors(b)
        if len(db) < len(da):
            da, db = db, da
        best = min((d + db[k] for k, d in da.items() if k in db), default=None)
        return 0.0 if best is None else 1.0 / (1.0 + best)


def bfs_order(sentence: Sentence) -> list[int]:
    """Rank of each token when the dependency graph is walked breadth first from the root
    (children in sentence order); tokens not reached (a second root) follow in order."""
    n = len(sentence.tokens)
    rank = [n + i for i in range(n)]
    kids = sentence.children()
    roots = [t.i for t in sentence.tokens if t.head < 0 or t.head == t.i]
    queue = deque(roots)
    order = 0
    seen = set()
    while queue:
        i = queue.popleft()
        if i in seen:
            continue
        seen.add(i)
        rank[i] = order
        order += 1
        queue.extend(kids[i])
    return rank


def _degree_modifier(tokens, i: int) -> bool:
    """Whether token ``i`` is an adverb that only grades an adjective or adverb ("no" in "no
    longer", "little" in "a little more"): such a word is not said for itself, so a one-word
    label (the head shake of ``no``) does not fire on it."""
    tok = tokens[i]
    return tok.pos == "ADV" and 0 <= tok.head < len(tokens) and tok.head != i and tokens[tok.head].pos in ("ADV", "ADJ")


class GestureMatcher:
    """Finds the gesture tags of sentences (direct label matches, then verb similarity)."""

    def __init__(self, lexicon: GestureLexicon, config: GestureConfig | None = None) -> None:
        self.lexicon = lexicon
        self.config = config or GestureConfig()
        self._scorer: WordNetScorer | None = None
        self._verb_cache: dict[tuple[str, bool], tuple[float, LabelEntry | None, str | None]] = {}

    @property
    def scorer(self) -> WordNetScorer:
        if self._scorer is None:
            self._scorer = WordNetScorer()
        return self._scorer

    def match(self, sentence: Sentence) -> list[GestureTag]:
        """All tags of ``sentence``, best priority first."""
        tokens = sentence.tokens
        if not tokens or not self.lexicon.entries:
            return []
        rank = bfs_order(sentence)
        found: list[tuple[int, GestureTag]] = []
        covered = set()
        lemmas = [t.lemma.lower() for t in tokens]
        texts = [t.text.lower() for t in tokens]
        i = 0
        while i < len(tokens):
            hit = None
            for n in range(min(self.lexicon.max_words, len(tokens) - i), 0, -1):
                if n == 1 and (tokens[i].pos in _SKIP_POS or _degree_modifier(tokens, i)):
                    break
                if tokens[i].pos in ("PUNCT", "SPACE"):
                    break
                for seq in (tuple(lemmas[i:i + n]), tuple(texts[i:i + n])):
                    entries = self.lexicon.phrases.get(seq)
                    if entries:
                        hit = (n, entries, seq)
                        break
                if hit:
                    break
            if hit is None:
                i += 1
                continue
            n, entries, seq = hit
            best_rank = min(rank[i:i + n])
            span_text = sentence.text[tokens[i].start_char - sentence.start_char:
                                      tokens[i + n - 1].end_char - sentence.start_char]
            for entry in _unique_gestures(entries):
                reason = (f"label '{entry.text}' of {entry.gesture} matches "
                          f"{'lemma' if n == 1 else 'lemmas'} '{' '.join(seq)}' of '{span_text}'")
                found.append((best_rank, GestureTag(entry.gesture, i, span_text, 1.0, reason,
                                                    method="label", label=entry.text, span_end=i + n)))
            covered.update(range(i, i + n))
            i += n
        senses = self.lexicon.senses if self.config.phrase_senses else self.lexicon.word_senses
        if senses and not (found and self.config.similarity_only_without_direct):
            for tok in tokens:
                if tok.pos != "VERB" or tok.i in covered:
                    continue
                score, entry, sense = self._best_for_verb(tok.lemma.lower(), senses)
                if entry is not None and score >= self.config.t_sim:
                    reason = (f"verb '{tok.text}' (lemma {tok.lemma.lower()}, first sense {sense}) is "
                              f"{score:.2f}-similar to {entry.synset} of label '{entry.text}' "
                              f"(T_sim {self.config.t_sim:.2f})")
                    found.append((rank[tok.i], GestureTag(entry.gesture, tok.i, tok.text, round(score, 4),
                                                          reason, method="similarity", label=entry.text,
                                                          span_end=tok.i + 1)))
        found.sort(key=lambda item: (item[0], -item[1].score, item[1].trigger_index))
        tags = []
        for priority, (_rank, tag) in enumerate(found[: self.config.max_tags]):
            tags.append(GestureTag(tag.gesture, tag.trigger_index, tag.trigger_text, tag.score,
                                   tag.reason, priority, tag.method, tag.label, tag.span_end))
        return tags

    def _best_for_verb(self, lemma: str, senses: dict[str, LabelEntry]) -> tuple[float, LabelEntry | None, str | None]:
        key = (lemma, senses is self.lexicon.senses)
        cached = self._verb_cache.get(key)
        if cached is not None:
            return cached
        sense = self.scorer.first_sense(lemma)
        best: tuple[float, LabelEntry | None, str | None] = (0.0, None, sense)
        if sense is not None:
            for name, entry in senses.items():
                if not self.config.general_verbs and self.scorer.is_ancestor(sense, name):
                    continue
                score = self.scorer.similarity(sense, name)
                if score > best[0]:
                    best = (score, entry, sense)
        self._verb_cache[key] = best
        return best


def _unique_gestures(entries: list[LabelEntry]) -> list[LabelEntry]:
    seen, out = set(), []
    for entry in entries:
        if entry.gesture not in seen:
            seen.add(entry.gesture)
            out.append(entry)
    return out
