"""The default mood detector: a linear model over lexicon, valence and word features,
trained on sentences other people labelled.

What a sentence is turned into (:func:`featurize`), all from the dependency parse:

* the NRC emotion lexicon's words (nrclex), looked up as written, by lemma and by WordNet base
  form, each counted for its emotions with a weight: 1 shared among the word's emotions (a word
  of one emotion counts more than a word of four), times 1.5 under an intensifier ("very sad"),
  times 0.5 under a hedge ("a bit sad"); a word in the scope of a negation ("not afraid": the
  negator's head and what depends on it after the negator, not across a conjunction) counts
  for a separate negated feature instead;
* VADER's valence of the whole sentence (positive, negative, compound), which already weighs
  boosters, "but" and negation, and decides much of emotional against neutral;
* the words themselves (lemmas, ``NOT_`` before a negated one) and a few marks ("!", "?",
  first person, a quotation);
* a dialogue tag's speech verb ("'Go!' she cried") is a way of saying, not an emotion.

A multinomial logistic regression over seven classes (six Ekman emotions and neutral) turns the
features into probabilities; it is trained by ``scripts/train_mood.py`` from the training file
shipped in ``narrob_agent/narrate/data/`` and saved as an ``.npz`` (no pickle). The neutral
decision is calibrated, not a fixed score threshold: neutral wins when its probability times a
factor chosen by cross-validation (``neutral_bias``) beats every emotion's. The mood's weight is
the probability of the label chosen, a confidence in [0, 1].
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.doc import EKMAN, NEUTRAL, Mood, Sentence

__all__ = ["CLASSES", "MoodDetector", "MoodModel", "default_model_path", "featurize", "fit_mood_model"]

CLASSES = (*EKMAN, NEUTRAL)
#: Bump when :func:`featurize` changes: a model file of another version is refused.
FEATURE_VERSION = 1

NEGATORS = frozenset({"not", "n't", "never", "no", "nobody", "nothing", "neither", "nor", "without", "none",
                      "hardly", "barely", "cannot", "nowhere"})
INTENSIFIERS = frozenset({"very", "so", "too", "extremely", "terribly", "really", "utterly", "truly", "deeply",
                          "completely", "totally", "absolutely", "incredibly", "awfully", "bitterly", "most",
                          "such", "super", "highly", "entirely", "dreadfully", "exceedingly", "thoroughly"})
HEDGES = frozenset({"slightly", "somewhat", "bit", "little", "rather", "fairly", "kinda", "sorta", "mildly",
                    "almost", "barely", "perhaps", "maybe"})
#: Verbs that introduce speech: in a dialogue tag they say how words were said, not the mood
#: ("'Come here!' she cried" is not sad).
NEUTRAL_SPEECH_VERBS = frozenset({"say", "cry", "reply", "ask", "answer", "call", "shout", "exclaim", "whisper",
                          "continue", "add", "tell", "murmur", "mutter", "answer", "repeat", "declare"})
LEXICON_SCALE = 2.0
WORD_SCALE = 2.0
_QUOTES = "\"'\u201c\u201d\u2018\u2019\u00ab\u00bb"
_FIRST_PERSON = frozenset({"i", "me", "my", "mine", "myself", "we", "us", "our"})
_SKIP_POS = frozenset({"PUNCT", "SPACE", "SYM", "NUM", "X"})
_STOP = frozenset("""a an the and or of at by for with to from in on be is are was were been am 's
do does did have has had it its this that these those he she they him her them his their you your
as if then than there here which who whom what when where while""".split())
_BREAK_DEPS = frozenset({"conj", "cc", "parataxis", "punct", "advcl", "mark"})


# --------------------------------------------------------------------------- lexicons
@functools.lru_cache(maxsize=1)
def _nrc() -> dict[str, tuple[str, ...]]:
    from narrob_agent.narrate.emotion import nrc_lexicon

    return nrc_lexicon()


@functools.lru_cache(maxsize=1)
def _vader():
    try:
        from vaderSentiment.vaderSentiment import SentimentIntensityAnalyzer
    except ImportError as exc:
        raise NarrobError("vaderSentiment is not installed: pip install vadersentiment") from exc
    return SentimentIntensityAnalyzer()


@functools.lru_cache(maxsize=65536)
def lexicon_entry(word: str, lemma: str) -> tuple[str, tuple[str, ...]]:
    """(the form found, its Ekman emotions) for a word of the NRC lexicon, else ("", ())."""
    from narrob_agent.narrate.emotion import _morphy

    lex = _nrc()
    for form in (word, lemma):
        if form in lex:
            return form, lex[form]
    for form in (word, lemma):
        base = _morphy(form)
        if base in lex:
            return base, lex[base]
    return "", ()


#: WordNet synsets whose hyponyms are an emotion's feelings (WordNet-Affect's idea, from WordNet itself).
_WN_ROOTS = {
    "anger": ("anger.n.01", "hate.n.01", "annoyance.n.02", "resentment.n.01"),
    "disgust": ("disgust.n.01", "repugnance.n.01", "nausea.n.02"),
    "fear": ("fear.n.01", "fear.n.03", "anxiety.n.02", "horror.n.01", "alarm.n.01"),
    "joy": ("joy.n.01", "happiness.n.01", "love.n.01", "gladness.n.01", "contentment.n.01", "pride.n.01",
            "gratitude.n.01", "amusement.n.01", "delight.n.01", "cheerfulness.n.01"),
    "sadness": ("sadness.n.01", "sorrow.n.01", "sorrow.n.02", "unhappiness.n.01", "grief.n.01", "misery.n.02"),
    "surprise": ("astonishment.n.01", "surprise.n.01", "wonder.n.01"),
}


@functools.lru_cache(maxsize=1)
def _wn_roots() -> dict[str, str]:
    from narrob_agent.wordnet import wordnet

    wn = wordnet()
    out = {}
    for emotion, names in _WN_ROOTS.items():
        for name in names:
            try:
                out[wn.synset(name).name()] = emotion
            except Exception:  # noqa: BLE001 - a name another WordNet version lacks
                continue
    return out


def wordnet_table_path() -> Path:
    return Path(__file__).parent / "data" / "wordnet-emotions.tsv"


def build_wordnet_table() -> dict[str, tuple[str, ...]]:
    """Every word :func:`wordnet_emotions` gives an emotion among the candidates: the words of
    the emotions' WordNet feelings, their derivations and attributes, and the words of VADER's
    and NRC's lexicons (slow: a few minutes of WordNet)."""
    from narrob_agent.wordnet import wordnet

    wn = wordnet()
    candidates: set[str] = set()
    frontier = [wn.synset(name) for name in _wn_roots()]
    seen = set(frontier)
    for _depth in range(6):
        nxt: list = []
        for syn in frontier:
            for lemma in syn.lemmas():
                candidates.add(lemma.name())
                candidates.update(d.name() for d in lemma.derivationally_related_forms())
            for adj in syn.attributes():
                candidates.update(lemma.name() for lemma in adj.lemmas())
            nxt.extend(h for h in syn.hyponyms() if h not in seen)
        seen.update(nxt)
        frontier = nxt
    # Plus every word of the two lexicons: derivations reach feelings the walk above misses
    # ("annoyed" -> annoy -> annoyance).
    candidates.update(_vader().lexicon)
    candidates.update(_nrc())
    table = {}
    for word in sorted(candidates):
        if "_" in word or not word.isalpha() or len(word) < 3:
            continue
        emotions = wordnet_emotions(word.lower())
        if emotions:
            table[word.lower()] = emotions
    return table


