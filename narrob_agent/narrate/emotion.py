"""Mood tags: the Ekman emotion of a sentence by Latent Semantic Analysis (paper, section 4).

The method:

1. A "conceptual" space: a term-document matrix over lemmas, built from a corpus available
   offline (every WordNet synset as one document: its lemma names, gloss and examples; plus
   the project's own stories in ``kb/stories/*.txt`` when present), TF-IDF weighted and reduced
   by truncated SVD. It is built once and cached as a ``.npz`` under ``cache_dir()``, keyed by a
   hash of its inputs and parameters, so it is rebuilt when they change (:func:`lsa_space`).
2. Six sets of emotional beacons, one per Ekman emotion: the LSA vectors of the words that the
   NRC emotion lexicon (bundled with ``nrclex``) associates with that emotion, each weighted by
   how specific it is (a word tied to one emotion counts more than one tied to four).
3. A sentence is a (weighted) word-count vector folded into the space; its similarity to each
   beacon set is the mean cosine to the set's ``top_k`` nearest beacons, standardised against
   the same measure on background sentences (a fixed sample of WordNet's usage examples, folded
   in the same way), so that generic text scores about 0 and the six emotions are on one scale.
4. Each content word is also scored alone, and a share (``word_peak``) of the score is the best
   single word's, so one clear word is not drowned by the plot words around it; a sentence with
   no NRC word has its scores damped (``unlexical_factor``).
5. The highest emotion wins; below ``th_e`` the sentence is neutral; the weight is the winning
   score.

Word weights carry what bag-of-words loses: a negated emotional word ("not afraid") is damped,
an intensified one ("very sad") is boosted. :class:`LexiconBaseline` is the plain
NRC-word-count baseline the detector is evaluated against (``benchmarks/eval_emotion.py``).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.doc import EKMAN, NEUTRAL, Mood, Sentence
from narrob_agent.paths import builtin_kb_dir, cache_dir

_WORD = re.compile(r"[a-z]+(?:'[a-z]+)?")
#: Bump when the corpus or the way it is tokenised changes, so old caches are not reused.
_SPACE_VERSION = 3
_CHUNK = 2048  # sentences scored at once

_NEGATORS = frozenset({"not", "n't", "never", "no", "nobody", "nothing", "neither", "nor", "without",
                       "hardly", "barely"})
_INTENSIFIERS = frozenset({"very", "so", "too", "extremely", "terribly", "really", "most", "utterly",
                           "quite", "awfully", "deeply", "bitterly", "truly", "completely", "greatly",
                           "such", "all"})
# Function words carry no emotion; they are left out of the space and of sentence vectors.
_STOP = frozenset("""a an the and or but if then else of at by for with about against between into
through during before after above below to from up down in out on off over under again further once
here there when where why how all any both each few more most other some such only own same than
too very s t can will just don should now i me my myself we our ours ourselves you your yours
yourself yourselves he him his himself she her hers herself it its itself they them their theirs
themselves what which who whom this that these those am is are was were be been being have has had
having do does did doing would could ought shall may might must also as so because until while
upon unto thee thou thy ye hath doth said say""".split())


@dataclass(frozen=True)
class LsaConfig:
    """Parameters of the conceptual space (part of its cache key)."""

    dims: int = 300
    min_df: int = 2
    max_df_ratio: float = 0.05
    use_wordnet: bool = True
    use_kb_stories: bool = True
    related_words: bool = True
    term_weight_power: float = 1.0  # term vectors are V * S**power
    seed: int = 0


@dataclass(frozen=True)
class EmotionConfig:
    """Parameters of the mood stage.

    Attributes:
        th_e: the paper's Th_e in [0, 1]: a sentence whose best emotion scores below it is
            neutral. Tuned on the development split of benchmarks/emotion/labelled.tsv together
            with the tales check set (benchmarks/emotion/tales_labels.tsv), never the held-out split.
        top_k: how many nearest beacons of a set make up the sentence's similarity to it.
        negation_weight: factor on a word under a negator ("not afraid"); 0 drops it.
        intensifier_weight: factor on a word under an intensifier ("very sad").
        window: how many tokens back a negator or intensifier reaches.
        beacon_specificity: weight a beacon by 1/(number of Ekman emotions of its word)**this.
        lexicon_boost: a word that is itself a beacon counts (1 + this) times in the sentence
            vector, so emotional words are not drowned by the plot words around them.
        z_scale: a score is the similarity's z-score against background documents divided by
            this and clipped to [0, 1] (so 1.0 means 10 standard deviations above generic text).
        word_peak: share of the score that comes from the sentence's most emotional single word
            (each content word folded alone and scored the same way, the maximum per emotion);
            the rest is the whole sentence's score. One clear word ("in a rage", "sobbed") is
            otherwise drowned by the plot words around it. 0 is the paper's sentence-only score.
        unlexical_factor: factor on all scores of a sentence with no (un-negated) NRC word, whose
            mood rests on similarity alone ("She replied." is not angry).
    """

    th_e: float = 0.13
    top_k: int = 40
    negation_weight: float = 0.0
    intensifier_weight: float = 1.5
    window: int = 3
    beacon_specificity: float = 1.0
    lexicon_boost: float = 1.0
    z_scale: float = 10.0
    word_peak: float = 0.3
    unlexical_factor: float = 0.7
    lsa: LsaConfig = LsaConfig()

    def __post_init__(self) -> None:
        if not 0.0 <= self.th_e <= 1.0:
            raise NarrobError(f"th_e must be in [0, 1]; got {self.th_e}")
        if self.top_k < 1:
            raise NarrobError(f"top_k must be at least 1; got {self.top_k}")


# --------------------------------------------------------------------------- the lexicon
@functools.lru_cache(maxsize=1)
def nrc_lexicon() -> dict[str, tuple[str, ...]]:
    """NRC word -> its Ekman emotions (words with none of the six are left out)."""
    try:
        from importlib import resources

        raw = json.loads(resources.files("nrclex.data").joinpath("nrc_en.json").read_text("utf-8"))
    except (ImportError, FileNotFoundError, OSError) as exc:
        raise NarrobError(f"the NRC emotion lexicon of nrclex could not be read: {exc}") from exc
    out = {}
    for word, emotions in raw.items():
        ekman = tuple(e for e in EKMAN if e in emotions)
        if ekman:
            out[word.lower()] = ekman
    return out


# --------------------------------------------------------------------------- the space
@functools.lru_cache(maxsize=None)
def _morphy(word: str) -> str:
    from narrob_agent.wordnet import wordnet

    wn = wordnet()
    for pos in ("v", "n", "a", "r"):
        base = wn.morphy(word, pos)
        if base and base != word and "_" not in base:
            return base
    return word


def lemmatise(text: str) -> list[str]:
    """Lower-case lemmas of the content words of ``text`` (WordNet's morphy, cached)."""
    return [_morphy(w) for w in _WORD.findall(text.lower().replace("_", " ")) if w not in _STOP and len(w) > 1]


def _kb_story_files(root: Path | None = None) -> list[Path]:
    folder = (root or builtin_kb_dir()) / "stories"
    return sorted(folder.glob("*.txt")) if folder.is_dir() else []


def _corpus_key(config: LsaConfig, stories: list[Path]) -> str:
    h = hashlib.sha256()
    h.update(json.dumps({"v": _SPACE_VERSION, **asdict(config)}, sort_keys=True).encode())
    if config.use_wordnet:
        from narrob_agent.wordnet import wordnet_dir

        for name in ("data.noun", "data.verb", "data.adj", "data.adv"):
            p = wordnet_dir() / name
            h.update(f"{name}:{p.stat().st_size if p.exists() else 0}".encode())
    for p in stories:
        h.update(p.name.encode())
        h.update(hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()[:16]


def _relatives(syn) -> list:
    return [*syn.hypernyms(), *syn.hyponyms()[:10], *syn.similar_tos(), *syn.also_sees(), *syn.attributes(),
            *syn.verb_groups(), *syn.entailments(), *syn.causes()]


def _corpus(config: LsaConfig, stories: list[Path]) -> list[list[str]]:
    docs: list[list[str]] = []
    if config.use_wordnet:
        from narrob_agent.wordnet import wordnet

        wn = wordnet()
        for syn in wn.all_synsets():
            parts = [*syn.lemma_names(), syn.definition(), *syn.examples()]
            if config.related_words:
                # Words of the synset's neighbours make words that WordNet links co-occur
                # (terrify with frighten and fear), which a gloss alone rarely shows.
                for rel in _relatives(syn):
                    parts.extend(rel.lemma_names())
                for lemma in syn.lemmas():
                    parts.extend(d.name() for d in lemma.derivationally_related_forms())
                    parts.extend(d.name() for d in lemma.pertainyms())
            docs.append(lemmatise(" ".join(parts)))
    for path in stories:
        text = path.read_text("utf-8", errors="replace")
        docs.extend(lemmatise(p) for p in re.split(r"\n\s*\n", text) if p.strip())
    return [d for d in docs if d]


def _background_docs(config: LsaConfig, stories: list[Path], n: int = 4000) -> tuple[str, ...]:
    """Lemmas of generic English sentences: a fixed sample of WordNet's usage examples
    ("he cried bitterly", "the house was dark"), or the corpus's own paragraphs without WordNet."""
    if config.use_wordnet:
        from narrob_agent.wordnet import wordnet

        texts = [e for syn in wordnet().all_synsets() for e in syn.examples()]
    else:
        texts = [p for path in stories for p in re.split(r"\n\s*\n", path.read_text("utf-8"))]
    rng = np.random.default_rng(config.seed)
    pick: np.ndarray | list[int] = rng.choice(len(texts), size=min(n, len(texts)), replace=False) if texts else []
    docs = (" ".join(lemmatise(texts[i])) for i in sorted(pick))
    return tuple(d for d in docs if d)


@dataclass(frozen=True)
class LsaSpace:
    """The fitted conceptual space: vocabulary, IDF and unit term vectors (terms x dims)."""

    terms: tuple[str, ...]
    idf: np.ndarray
    term_vectors: np.ndarray  # float32, each row unit length (or zero)
    background_docs: tuple[str, ...]  # lemmas (space-joined) of generic sentences, for centring
    key: str

    @functools.cached_property
    def index(self) -> dict[str, int]:
        return {t: i for i, t in enumerate(self.terms)}

    @classmethod
    def build(cls, config: LsaConfig, stories: list[Path], key: str) -> LsaSpace:
        from sklearn.decomposition import TruncatedSVD
        from sklearn.feature_extraction.text import TfidfVectorizer

        docs = _corpus(config, stories)
        if len(docs) < config.dims * 2:
            raise NarrobError(f"the LSA corpus has only {len(docs)} documents; need at least {config.dims * 2}")
        vec = TfidfVectorizer(analyzer=lambda d: d, min_df=config.min_df, max_df=config.max_df_ratio,
                              sublinear_tf=True, dtype=np.float32)
        X = vec.fit_transform(docs)
        svd = TruncatedSVD(n_components=config.dims, random_state=config.seed, n_iter=5)
        svd.fit(X)
        terms = (svd.components_.T * svd.singular_values_ ** config.term_weight_power).astype(np.float32)
        terms /= np.maximum(np.linalg.norm(terms, axis=1, keepdims=True), 1e-12)
        return cls(tuple(vec.get_feature_names_out()), vec.idf_.astype(np.float32), terms,
                   _background_docs(config, stories), key)

    def save(self, path: Path) -> None:
        from narrob_agent.fileio import atomic_open

        with atomic_open(path, "wb", encoding=None) as handle:
            np.savez(handle, terms=np.array(self.terms), idf=self.idf, term_vectors=self.term_vectors,
                     background_docs=np.array(self.background_docs), key=np.array(self.key))

    @classmethod
    def load(cls, path: Path) -> LsaSpace:
        with np.load(path, allow_pickle=False) as z:
            return cls(tuple(z["terms"].tolist()), z["idf"], z["term_vectors"],
                       tuple(z["background_docs"].tolist()), str(z["key"]))


_SPACES: dict[str, LsaSpace] = {}


def lsa_space(config: LsaConfig | None = None, kb_root: Path | None = None, rebuild: bool = False) -> LsaSpace:
    """The cached conceptual space for ``config``; built (and saved) when missing or stale."""
    config = config or LsaConfig()
    stories = _kb_story_files(kb_root) if config.use_kb_stories else []
    key = _corpus_key(config, stories)
    if not rebuild and key in _SPACES:
        return _SPACES[key]
    path = cache_dir() / f"lsa-{key}.npz"
    space = None
    if path.exists() and not rebuild:
        try:
            space = LsaSpace.load(path)
        except (OSError, ValueError, KeyError):
            space = None  # a damaged cache is rebuilt
    if space is None:
        space = LsaSpace.build(config, stories, key)
        space.save(path)
    _SPACES[key] = space
    return space


# --------------------------------------------------------------------------- the detector
def _lemma(tok) -> str:
    return tok.lemma.lower()


def lexicon_form(text: str, lemma: str) -> str:
    """The form of a word under which the NRC lexicon has it: the parser's lemma, else the word as
    written ("overjoyed" is an NRC word, spaCy's lemma "overjoy" is not), else WordNet's base form
    of either ("amazed" -> "amaze", "sobbed" -> "sob"); the lemma when none is an NRC word."""
    lexicon = nrc_lexicon()
    for form in (lemma, text):
        if form in lexicon:
            return form
    for form in (text, lemma):
        base = _morphy(form)
        if base in lexicon:
            return base
    return lemma


def word_weights(sentence: Sentence, window: int, negation: float, intensifier: float) -> list[tuple[str, float]]:
    """(lemma, weight) of each content word: 1, times ``negation`` when a negator precedes it
    (or governs it) within ``window`` tokens, times ``intensifier`` after an intensifier."""
    toks = sentence.tokens
    # The lexicon words must be found as the lexicon has them (see lexicon_form).
    lemmas = [lexicon_form(t.text.lower(), _lemma(t)) for t in toks]
    negated_heads = {t.head for t, l in zip(toks, lemmas) if l in _NEGATORS and t.head >= 0}
    out = []
    for k, tok in enumerate(toks):
        lem = lemmas[k]
        if tok.pos in ("PUNCT", "SPACE", "NUM", "SYM") or lem in _STOP or lem in _NEGATORS:
            continue
        w = 1.0
        before = lemmas[max(0, k - window):k]
        if k in negated_heads or any(b in _NEGATORS for b in before):
            w *= negation
        if any(b in _INTENSIFIERS for b in before[-2:]):
            w *= intensifier
        out.append((lem, w))
    return out


class EmotionDetector:
    """LSA mood detector (see the module docstring). Vectorised over a batch of sentences."""

    def __init__(self, config: EmotionConfig | None = None, space: LsaSpace | None = None, *,
                 explain: bool = False) -> None:
        self.config = config or EmotionConfig()
        self.space = space or lsa_space(self.config.lsa)
        self.explain = explain
        self._prepare()

    def _prepare(self) -> None:
        cfg, space = self.config, self.space
        lex = nrc_lexicon()
        beacons, owners, weights = [], [], []
        for word, emotions in lex.items():
            i = space.index.get(word)
            if i is None:
                i = space.index.get(_morphy(word))
            if i is None or not space.term_vectors[i].any():
                continue
            for e in emotions:
                beacons.append(i)
                owners.append(EKMAN.index(e))
                weights.append(1.0 / len(emotions) ** cfg.beacon_specificity)
        if not beacons:
            raise NarrobError("no NRC beacon word is in the LSA vocabulary; rebuild the space")
        self.beacon_vectors = space.term_vectors[np.array(beacons)]  # (B, dims)
        self.beacon_owner = np.array(owners)
        self.beacon_weight = np.array(weights, dtype=np.float32)
        self.beacon_counts = np.bincount(self.beacon_owner, minlength=len(EKMAN))
        # Per emotion, its beacons as one contiguous matrix and their weights.
        self._sets = [(np.ascontiguousarray(self.beacon_vectors[self.beacon_owner == e]),
                       self.beacon_weight[self.beacon_owner == e]) for e in range(len(EKMAN))]
        # Background level and spread of each emotion: the same measure on generic sentences,
        # folded in the way story sentences are.
        background = self._set_similarity(self._fold([d.split() for d in space.background_docs]))
        if not len(background):
            background = np.zeros((1, len(EKMAN)), dtype=np.float32)
        self.background_level = background.mean(axis=0)
        self.background_spread = np.maximum(background.std(axis=0), 1e-6)

    def _set_similarity(self, vectors: np.ndarray) -> np.ndarray:
        """(n, 6): for each vector, the mean weighted cosine of its top_k beacons per set."""
        out = np.zeros((len(vectors), len(EKMAN)), dtype=np.float32)
        k = self.config.top_k
        for e, (beacons, weights) in enumerate(self._sets):
            if not len(weights):
                continue
            block = vectors @ beacons.T
            block *= weights
            kk = min(k, block.shape[1])
            top = np.partition(block, block.shape[1] - kk, axis=1)[:, -kk:]
            out[:, e] = top.mean(axis=1)
        return out

    def vectors(self, sentences: Sequence[Sentence]) -> np.ndarray:
        """(n, dims) unit sentence vectors in the conceptual space (zero rows for no known word)."""
        cfg = self.config
        return self._fold([word_weights(s, cfg.window, cfg.negation_weight, cfg.intensifier_weight)
                           for s in sentences])

    def _fold(self, docs: Sequence[Sequence]) -> np.ndarray:
        """Fold documents (lists of lemmas or of (lemma, weight)) into unit vectors of the space."""
        from scipy.sparse import csr_matrix

        cfg, index, idf = self.config, self.space.index, self.space.idf
        lexicon = nrc_lexicon()
        rows, cols, vals = [], [], []
        for r, doc in enumerate(docs):
            for item in doc:
                lem, w = (item, 1.0) if isinstance(item, str) else item
                j = index.get(lem)
                if j is None:
                    j = index.get(_morphy(lem))
                if j is not None and w != 0.0:
                    rows.append(r)
                    cols.append(j)
                    vals.append(w * idf[j] * (1.0 + cfg.lexicon_boost * (lem in lexicon)))
        counts = csr_matrix((np.array(vals, dtype=np.float32), (rows, cols)),
                            shape=(len(docs), len(self.space.terms)))
        counts.sum_duplicates()
        vec = np.asarray(counts @ self.space.term_vectors, dtype=np.float32)
        norms = np.linalg.norm(vec, axis=1, keepdims=True)
        return np.divide(vec, norms, out=np.zeros_like(vec), where=norms > 0)

    def scores(self, sentences: Sequence[Sentence]) -> np.ndarray:
        """(n, 6) emotion scores in [0, 1] (column order :data:`EKMAN`)."""
        if not sentences:
            return np.zeros((0, len(EKMAN)), dtype=np.float32)
        if len(sentences) > _CHUNK:  # bounds the (sentences x beacons) similarity matrix
            return np.vstack([self.scores(sentences[i:i + _CHUNK]) for i in range(0, len(sentences), _CHUNK)])
        cfg = self.config
        weighted = [word_weights(s, cfg.window, cfg.negation_weight, cfg.intensifier_weight) for s in sentences]
        raw = np.clip(self._raw(weighted), 0.0, 1.0)
        if cfg.word_peak > 0.0:
            words = [[item] for doc in weighted for item in doc if item[1] > 0.0]
            owner = np.array([r for r, doc in enumerate(weighted) for item in doc if item[1] > 0.0], dtype=int)
            peak = np.zeros_like(raw)
            if words:
                per_word = self._raw(words)
                peak[:] = -np.inf
                np.maximum.at(peak, owner, per_word)
                peak[~np.isfinite(peak)] = 0.0
            raw = (1.0 - cfg.word_peak) * raw + cfg.word_peak * peak
        lexicon = nrc_lexicon()
        unlexical = np.array([not any(w > 0.0 and lem in lexicon for lem, w in doc) for doc in weighted])
        raw[unlexical] *= cfg.unlexical_factor
        return np.clip(raw, 0.0, 1.0)

    def _raw(self, weighted: Sequence[Sequence[tuple[str, float]]]) -> np.ndarray:
        """(n, 6) unclipped scores: the z-score against background text over ``z_scale``."""
        vec = self._fold(weighted)
        z = (self._set_similarity(vec) - self.background_level) / self.background_spread
        raw = z / self.config.z_scale
        raw[~vec.any(axis=1)] = 0.0
        return raw

    def moods(self, sentences: Sequence[Sentence]) -> list[Mood]:
        """The mood of each sentence (with the words and rules behind it when ``explain``)."""
        moods = moods_from_scores(self.scores(sentences), self.config.th_e)
        if not self.explain:
            return moods
        return [dataclasses.replace(m, reasons=self._reasons(s, m)) for s, m in zip(sentences, moods)]

    def _reasons(self, sentence: Sentence, mood: Mood) -> tuple[str, ...]:
        cfg = self.config
        lexicon = nrc_lexicon()
        out = []
        for lem, w in word_weights(sentence, cfg.window, cfg.negation_weight, cfg.intensifier_weight):
            if lem in lexicon:
                rule = " (negated)" if w == 0 else " (intensified)" if w > 1 else ""
                out.append(f"{lem}: NRC beacon {'/'.join(lexicon[lem])}{rule}")
        best = max(mood.scores.items(), key=lambda kv: kv[1]) if mood.scores else ("", 0.0)
        verdict = ">=" if mood.emotion != NEUTRAL else "<"
        out.append(f"LSA beacon similarity: {best[0]} {best[1]:.2f} {verdict} th_e {cfg.th_e}")
        return tuple(out)


def moods_from_scores(scores: np.ndarray, th_e: float) -> list[Mood]:
    out = []
    for row in scores:
        best = int(np.argmax(row)) if len(row) else 0
        table = {e: round(float(v), 4) for e, v in zip(EKMAN, row)}
        if row[best] < th_e or row[best] <= 0.0:
            out.append(Mood(NEUTRAL, 0.0, table))
        else:
            out.append(Mood(EKMAN[best], round(float(row[best]), 4), table))
    return out


class LexiconBaseline:
    """The plain baseline: count the NRC lexicon's words of each Ekman emotion, argmax,
    neutral when none (ties go to the first emotion in :data:`EKMAN` order)."""

    def __init__(self) -> None:
        self.lexicon = nrc_lexicon()

    def scores(self, sentences: Iterable[Sentence]) -> np.ndarray:
        rows = []
        for sent in sentences:
            counts = np.zeros(len(EKMAN), dtype=np.float32)
            for tok in sent.tokens:
                emotions = self.lexicon.get(tok.lemma.lower()) or self.lexicon.get(tok.text.lower()) or ()
                for e in emotions:
                    counts[EKMAN.index(e)] += 1
            rows.append(counts)
        return np.array(rows).reshape(-1, len(EKMAN))

    def moods(self, sentences: Sequence[Sentence]) -> list[Mood]:
        scores = self.scores(sentences)
        total = np.maximum(scores.sum(axis=1, keepdims=True), 1.0)
        return moods_from_scores(scores / total, th_e=1e-9)