def write_wordnet_table(path: Path | None = None) -> Path:
    from narrob_agent.fileio import atomic_write_text

    path = path or wordnet_table_path()
    table = build_wordnet_table()
    atomic_write_text(path, "".join(f"{w}\t{','.join(e)}\n" for w, e in sorted(table.items())))
    _wordnet_table.cache_clear()
    return path


@functools.lru_cache(maxsize=1)
def _wordnet_table() -> dict[str, tuple[str, ...]]:
    path = wordnet_table_path()
    if not path.is_file():
        raise NarrobError(f"{path}: the WordNet emotion table is missing; build it with scripts/train_mood.py")
    table = {}
    for line in path.read_text("utf-8").splitlines():
        word, _tab, emotions = line.partition("\t")
        table[word] = tuple(emotions.split(","))
    return table


@functools.lru_cache(maxsize=65536)
def wordnet_entry(word: str, lemma: str) -> tuple[str, ...]:
    """The emotions of a word in the shipped WordNet table (as written, by lemma, by base form)."""
    from narrob_agent.narrate.emotion import _morphy

    table = _wordnet_table()
    for form in (lemma, word):
        if form in table:
            return table[form]
    for form in (lemma, word):
        base = _morphy(form)
        if base in table:
            return table[base]
    return ()


@functools.lru_cache(maxsize=65536)
def wordnet_emotions(lemma: str) -> tuple[str, ...]:
    """Ekman emotions whose WordNet feelings a word's first senses name or derive from
    ("terrified" -> terrify -> terror -> fear; "sad" -> sadness). Slow (NLTK's WordNet reader):
    annotation reads the table :func:`build_wordnet_table` made of it, :func:`wordnet_entry`."""
    from narrob_agent.wordnet import wordnet

    wn = wordnet()
    roots = _wn_roots()
    nouns = []
    try:
        synsets = wn.synsets(lemma)[:4]
    except Exception:  # noqa: BLE001 - odd characters
        return ()
    for syn in synsets:
        if syn.pos() == "n":
            nouns.append(syn)
            continue
        related = list(syn.attributes())
        for lem in syn.lemmas():
            for d in [*lem.derivationally_related_forms(), *lem.pertainyms()]:
                related.append(d.synset())
        for r in related:
            if r.pos() == "n":
                nouns.append(r)
            else:
                nouns.extend(d.synset() for lem in r.lemmas() for d in lem.derivationally_related_forms()
                             if d.synset().pos() == "n")
    found: list[str] = []
    for syn in nouns:
        seen = {syn}
        frontier = [syn]
        for _depth in range(5):
            nxt: list = []
            for s in frontier:
                e = roots.get(s.name())
                if e and e not in found:
                    found.append(e)
                nxt.extend(h for h in s.hypernyms() if h not in seen)
            seen.update(nxt)
            frontier = nxt
    return tuple(found)


# --------------------------------------------------------------------------- features
@dataclass(frozen=True, slots=True)
class Cue:
    """A lexicon word of a sentence and what the rules made of it (for --explain)."""

    index: int
    word: str
    emotions: tuple[str, ...]
    weight: float
    negated: bool
    rule: str  # "", "intensified", "hedged", "negated", "speech verb of a dialogue tag"
    source: str = "NRC"  # or "WordNet"


def _negated(sentence: Sentence, kids: list[list[int]]) -> set[int]:
    """Token indices in the scope of a negation: the negator's head and its dependents after
    the negator, without crossing into a conjoined or subordinate clause."""
    toks = sentence.tokens
    out: set[int] = set()
    for t in toks:
        if t.lemma.lower() not in NEGATORS and t.text.lower() not in NEGATORS:
            continue
        head = t.head if 0 <= t.head < len(toks) else t.i
        if t.dep == "det":  # "no joy": the noun itself
            out.add(head)
            continue
        stack = [head]
        while stack:
            k = stack.pop()
            if k > t.i:
                out.add(k)
            for c in kids[k]:
                if toks[c].dep not in _BREAK_DEPS:
                    stack.append(c)
    return out


def _dialogue_tag_verbs(sentence: Sentence) -> set[int]:
    """Speech verbs of a sentence that holds a quotation ("'Run!' she cried")."""
    if not any(q in sentence.text for q in _QUOTES):
        return set()
    return {t.i for t in sentence.tokens if t.pos == "VERB" and t.lemma.lower() in NEUTRAL_SPEECH_VERBS}


def _modifiers(sentence: Sentence, kids: list[list[int]], k: int) -> str:
    """"intensified" / "hedged" / "" for token k: an intensifier or hedge among the two words
    before it or among its dependents ("very sad", "so terribly afraid", "a bit sad")."""
    toks = sentence.tokens
    near = [toks[j].text.lower() for j in range(max(0, k - 2), k)] + [toks[c].text.lower() for c in kids[k]]
    if any(w in INTENSIFIERS for w in near):
        return "intensified"
    if any(w in HEDGES for w in near):
        return "hedged"
    return ""


def featurize(sentence: Sentence) -> tuple[dict[str, float], list[Cue]]:
    """The sentence's features (name -> value) and its lexicon cues (see the module docstring)."""
    toks = sentence.tokens
    kids = sentence.children()
    negated = _negated(sentence, kids)
    tags = _dialogue_tag_verbs(sentence)
    feats: dict[str, float] = {}
    cues: list[Cue] = []
    nrc = np.zeros(len(EKMAN))
    nrc_neg = np.zeros(len(EKMAN))
    # A noun of the lexicon ("fire", "king") is weaker evidence than an adjective or a verb
    # ("afraid", "wept"): counted apart, so the model weighs the two by itself.
    nrc_noun = np.zeros(len(EKMAN))
    for t in toks:
        word = t.text.lower()
        lemma = t.lemma.lower()
        if t.pos in _SKIP_POS:
            if "!" in t.text:
                feats["mark=!"] = 1.0
            elif "?" in t.text:
                feats["mark=?"] = 1.0
            continue
        if word in _FIRST_PERSON:
            feats["mark=first-person"] = 1.0
        if t.pos == "PROPN":
            lemma = "<name>"
        if lemma not in _STOP and lemma not in NEGATORS:
            key = ("w=NOT_" if t.i in negated else "w=") + lemma
            feats[key] = 1.0
        if t.pos in ("NOUN", "VERB", "ADJ", "ADV") and lemma not in _STOP:
            for e in wordnet_entry(word, lemma):
                key = ("wn=NOT_" if t.i in negated else "wn=") + e
                feats[key] = feats.get(key, 0.0) + 1.0
                cues.append(Cue(t.i, t.text, (e,), 1.0, t.i in negated, "negated" if t.i in negated else "", "WordNet"))
        form, emotions = lexicon_entry(word, lemma)
        if not emotions:
            continue
        rule = ""
        w = 1.0 / len(emotions)
        if t.i in tags:
            cues.append(Cue(t.i, t.text, emotions, 0.0, False, "speech verb of a dialogue tag"))
            continue
        mod = _modifiers(sentence, kids, t.i)
        if mod == "intensified":
            w *= 1.5
            rule = mod
        elif mod == "hedged":
            w *= 0.5
            rule = mod
        is_neg = t.i in negated
        target = nrc_neg if is_neg else nrc_noun if t.pos == "NOUN" else nrc
        for e in emotions:
            target[EKMAN.index(e)] += w
        cues.append(Cue(t.i, t.text, emotions, w, is_neg, "negated" if is_neg else rule))
    # The words' share is spread over the sentence (a long tale sentence of plot words is not
    # more emotional than a short one), the lexicons' features count double: both chosen by
    # cross-validation on the development data (docs/annotation.md).
    words = [f for f in feats if f.startswith("w=")]
    if words:
        share = WORD_SCALE / math.sqrt(len(words))
        for f in words:
            feats[f] = share
    for f in [f for f in feats if f.startswith("wn=")]:
        feats[f] = LEXICON_SCALE * math.log1p(feats[f])
    for k, e in enumerate(EKMAN):
        if nrc[k]:
            feats[f"nrc={e}"] = LEXICON_SCALE * math.log1p(nrc[k])
        if nrc_neg[k]:
            feats[f"nrc=NOT_{e}"] = LEXICON_SCALE * math.log1p(nrc_neg[k])
        if nrc_noun[k]:
            feats[f"nrc=noun_{e}"] = LEXICON_SCALE * math.log1p(nrc_noun[k])
    if nrc.sum() + nrc_noun.sum() == 0:
        feats["nrc=none"] = 1.0
    v = _vader().polarity_scores(sentence.text)
    feats["vader=pos"] = LEXICON_SCALE * v["pos"]
    feats["vader=neg"] = LEXICON_SCALE * v["neg"]
    feats["vader=compound+"] = LEXICON_SCALE * max(v["compound"], 0.0)
    feats["vader=compound-"] = LEXICON_SCALE * max(-v["compound"], 0.0)
    feats["vader=flat"] = LEXICON_SCALE * (1.0 if abs(v["compound"]) < 0.05 else 0.0)
    if any(q in sentence.text for q in _QUOTES):
        feats["mark=quote"] = 1.0
    return feats, cues


# --------------------------------------------------------------------------- the model
def default_model_path() -> Path:
    return Path(__file__).parent / "data" / "mood-model.npz"


@dataclass(frozen=True)
class MoodModel:
    """A trained linear mood model: feature names, weights (features x classes), intercepts,
    the class order and the calibrated neutral factor."""

    features: tuple[str, ...]
    coef: np.ndarray  # float32 (n_features, n_classes)
    intercept: np.ndarray  # float32 (n_classes,)
    classes: tuple[str, ...]
    neutral_bias: float = 1.0
    info: str = ""

    @functools.cached_property
    def index(self) -> dict[str, int]:
        return {f: i for i, f in enumerate(self.features)}

    def save(self, path: Path) -> None:
        from narrob_agent.fileio import atomic_open

        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_open(path, "wb", encoding=None) as handle:
            np.savez_compressed(handle, features=np.array(self.features), coef=self.coef.astype(np.float32),
                                intercept=self.intercept.astype(np.float32), classes=np.array(self.classes),
                                neutral_bias=np.array(self.neutral_bias), info=np.array(self.info),
                                version=np.array(FEATURE_VERSION))

    @classmethod
    def load(cls, path: Path) -> MoodModel:
        try:
            with np.load(path, allow_pickle=False) as z:
                version = int(z["version"])
                if version != FEATURE_VERSION:
                    raise NarrobError(f"{path}: a mood model of feature version {version}, this code reads "
                                      f"{FEATURE_VERSION}; rebuild it with scripts/train_mood.py")
                return cls(tuple(z["features"].tolist()), z["coef"].astype(np.float32),
                           z["intercept"].astype(np.float32), tuple(z["classes"].tolist()),
                           float(z["neutral_bias"]), str(z["info"]))
        except (OSError, ValueError, KeyError) as exc:
            raise NarrobError(f"{path}: not a mood model ({exc}); rebuild it with scripts/train_mood.py") from None

    def logits(self, rows: Sequence[dict[str, float]]) -> np.ndarray:
        out = np.tile(self.intercept, (len(rows), 1)).astype(np.float64)
        index, coef = self.index, self.coef
        for r, feats in enumerate(rows):
            cols = [index[f] for f in feats if f in index]
            if cols:
                vals = np.array([feats[f] for f in feats if f in index])
                out[r] += vals @ coef[cols]
        return out

    def probabilities(self, rows: Sequence[dict[str, float]]) -> np.ndarray:
        z = self.logits(rows)
        z -= z.max(axis=1, keepdims=True)
        p = np.exp(z)
        return p / p.sum(axis=1, keepdims=True)


@functools.lru_cache(maxsize=4)
def _load_model(path: str) -> MoodModel:
    p = Path(path)
    if not p.is_file():
        raise NarrobError(f"{p}: the mood model is missing; build it with scripts/train_mood.py")
    return MoodModel.load(p)


def decide(probs: np.ndarray, classes: Sequence[str], neutral_bias: float) -> tuple[int, float]:
    """The chosen class index and its confidence: neutral when its probability times
    ``neutral_bias`` beats every emotion's; the confidence is the chosen class's probability."""
    n = list(classes).index(NEUTRAL) if NEUTRAL in classes else -1
    adjusted = probs.copy()
    if n >= 0:
        adjusted[n] *= neutral_bias
    best = int(np.argmax(adjusted))
    return best, float(probs[best])


class MoodDetector:
    """The default mood detector (see the module docstring); ``moods(sentences)`` like the
    paper's :class:`~narrob_agent.narrate.emotion.EmotionDetector`."""

    def __init__(self, model: MoodModel | None = None, *, explain: bool = False,
                 model_path: Path | None = None) -> None:
        self.model = model or _load_model(str(model_path or default_model_path()))
        self.explain = explain

    def probabilities(self, sentences: Sequence[Sentence]) -> np.ndarray:
        """(n, 7) probabilities in :data:`CLASSES` order."""
        rows = [featurize(s)[0] for s in sentences]
        return self._reorder(self.model.probabilities(rows))

    def _reorder(self, p: np.ndarray) -> np.ndarray:
        order = [self.model.classes.index(c) for c in CLASSES]
        return p[:, order]

    def moods(self, sentences: Sequence[Sentence]) -> list[Mood]:
        out = []
        for sentence in sentences:
            feats, cues = featurize(sentence)
            p = self._reorder(self.model.probabilities([feats]))[0]
            best, conf = decide(p, CLASSES, self.model.neutral_bias)
            scores = {e: round(float(p[k]), 4) for k, e in enumerate(EKMAN)}
            reasons = self._reasons(feats, cues, CLASSES[best]) if self.explain else ()
            out.append(Mood(CLASSES[best], round(conf, 4), scores, reasons))
        return out

    def _reasons(self, feats: dict[str, float], cues: list[Cue], label: str) -> tuple[str, ...]:
        """What decided ``label``: the lexicon cues and their rules, then the features that
        pushed most towards the label (weight times value, against the mean of the classes)."""
        out = []
        for c in cues:
            what = "/".join(c.emotions)
            out.append(f"{c.word}: {c.source} {what}" + (f" ({c.rule})" if c.rule else ""))
        m = self.model
        k = m.classes.index(label)
        contrib = []
        for f, v in feats.items():
            i = m.index.get(f)
            if i is None or not v:
                continue
            row = m.coef[i]
            contrib.append((float(v * (row[k] - row.mean())), f))
        contrib.sort(reverse=True)
        top = [f"{f} {c:+.2f}" for c, f in contrib[:4] if c > 0]
        if top:
            out.append(f"towards {label}: " + ", ".join(top))
        return tuple(out)


# --------------------------------------------------------------------------- training
def fit_mood_model(feature_rows: Sequence[dict[str, float]], labels: Sequence[str], *, c: float = 1.0,
                   min_count: int = 2, neutral_bias: float = 1.0, sample_weight: Iterable[float] | None = None,
                   info: str = "") -> MoodModel:
    """Train the linear model (scikit-learn's multinomial logistic regression, balanced class
    weights) on featurised sentences; features seen fewer than ``min_count`` times are dropped."""
    from collections import Counter

    from sklearn.feature_extraction import DictVectorizer
    from sklearn.linear_model import LogisticRegression

    counts = Counter(f for row in feature_rows for f in row)
    keep = [{f: v for f, v in row.items() if counts[f] >= min_count} for row in feature_rows]
    vec = DictVectorizer(dtype=np.float64)
    X = vec.fit_transform(keep)
    y = np.array(labels)
    weights = None if sample_weight is None else np.asarray(list(sample_weight), dtype=float)
    clf = LogisticRegression(C=c, class_weight="balanced", max_iter=3000)
    clf.fit(X, y, sample_weight=weights)
    return MoodModel(tuple(vec.get_feature_names_out()), clf.coef_.T.astype(np.float32),
                     clf.intercept_.astype(np.float32), tuple(clf.classes_.tolist()), neutral_bias, info)


