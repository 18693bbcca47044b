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
import re
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.doc import GestureTag, Sentence, SentenceAnnotation, Token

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
            a direct is-a neighbour (weep -> sob's parent), 1.0 the same sense (a synonym); the
            paper gives no number. 1.0 was chosen by leave-one-tale-out over the 12 labelled
            tales (benchmarks/eval_performance.py --loto): at 0.5 the stage performed one
            gesture there, and it was wrong ("peeped back at the house" -> Look).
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
        attending_kinds: let a verb whose most frequent sense is a kind of (an is-a
            descendant of) a label's sense of active attending trigger that label, whatever
            ``t_sim``: "ogled", "glared", "peeped" are ways of looking. Active attending is a
            perception sense whose WordNet frames are all intransitive ("Somebody ----s PP":
            look, listen, gaze), not one of experiencing ("Somebody ----s something": see).
        spoken_refusals: give the label "no" (a head shake) to a refusal or objection said in
            a quotation: the speaker's own will negated ("I will not open the door", "we
            should not like that"); a question ("will you not come?"), a fact ("I cannot get
            up") or "never" is none.
        guided_senses: a verb with the sense of a motion label among its senses (not only its
            most frequent one) fires that label when its frame is that sense's: a person led
            somewhere ("conducted her to the seat", "took her into her chamber", "she was
            conducted to the Prince": lead.v.01 "Somebody ----s somebody PP").
        context: drop a match that the sentence around it contradicts (see
            :meth:`GestureMatcher.veto`: negation, ceasing, a simile, a word used in another
            sense, a command word that is not a command).
    """

    t_sim: float = 1.0
    similarity_only_without_direct: bool = True
    phrase_senses: bool = False
    general_verbs: bool = False
    max_tags: int = 8
    context: bool = True
    attending_kinds: bool = True
    spoken_refusals: bool = True
    guided_senses: bool = True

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
        # Multi-word labels by their first word, for a match through the dependency tree
        # ("raised his right hand" for "raise hand").
        self.heads: dict[str, list[LabelEntry]] = {}
        for entry in self.entries:
            if len(entry.words) > 1:
                self.heads.setdefault(entry.words[0], []).append(entry)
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
        if self.config.context:
            sentence = repair_tags(sentence)
        tokens = sentence.tokens
        if not tokens or not self.lexicon.entries:
            return []
        rank = bfs_order(sentence)
        found: list[tuple[int, GestureTag]] = []
        covered: set[int] = set()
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
                phrase = self._dependency_phrase(sentence, i, lemmas)
                if phrase is None:
                    i += 1
                    continue
                hit = (1, phrase, (lemmas[i],))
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
        if self.config.context and self.config.spoken_refusals:
            found += [(rank[tag.trigger_index], tag) for tag in self._spoken_refusals(sentence, found)]
        if self.config.context and self.config.guided_senses:
            found += [(rank[tag.trigger_index], tag) for tag in self._guided(sentence, found, covered)]
        if self.config.context:
            found = [(r, tag) for r, tag in found if not self.veto(sentence, tag)]
        senses = self.lexicon.senses if self.config.phrase_senses else self.lexicon.word_senses
        if senses and not (found and self.config.similarity_only_without_direct):
            for tok in tokens:
                if tok.pos != "VERB" or tok.i in covered:
                    continue
                score, similar, sense = self._best_for_verb(tok.lemma.lower(), senses)
                if similar is not None and score >= self.config.t_sim:
                    reason = (f"verb '{tok.text}' (lemma {tok.lemma.lower()}, first sense {sense}) is "
                              f"{score:.2f}-similar to {similar.synset} of label '{similar.text}' "
                              f"(T_sim {self.config.t_sim:.2f})")
                    tag = GestureTag(similar.gesture, tok.i, tok.text, round(score, 4), reason,
                                     method="similarity", label=similar.text, span_end=tok.i + 1)
                    if not (self.config.context and self.veto(sentence, tag)):
                        found.append((rank[tok.i], tag))
        found.sort(key=lambda item: (item[0], -item[1].score, item[1].trigger_index))
        tags = []
        for priority, (_rank, tag) in enumerate(found[: self.config.max_tags]):
            tags.append(GestureTag(tag.gesture, tag.trigger_index, tag.trigger_text, tag.score,
                                   tag.reason, priority, tag.method, tag.label, tag.span_end))
        return tags

    def _spoken_refusals(self, sentence: Sentence, found: list[tuple[int, GestureTag]]) -> list[GestureTag]:
        """Head-shake tags on the negations of refusals said in quotations (see
        ``GestureConfig.spoken_refusals``), at most one per sentence, none when a "no" matched."""
        entry = next((e for e in self.lexicon.phrases.get(("no",), ()) if e.gesture), None)
        if entry is None or any(tag.gesture == entry.gesture for _r, tag in found):
            return []
        tokens = sentence.tokens
        kids = sentence.children()
        for k, tok in enumerate(tokens):
            if tok.lemma.lower() not in ("not", "n't") or tok.dep not in ("neg", "advmod"):
                continue
            h = tok.head
            if not 0 <= h < len(tokens) or tokens[h].pos not in ("VERB", "AUX") or not _quoted(sentence, h):
                continue
            if tokens[h].dep not in _CLAUSE_DEPS or _quoted_question(tokens, h):
                continue
            own = any(tokens[c].dep.startswith("nsubj") and tokens[c].text.lower() in ("i", "we") for c in kids[h])
            will = any(tokens[c].dep == "aux" and tokens[c].text.lower() in _WILL for c in kids[h])
            if own and will:
                reason = f"a refusal said: '{tokens[h].text} {tok.text}' in a quotation"
                return [GestureTag(entry.gesture, k, tok.text, 1.0, reason, method="label", label=entry.text,
                                   span_end=k + 1)]
        return []

    def _guided(self, sentence: Sentence, found: list[tuple[int, GestureTag]], covered: set[int]) -> list[GestureTag]:
        """Tags of ``GestureConfig.guided_senses``: a person taken to a place."""
        tokens = sentence.tokens
        kids = sentence.children()
        labels = {name: e for name, e in self.lexicon.word_senses.items()
                  if self.scorer.wn.synset(name).lexname() == "verb.motion"
                  and any(f.endswith("somebody") for lemma in self.scorer.wn.synset(name).lemmas()
                          for f in lemma.frame_strings())}
        if not labels:
            return []
        out = []
        for tok in tokens:
            if tok.pos != "VERB" or tok.i in covered or any(t.trigger_index == tok.i for _r, t in found):
                continue
            senses = {s.name() for s in self.scorer.wn.synsets(tok.lemma.lower(), "v")}
            entry = next((e for name, e in labels.items() if name in senses), None)
            if entry is None or any(t.gesture == entry.gesture for _r, t in found):
                continue
            passive = any(tokens[c].dep in ("nsubjpass", "nsubj:pass") for c in kids[tok.i])
            person = [c for c in kids[tok.i] if tokens[c].dep in (("nsubjpass", "nsubj:pass") if passive
                                                                     else ("obj", "dobj"))]
            if not any(self._person(tokens[c]) for c in person):
                continue
            if not any(tokens[c].dep == "prep" and tokens[c].lemma.lower() in ("to", "into") for c in kids[tok.i]):
                continue
            reason = f"'{tok.text}' takes a person to a place: a sense of label '{entry.text}' ({entry.synset})"
            out.append(GestureTag(entry.gesture, tok.i, tok.text, 1.0, reason, method="similarity", label=entry.text,
                                  span_end=tok.i + 1))
            break
        return out

    @staticmethod
    def _person(tok: Token) -> bool:
        if tok.pos == "PRON":
            return tok.lemma.lower() not in ("it", "this", "that", "which", "what")
        if tok.pos == "PROPN":
            return True
        return tok.pos == "NOUN" and _noun_lexname(tok.lemma.lower()) == "noun.person"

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
                if self.config.attending_kinds and self.scorer.is_ancestor(name, sense) and self._attending(name):
                    score = 1.0  # a kind of looking or listening
                if score > best[0]:
                    best = (score, entry, sense)
        self._verb_cache[key] = best
        return best


    @functools.lru_cache(maxsize=256)  # noqa: B019 - one matcher per lexicon, few senses
    def _attending(self, name: str) -> bool:
        """Whether verb sense ``name`` is active attending (see ``attending_kinds``)."""
        syn = self.scorer.wn.synset(name)
        frames = [f for lemma in syn.lemmas() for f in lemma.frame_strings()]
        return (syn.lexname() == "verb.perception" and bool(frames)
                and not any(f.endswith(("something", "somebody")) for f in frames))

    # -- context ----------------------------------------------------------------------

    def _dependency_phrase(self, sentence: Sentence, i: int, lemmas: list[str]) -> list[LabelEntry] | None:
        """Multi-word labels whose first word is verb ``i`` and whose other words are its
        dependents or theirs, in any order ("raised his right hand", "shook her head")."""
        tok = sentence.tokens[i]
        entries = self.lexicon.heads.get(lemmas[i])
        if not entries or tok.pos != "VERB":
            return None
        kids = sentence.children()
        near = {lemmas[k] for k in kids[i]} | {lemmas[g] for k in kids[i] for g in kids[k]}
        hits = [e for e in entries if len(e.words) <= 3 and not set(e.words) & _NEGATIONS
                and all(w in near for w in e.words[1:])]
        # A label of not doing ("know not") matches its verb negated ("did not know what to do"),
        # but not when the verb has someone or something as its object ("did not know him").
        negated = any(sentence.tokens[k].dep == "neg" or lemmas[k] in ("not", "n't", "never") for k in kids[i])
        # A finite clause is ignorance of a fact ("did not know what a wicked creature he was"),
        # not being at a loss; "what to do", "how to get out" and a bare "I don't know" are.
        toks = sentence.tokens
        finite = any(toks[k].dep in ("ccomp", "xcomp") and not any(toks[g].dep == "aux" and lemmas[g] == "to"
                                                                   for g in kids[k]) for k in kids[i])
        if negated and not finite and not any(toks[k].dep in ("obj", "dobj") for k in kids[i]):
            hits += [e for e in entries if len(e.words) == 2 and set(e.words[1:]) <= _NEGATIONS]
        return hits or None

    def veto(self, sentence: Sentence, tag: GestureTag) -> str:
        """Why the sentence around ``tag`` contradicts it ("" when it does not).

        Kinds of contradiction, each a property of the sentence, not of a word list:
        the trigger is negated or its clause is ("did not weep", "nobody was angry at the
        storm", "no more crying", "no longer"); it is what someone stops or ceases doing
        ("stopped crying"), and a verb of ceasing with such a complement is no command to
        stop; it is the term of a simile ("ran like lightning"); a perception verb is used
        as a linking verb ("looked strange"); a verb is in a frame of another sense than the
        label's (a speech frame makes "cried" shout, not weep; a clause or "of" makes
        "heard" learn, not listen); a command word ("stop", "wait", "come") is not said as a
        command; a size word describes no concrete thing ("a great king", "great care").
        """
        tokens = sentence.tokens
        i = tag.trigger_index
        if not 0 <= i < len(tokens):
            return ""
        tok = tokens[i]
        kids = sentence.children()
        lemmas = [t.lemma.lower() for t in tokens]
        label_words = set(tag.label.lower().replace("n't", " not").split())
        if not label_words & _NEGATIONS and self._negated(tokens, kids, lemmas, i):
            return "negated"
        if self._ceased(tokens, kids, lemmas, i):
            return "ceased"
        unreal = self._not_in_the_scene(tokens, kids, lemmas, i)
        if unreal:
            return unreal
        if (len(label_words) == 1 and tok.text[:1].isupper() and 0 <= tok.head < len(tokens)
                and tokens[tok.head].pos == "PROPN" and tok.dep in ("compound", "flat", "amod", "name")):
            return "part of a name"  # "Big Claus", "the Great Bear"
        if tok.pos == "VERB" and _plural_noun(tag.label) and tok.text.lower() != tag.label.lower():
            return "a verb for a label that names a thing"  # "tore it" is no "tears"
        if tok.pos == "VERB" and self._needs_a_sentient_subject(tag) and self._inanimate_subject(tokens, kids, i):
            return "an experiencer verb without a sentient subject"  # "a soft voice cried"
        if (tok.pos == "VERB" and len(label_words) == 1 and self._has_sense(lemmas[i], "verb.weather")
                and self._sentient_subject(tokens, kids, i)):
            return "a weather verb said of someone"  # "the giant thundered", "she stormed out"
        sense = self._label_lexname(tag) if tok.pos == "VERB" and len(label_words) == 1 else None
        if sense == "verb.perception" and any(lemmas[c] == "like" and tokens[c].dep == "prep" for c in kids[i]):
            return "resemblance, not perception"  # "he looked like a king"
        if sense == "verb.contact" and self._a_blow(tokens, kids, lemmas, i):
            return "a blow, not a knock"  # "knocked him down", "knocked over the jug"
        if sense == "verb.motion" and any(lemmas[c] == "with" and any(
                tokens[g].dep == "pobj" and lemmas[g] in ("eye", "gaze", "look", "glance") for g in kids[c])
                for c in kids[i]):
            return "done with the eyes: looking, not going"  # "followed them with her eyes"
        if sense == "verb.motion" and any(tokens[c].dep in ("obj", "dobj") and tokens[c].pos == "NOUN"
                                          and _abstract(lemmas[c]) for c in kids[i]):
            return "an abstract object: no path"  # "led a merry life", "followed his advice"
        head = tok.head
        if tok.pos in ("NOUN", "PROPN") and 0 <= head < len(tokens) and lemmas[head] in ("like", "as"):
            return "simile"
        start = tok.start_char - sentence.start_char
        if start > 0 and sentence.text[start - 1] == "-":
            return "part of a compound word"  # "droll-looking"
        verb_label = self._label_lexname(tag) is not None
        if verb_label and tok.dep == "amod":
            return "a participle as an adjective"  # "the following morning"
        # A past-tense "acl" on a noun at the root is the parser's miss of the main verb
        # ("Then the old wolf glared at the pigs"), not a participle.
        misparsed_main = (tok.dep == "acl" and 0 <= tok.head < len(tokens) and tokens[tok.head].dep in ("root", "ROOT")
                          and tokens[tok.head].pos == "NOUN" and tok.text.lower().endswith("ed")
                          and not any(t.pos in ("VERB", "AUX") for t in tokens if t.i != i))
        if (tok.pos == "VERB" and tok.dep == "acl" and not misparsed_main
                and not any(tokens[c].dep in ("aux", "mark") for c in kids[i])):
            return "a participle describing a noun"  # "the eldest leading the way"
        if verb_label and tok.pos == "NOUN" and _noun_lexname(lemmas[i]) in _NOT_AN_ACT:
            return "a noun of another kind"  # "to his great wonder"
        if tok.pos == "VERB" and any(tokens[k].dep in ("acomp", "attr", "oprd") or _graded_adjective(tokens, kids, k)
                                     for k in kids[i]):
            return "linking verb"
        if tok.pos == "VERB" and sense == "verb.cognition" and self._judgement(sentence, kids, i):
            return "an opinion, not deliberation"  # "I think he is mad", "thought her charming"
        if tok.pos == "VERB" and self._agent_only(tag) and self._inanimate_subject(tokens, kids, i):
            return "a thing does it, not a person"  # "the road led them across a heath"
        if tok.pos == "NOUN" and verb_label and 0 <= head < len(tokens) and tokens[head].pos == "VERB" \
                and tok.dep in ("obj", "dobj") and self._has_sense(lemmas[head], "verb.perception") \
                and self._label_lexname(tag) != "verb.perception":
            return "what is perceived, not done"  # "they heard a piteous cry"
        if (tok.pos == "VERB" and tag.gesture == "ComeHereGesture" and lemmas[i] != "come"
                and self._asked_to_do(tokens, kids, lemmas, i)):
            return "asked to do something, not to come"  # "invited her to sit down"
        if tok.pos == "VERB" and lemmas[i] == "come" and self._exhortation(tokens, kids, i):
            return "an exhortation, not a call to come"  # "Come, take these two girls"
        if tok.pos == "VERB" and len(label_words) == 1:
            frame = self._frame(sentence, kids, i)
            sense = self._label_lexname(tag)
            if (frame == "verb.cognition" and not self._has_sense(lemmas[i], frame)
                    and any(tokens[c].dep == "ccomp" and c > i for c in kids[i])
                    and self._has_sense(lemmas[i], "verb.communication")):
                frame = "verb.communication"  # "cried that she forgave them": said, not wept
            if frame and sense and frame != sense and self._has_sense(lemmas[i], frame):
                return f"{frame} sense"
        first = tag.label.lower().split()[:1]
        stops_something = lemmas[i] in ("stop", "halt") and any(tokens[k].dep in ("obj", "dobj") for k in kids[i])
        if (first and first[0] in _COMMANDS and "here" not in label_words
                and not (_imperative(tokens, kids, i) or stops_something)):
            return "not a command"
        if tok.pos == "ADJ" and lemmas[i] in _SIZE_WORDS and not self._concrete(tokens, kids, lemmas, i):
            return "not a physical size"
        return ""

    @staticmethod
    @staticmethod
    def _judgement(sentence: Sentence, kids, i: int) -> bool:
        """Whether a verb of thinking states an opinion rather than a thought the listener
        follows: WordNet's frame "Somebody ----s something Adjective/Noun" ("he thought her more
        charming") or the speaker's hedge, "I think ..." in the present ("I think he is mad").
        A narrated belief ("thought it was Hansel's finger") stays: the guide's labels of the
        first 12 tales give it Think."""
        tokens = sentence.tokens
        # A small clause with no verb is the frame's "something Adjective/Noun".
        if any(tokens[c].dep in ("oprd", "acomp") or (tokens[c].dep in ("xcomp", "ccomp") and c > i
                                                      and tokens[c].pos in ("ADJ", "NOUN"))
               for c in kids[i]):
            return True
        tok = tokens[i]
        hedge = tok.text.lower() == "think" and any(
            tokens[c].dep.startswith("nsubj") and tokens[c].text.lower() in ("i", "we") for c in kids[i])
        return hedge and any(tokens[c].dep == "ccomp" and c > i for c in kids[i])

    def _agent_only(self, tag: GestureTag) -> bool:
        """Whether the label's verb sense is a motion a person leads or makes (verb.motion),
        so that a thing as its subject makes it figurative ("the road led them")."""
        return tag.method == "label" and self._label_lexname(tag) == "verb.motion" and tag.gesture != "ThunderGesture"

    def _asked_to_do(self, tokens, kids, lemmas, i: int) -> bool:
        """Whether verb ``i`` asks its object to do something other than move ("invited her to
        sit down"; "invited them to come in" and "invited them to the feast" stay calls)."""
        objs = [c for c in kids[i] if tokens[c].dep in ("obj", "dobj")]
        if not objs:
            return False
        # The infinitive hangs on the verb (xcomp) or, by the parser, on its object (acl).
        for c in kids[i] + [g for o in objs for g in kids[o]]:
            if (tokens[c].dep in ("xcomp", "acl") and tokens[c].pos == "VERB"
                    and any(tokens[g].dep == "aux" and lemmas[g] == "to" for g in kids[c])):
                first = self.scorer.wn.synsets(lemmas[c], "v")
                return not (first and first[0].lexname() == "verb.motion")
        return False

    @staticmethod
    def _exhortation(tokens, kids, i: int) -> bool:
        """A bare "Come," that urges another act ("Come, take these girls", "Come, let us
        go"): no direction, companion or adverb of its own, and another command after it."""
        own = [c for c in kids[i] if tokens[c].pos not in ("PUNCT", "SPACE")]
        rest = [c for c in own if tokens[c].dep not in ("conj", "parataxis", "ccomp", "cc", "dep", "intj", "discourse")]
        after = [c for c in own if c > i and tokens[c].pos == "VERB"]
        if not rest and after:
            return True
        # The parser may hang "Come" on the following verb instead.
        head = tokens[i].head
        return (not rest and 0 <= head < len(tokens) and head > i and tokens[head].pos == "VERB"
                and tokens[i].dep in ("advcl", "dep", "intj", "ccomp", "parataxis", "advmod"))

    @staticmethod
    def _clause(tokens, i: int) -> list[int]:
        """``i`` and its heads up to the head of its clause."""
        chain = [i]
        seen = {i}
        while tokens[chain[-1]].dep not in _CLAUSE_DEPS:
            h = tokens[chain[-1]].head
            if not 0 <= h < len(tokens) or h in seen:
                break
            chain.append(h)
            seen.add(h)
        return chain

    def _negated(self, tokens, kids, lemmas, i: int) -> bool:
        for k in self._negation_scope(tokens, i):
            # "without thinking of it", "without tears": the preposition negates what it governs.
            if tokens[k].dep in ("pcomp", "pobj") and 0 <= tokens[k].head < len(tokens) \
                    and lemmas[tokens[k].head] == "without":
                return True
            for c in kids[k]:
                dep = tokens[c].dep
                if dep == "neg" or (lemmas[c] in _NEGATIONS and dep in _NEGATING_DEPS):
                    return True
                # "no longer", "not any more"
                if lemmas[c] in ("long", "longer", "more") and any(lemmas[g] in ("no", "not", "never")
                                                                   for g in kids[c]):
                    return True
                # "listened to nothing", "looked at nobody": a negative pronoun as the verb's
                # prepositional object empties the act as much as a direct one.
                if dep == "prep" and any(lemmas[g] in _NEGATIONS and tokens[g].dep == "pobj" for g in kids[c]):
                    return True
        return False

    def _negation_scope(self, tokens, i: int) -> list[int]:
        """The tokens whose negation reaches ``i``: its clause, and through a complement
        clause (xcomp, and a conjunct of one) the verb that governs it ("knew not what to say
        or think", "did not want to cry"); a finite clause of its own stops the negation."""
        chain = self._clause(tokens, i)
        seen = set(chain)
        while True:
            top = chain[-1]
            head = tokens[top].head
            if not 0 <= head < len(tokens) or head in seen:
                return chain
            if tokens[top].dep == "xcomp" or (tokens[top].dep == "conj" and tokens[head].dep == "xcomp"):
                if tokens[head].lemma.lower() == "help" and tokens[top].dep == "xcomp":
                    return chain  # "could not help bowing": the idiom says she did
                for k in self._clause(tokens, head):
                    if k not in seen:
                        seen.add(k)
                        chain.append(k)
                continue
            return chain

    def _not_in_the_scene(self, tokens, kids, lemmas, i: int) -> str:
        """Why the clause of ``i`` tells of no act in the scene ("" when it does): a
        counterfactual ("would have thought"), a condition or an indirect question ("if she
        wept", "whether he knocked"), or backstory in the past perfect outside a clause of time
        ("who had bewailed his fate", against "when he had knocked"). An interjection is said
        whatever clause the parser hangs it on ("they said no, they had found nothing")."""
        said = tokens[i].pos == "INTJ" or tokens[i].dep == "discourse"
        if said:
            # ... but not what someone would have said ("would have answered 'Yes!'").
            for k in self._clause(tokens, i)[1:]:
                aux = [c for c in kids[k] if tokens[c].dep in ("aux", "aux:pass")]
                if any(tokens[c].text.lower() in _MODALS for c in aux) and any(lemmas[c] == "have" for c in aux):
                    return "counterfactual"
            return ""
        if self._nobodys_infinitive(tokens, kids, lemmas, i):
            return "generic: what a thing is like to see or hear"  # "a sight to behold"
        for k in self._clause(tokens, i):
            head = tokens[k].head
            if (tokens[k].dep in ("relcl", "acl:relcl") and 0 <= head < len(tokens)
                    and lemmas[head] in _ANYONE):
                return "generic: anyone who does it"  # "loved by everyone who looked at her"
            aux = [c for c in kids[k] if tokens[c].dep in ("aux", "aux:pass")]
            aux += [g for c in aux for g in kids[c] if tokens[g].dep == "aux"]  # "would" on "have"
            if (any(tokens[c].text.lower() in _MODALS for c in aux) and any(lemmas[c] == "have" for c in aux)):
                return "counterfactual"
            if any(lemmas[c] == "ever" for c in kids[k]) and not _quoted_question(tokens, k):
                return "generic: ever"  # "tunes which have ever been heard"
            marks = [c for c in kids[k] if tokens[c].dep == "mark"]
            # "as if"/"as though" stays: in the tales it introduces what a character sees in
            # a vision ("as though she were sitting before a large iron stove").
            if any(lemmas[c] in ("if", "unless", "whether") for c in marks) and not any(
                    lemmas[c] == "as" for c in marks):
                return "hypothetical"
            if (any(tokens[c].text.lower() in ("had", "'d") for c in aux)
                    and not any(tokens[c].text.lower() in _MODALS for c in aux)
                    and not (tokens[k].dep == "advcl" and any(
                        tokens[c].dep in ("mark", "advmod") and lemmas[c] in _TIME_MARKS for c in kids[k]))):
                return "past perfect: backstory"
        return ""

    @staticmethod
    def _nobodys_infinitive(tokens, kids, lemmas, i: int) -> bool:
        """Whether ``i`` is an infinitive on the predicate of a thing ("the sea was terrible to
        look at", "what was more capital to behold", "it was a sight to behold"): nobody in
        the scene does it. "He was able to follow" has a person who would, and keeps it."""
        if not any(tokens[c].dep == "aux" and lemmas[c] == "to" for c in kids[i]):
            return False
        pred = tokens[i].head
        if not 0 <= pred < len(tokens) or tokens[pred].pos not in ("ADJ", "NOUN") or tokens[pred].dep not in (
                "acomp", "attr"):
            return False
        copula = tokens[pred].head
        if not 0 <= copula < len(tokens) or lemmas[copula] != "be":
            return False
        subj = next((c for c in kids[copula] if tokens[c].dep.startswith("nsubj")), None)
        if subj is None:
            return False
        if tokens[subj].pos == "PRON":
            return lemmas[subj] in ("it", "what", "this", "that", "which")
        kind = _noun_lexname(lemmas[subj]) if tokens[subj].pos == "NOUN" else None
        return kind is not None and kind not in _SENTIENT

    def _a_blow(self, tokens, kids, lemmas, i: int) -> bool:
        """Whether a verb of contact strikes someone or something rather than raps at it: a
        particle that makes a phrasal verb WordNet knows ("knock down", "knock over"), or a
        person or animal as its direct object ("knocked the giant on the head")."""
        wn = self.scorer.wn
        for c in kids[i]:
            if tokens[c].dep in ("compound:prt", "prt") and wn.synsets(f"{lemmas[i]}_{lemmas[c]}", "v"):
                return True
            if tokens[c].dep in ("obj", "dobj"):
                if tokens[c].pos == "PRON" and lemmas[c] not in ("it", "this", "that"):
                    return True
                if tokens[c].pos in ("NOUN", "PROPN") and _noun_lexname(lemmas[c]) in ("noun.person", "noun.animal"):
                    return True
        return False

    def _needs_a_sentient_subject(self, tag: GestureTag) -> bool:
        """Whether the label's verb sense is an experience of the body, senses, mind or
        feelings that WordNet's verb frames give only to "Somebody" (cry.v.02: "Somebody
        cries"; shout.v.02, "Something cries", is another sense)."""
        entry = next((e for e in self.lexicon.phrases.get((tag.label.lower(),), ())
                      if e.gesture == tag.gesture and e.synset), None)
        if entry is None:
            return False
        syn = self.scorer.wn.synset(entry.synset)
        if syn.lexname() not in _EXPERIENCES:
            return False
        frames = [f for lemma in syn.lemmas() for f in lemma.frame_strings()]
        return bool(frames) and not any(f.startswith("Something") or f.startswith("It ") for f in frames)

    @staticmethod
    def _subject(tokens, kids, i: int) -> int | None:
        """The active subject of verb ``i``, or of the verb it is conjoined to."""
        k = i
        for _ in range(3):
            subj = next((c for c in kids[k] if tokens[c].dep in ("nsubj", "csubj")), None)
            if subj is not None:
                return subj
            if tokens[k].dep != "conj" or not 0 <= tokens[k].head < len(tokens):
                return None
            k = tokens[k].head
        return None

    def _sentient_subject(self, tokens, kids, i: int) -> bool:
        """Whether verb ``i`` is said of a person or an animal (a pronoun other than "it",
        a name, or a noun of person or animal in its most frequent WordNet sense)."""
        subj = self._subject(tokens, kids, i)
        if subj is None:
            return False
        tok = tokens[subj]
        if tok.pos == "PRON" or tok.text.lower() in _ARCHAIC_PRONOUNS:
            return tok.lemma.lower() not in ("it", "this", "that", "which", "what")
        if tok.pos == "PROPN":
            return True
        return tok.pos == "NOUN" and _noun_lexname(tok.lemma.lower()) in ("noun.person", "noun.animal")

    def _inanimate_subject(self, tokens, kids, i: int) -> bool:
        """Whether verb ``i`` (or the verb it is conjoined to) has an active subject that is a
        common noun naming no person or animal in its most frequent WordNet sense."""
        subj = self._subject(tokens, kids, i)
        if subj is None or tokens[subj].pos != "NOUN" or tokens[subj].text.lower() in _ARCHAIC_PRONOUNS:
            return False
        kind = _noun_lexname(tokens[subj].lemma.lower())
        return kind is not None and kind not in _SENTIENT

    @staticmethod
    def _ceased(tokens, kids, lemmas, i: int) -> bool:
        head = tokens[i].head
        if (tokens[i].dep in ("xcomp", "ccomp", "obj", "dobj", "pcomp") and 0 <= head < len(tokens)
                and lemmas[head] in _CEASE):
            return True
        # The verb of ceasing itself, with what is ceased as its complement.
        return (lemmas[i] in _CEASE and not _imperative(tokens, kids, i)
                and any(tokens[c].dep in ("xcomp", "ccomp") or tokens[c].pos == "VERB" for c in kids[i]))

    @staticmethod
    def _frame(sentence: Sentence, kids, i: int) -> str | None:
        """The lexicographer file a verb's syntactic frame points to, when it points to one."""
        tokens = sentence.tokens
        low = [t.lemma.lower() for t in tokens]
        if any(low[c] in ("out", "aloud") for c in kids[i]):
            return "verb.communication"
        # "cried for joy", "cried for help": "for" a feeling or an act is what is called out
        # ("cried for her mother" stays open: a person).
        if any(low[c] == "for" and any(tokens[g].dep == "pobj" and _noun_lexname(low[g]) in ("noun.feeling", "noun.act")
                                       for g in kids[c]) for c in kids[i]):
            return "verb.communication"
        if any(tokens[c].dep in ("ccomp", "parataxis") and _quoted(sentence, c) for c in kids[i]):
            return "verb.communication"
        text = sentence.text
        start = tokens[i].start_char - sentence.start_char
        end = tokens[i].end_char - sentence.start_char
        before = text[max(0, start - 12):start]
        after = text[end:end + 16]
        # A dialogue tag: the verb right after a closing quote ('...,' cried he) or before an
        # opening one or a colon (he cried: '...'); a tag split off as its own sentence
        # starts in lower case ("he cried.").
        if (re.search(r"[,!?]\s*['\"’”]\s*(?:\w+\s+)?$", before) or re.match(r"\s*(?:\w+\s*)?[:'\"‘“]", after)
                or _tag_before_colon(sentence, i)
                or (text[:1].islower() and i <= 2)):
            return "verb.communication"
        # What is perceived as news, not as a sound: a clause after the verb ("heard that ..."),
        # "of"/"about", or words as the object or the antecedent ("the names she had heard").
        if any(tokens[c].dep == "ccomp" and c > i for c in kids[i]) or any(
                low[c] in ("of", "about") and tokens[c].dep == "prep" for c in kids[i]):
            return "verb.cognition"
        nouns = [c for c in kids[i] if tokens[c].dep in ("obj", "dobj") and tokens[c].pos == "NOUN"]
        if tokens[i].dep in ("relcl", "acl:relcl") and 0 <= tokens[i].head < len(tokens):
            nouns.append(tokens[i].head)
        if any(_thing_lexname(low[c]) == "noun.communication" and not _a_sound(low[c]) for c in nouns):
            return "verb.cognition"
        # "heard this": a demonstrative points back at what was said.
        if any(tokens[c].dep in ("obj", "dobj") and low[c] in ("this", "that", "it") for c in kids[i]):
            return "verb.cognition"
        return None

    def _label_lexname(self, tag: GestureTag) -> str | None:
        for entry in self.lexicon.phrases.get((tag.label.lower(),), ()):
            if entry.gesture == tag.gesture and entry.synset:
                return self.scorer.wn.synset(entry.synset).lexname()
        return None

    def _has_sense(self, lemma: str, lexname: str) -> bool:
        return any(s.lexname() == lexname for s in self.scorer.wn.synsets(lemma, "v"))

    def _concrete(self, tokens, kids, lemmas, i: int) -> bool:
        """Whether size adjective ``i`` describes a physical thing (or a thing left unsaid)."""
        head = tokens[i].head
        noun = None
        if tokens[i].dep == "amod" and 0 <= head < len(tokens):
            noun = head
        elif 0 <= head < len(tokens):
            noun = next((c for c in kids[head] if tokens[c].dep.startswith("nsubj")), None)
        if noun is None or tokens[noun].pos == "PRON":
            return tokens[i].dep != "amod" or noun is None
        senses = self.scorer.wn.synsets(lemmas[noun], "n")
        if not senses or senses[0].lexname() not in _CONCRETE:
            return False
        # A gathering of people ("a great feast", "a large crowd") has a number, not a size
        # the hands could show; a collection of things ("a great heap", "a great forest") has.
        people = self.scorer.wn.synset("social_group.n.01")
        return not (senses[0].lexname() == "noun.group" and people in senses[0].closure(lambda x: x.hypernyms()))


@functools.lru_cache(maxsize=4096)
def _noun_lexname(lemma: str) -> str | None:
    from narrob_agent.wordnet import wordnet

    senses = wordnet().synsets(lemma, "n")
    return senses[0].lexname() if senses else None


@functools.lru_cache(maxsize=4096)
def _thing_lexname(lemma: str) -> str | None:
    """The lexicographer file of a noun's most frequent sense that is not a person: a word
    heard or seen as an object ("all this good counsel") is what it says, not who gives it."""
    from narrob_agent.wordnet import wordnet

    kinds = [s.lexname() for s in wordnet().synsets(lemma, "n")]
    return next((k for k in kinds if k != "noun.person"), kinds[0] if kinds else None)


@functools.lru_cache(maxsize=4096)
@functools.lru_cache(maxsize=4096)
def _a_sound(lemma: str) -> bool:
    """Whether a noun of communication is heard as a sound (a tune, a song, a cry: WordNet's
    auditory communication) rather than taken in as news (words, tidings)."""
    from narrob_agent.wordnet import wordnet

    wn = wordnet()
    top = wn.synset("auditory_communication.n.01")
    senses = wn.synsets(lemma, "n")
    return bool(senses) and top in senses[0].closure(lambda x: x.hypernyms())


def _abstract(lemma: str) -> bool:
    """Whether a noun's two most frequent WordNet senses are both abstract (a state, an idea,
    words, an act): "life", "advice", "custom"; "path" (an act, an artifact) and "sound" (an
    attribute) are not."""
    from narrob_agent.wordnet import wordnet

    kinds = [s.lexname() for s in wordnet().synsets(lemma, "n")[:2]]
    return bool(kinds) and all(k in _ABSTRACT for k in kinds)


def _graded_adjective(tokens, kids, k: int) -> bool:
    """Whether token ``k`` is an adjective the tagger took for an adverb, seen by a degree
    word on it and an adjective sense in WordNet ("looking so pretty", "looked very ill")."""
    from narrob_agent.wordnet import wordnet

    tok = tokens[k]
    if tok.pos != "ADV" or tok.dep != "advmod" or tok.text.lower().endswith("ly"):
        return False
    graded = any(tokens[g].dep == "advmod" and tokens[g].lemma.lower() in _DEGREE for g in kids[k])
    return graded and bool(wordnet().synsets(tok.text.lower(), "a"))


@functools.lru_cache(maxsize=4096)
def _verb_form(word: str) -> str | None:
    """The verb an inflected form belongs to ("thought" -> "think"), if it is one."""
    from narrob_agent.wordnet import wordnet

    base = wordnet().morphy(word.lower(), "v")
    return base if base and base != word.lower() else None


def repair_tags(sentence: Sentence) -> Sentence:
    """The sentence with a past-tense verb that the tagger took for a noun right after its
    subject ("the wolf thought to himself", "Dummling thought of") made a verb again."""
    tokens = list(sentence.tokens)
    changed = False
    for k, tok in enumerate(tokens[1:], start=1):
        prev = tokens[k - 1]
        if (tok.pos == "NOUN" and prev.pos in ("NOUN", "PROPN", "ADJ", "VERB")
                and (tok.dep in ("root", "ROOT") or prev.dep not in ("amod", "compound"))
                and tok.text.lower() == tok.lemma.lower()):
            verb = _verb_form(tok.text)
            if verb is not None:
                tokens[k] = Token(tok.i, tok.text, verb, "VERB", tok.head, tok.dep, tok.start_char, tok.end_char)
                changed = True
    return Sentence(sentence.text, sentence.start_char, sentence.end_char, tuple(tokens)) if changed else sentence


@functools.lru_cache(maxsize=1024)
def _plural_noun(label: str) -> bool:
    """Whether a one-word label is written as a plural noun ("tears"): it names a thing, and
    a verb form of the same lemma ("tear", "tore": rip) is another word."""
    from narrob_agent.wordnet import wordnet

    word = label.lower()
    if " " in word:
        return False
    bases = {lemma.name().lower() for syn in wordnet().synsets(word, "n") for lemma in syn.lemmas()}
    return any(word in (base + "s", base + "es") for base in bases)


def _tag_before_colon(sentence: Sentence, i: int) -> bool:
    """Whether verb ``i`` introduces a quotation after a colon with no other verb or mark in
    between ("he cried with his shrill voice: '...'"; not "knocked and called: '...'")."""
    tokens = sentence.tokens
    for tok in tokens[i + 1:]:
        if tok.pos in ("VERB", "AUX"):
            return False
        if tok.pos == "PUNCT":
            after = sentence.text[tok.end_char - sentence.start_char:].lstrip()
            return tok.text == ":" and after[:1] in ("'", '"', "‘", "“")
    return False


def _quoted_question(tokens, k: int) -> bool:
    """Whether the clause of ``k`` ends in a question mark ("did you ever see ...?")."""
    return any(t.text == "?" for t in tokens[k:])


def _imperative(tokens, kids, i: int) -> bool:
    """A verb said as a command: in its base form, with no subject and no ``to``/modal,
    at the head of its clause ("Stop!", "Wait a little", "do come in")."""
    tok = tokens[i]
    if tok.pos != "VERB" or tok.text.lower() != tok.lemma.lower():
        return False
    if any(tokens[c].dep.startswith("nsubj") or tokens[c].dep == "expl" for c in kids[i]):
        return False
    if any(tokens[c].dep in ("aux", "mark") and tokens[c].lemma.lower() != "do" for c in kids[i]):
        return False
    return tok.dep not in ("amod", "relcl", "acl", "acl:relcl", "pcomp", "pobj", "obj", "dobj", "nsubj", "csubj")


_QUOTE_MARK = re.compile(r"(?<!\w)['‘’\"“”]|['‘’\"“”](?!\w)")


def _quoted(sentence: Sentence, k: int) -> bool:
    """Whether token ``k`` stands inside a quotation (apostrophes inside words do not count)."""
    tok = sentence.tokens[k]
    before = sentence.text[: tok.start_char - sentence.start_char]
    return len(_QUOTE_MARK.findall(before)) % 2 == 1


#: Words that negate the clause they stand in, and the relations through which they do.
_NEGATIONS = frozenset({"not", "n't", "never", "no", "nobody", "nothing", "none", "neither", "nor",
                        "nowhere", "noone", "no-one"})
_NEGATING_DEPS = frozenset({"neg", "advmod", "det", "nsubj", "nsubj:pass", "nsubjpass", "dobj", "obj", "cc",
                            "preconj"})
#: Relations that start a clause: the negation of one clause does not reach into another.
_CLAUSE_DEPS = frozenset({"root", "ROOT", "ccomp", "advcl", "conj", "parataxis", "relcl", "acl", "csubj",
                          "xcomp"})
#: Noun kinds that are no act or event a gesture could show ("wonder" the feeling, not the act).
_NOT_AN_ACT = frozenset({"noun.feeling", "noun.cognition", "noun.state", "noun.attribute", "noun.time"})
#: Noun kinds with no place to go to: a verb of motion with such an object moves nowhere.
_ABSTRACT = frozenset({"noun.state", "noun.cognition", "noun.communication", "noun.act", "noun.feeling",
                       "noun.motive", "noun.time"})
#: Degree words: what they grade is an adjective or adverb.
_DEGREE = frozenset({"so", "very", "too", "quite", "rather", "most", "more", "less", "extremely", "really"})
#: Pronouns of anyone at all: a relative clause on them says what is generally so.
_ANYONE = frozenset({"everyone", "everybody", "anyone", "anybody", "whoever", "all", "those", "whosoever"})
#: Modal verbs: with "have" they make a counterfactual ("would have thought").
_MODALS = frozenset({"would", "could", "might", "should", "must", "may", "ought", "'d"})
_FUTURES = _MODALS | {"will", "shall", "can", "'ll"}
#: The auxiliaries of the will: "I will not", "we shall not", "I would not", "wo" of "won't".
_WILL = frozenset({"will", "shall", "would", "should", "wo", "'ll", "sha"})
#: Words that make a clause one of time ("when he had knocked"): a past perfect there is in the scene.
_TIME_MARKS = frozenset({"when", "after", "before", "as", "till", "until", "once", "while", "since", "soon",
                         "whenever"})
#: WordNet verb files of experiences (body, senses, mind, feelings), and the noun files of
#: what can have them.
_EXPERIENCES = frozenset({"verb.body", "verb.perception", "verb.cognition", "verb.emotion"})
_SENTIENT = frozenset({"noun.person", "noun.animal", "noun.group"})
#: Verbs of ceasing: what they govern is not being done.
#: The old second-person pronouns of the tales, which the tagger takes for nouns ("thou" as
#: a thousand).
_ARCHAIC_PRONOUNS = frozenset({"thou", "thee", "ye", "thy"})
_WH = frozenset({"what", "who", "whom", "which", "how", "where", "why", "when", "whether", "if"})

_CEASE = frozenset({"stop", "cease", "quit", "finish", "end", "halt"})
#: One-word labels that name a speech act towards the listener: a gesture only as a command.
_COMMANDS = frozenset({"stop", "wait", "halt", "come", "see", "stay"})
#: Size adjectives (BigGesture, SmallGesture and the like) and the noun kinds they can describe.
_SIZE_WORDS = frozenset({"big", "large", "great", "huge", "enormous", "giant", "vast", "small", "tiny", "little",
                         "wee", "minute"})
_CONCRETE = frozenset({"noun.artifact", "noun.object", "noun.body", "noun.plant", "noun.animal",
                       "noun.location", "noun.substance", "noun.food", "noun.shape", "noun.group",
                       "noun.phenomenon"})

def _unique_gestures(entries: list[LabelEntry]) -> list[LabelEntry]:
    seen, out = set(), []
    for entry in entries:
        if entry.gesture not in seen:
            seen.add(entry.gesture)
            out.append(entry)
    return out


# ------------------------------------------------------------------------------ the story


@dataclass(frozen=True)
class ChoiceConfig:
    """Which of a story's gesture tags the robot performs (variety and restraint).

    Attributes:
        max_per_sentence: gestures in one long sentence at most.
        long_sentence_words: a sentence of at least this many words may take a second gesture.
        min_gap_words: words between the triggers of two gestures of one sentence, at least
            (time for the first to be seen).
        repeat_window: a gesture is not performed again within this many sentences, unless
            the text repeats itself (the same sentence again, a refrain).

    ``long_sentence_words`` and ``min_gap_words`` were chosen by leave-one-tale-out over the 12
    labelled tales (benchmarks/eval_performance.py --loto; F0.5, precision first); the
    figures barely move over the grid (one or two gestures of 160).
        skip_titles: no gesture on a title or heading (a first line without final punctuation).
    """

    max_per_sentence: int = 2
    long_sentence_words: int = 12
    min_gap_words: int = 4
    repeat_window: int = 3
    skip_titles: bool = True

    def __post_init__(self) -> None:
        if not 1 <= self.max_per_sentence <= 4:
            raise NarrobError(f"max_per_sentence must be 1 to 4; got {self.max_per_sentence}")
        if self.repeat_window < 0 or self.min_gap_words < 0 or self.long_sentence_words < 1:
            raise NarrobError("repeat_window and min_gap_words must be >= 0, long_sentence_words >= 1")


_END_PUNCT = tuple(".!?;:…\"'’”)»")


def is_heading(sentence: Sentence, next_sentence: Sentence | None, first: bool) -> bool:
    """A title or heading: a short line without final punctuation, at the start of the story
    or followed by a line break (seen as a gap of two or more characters to the next sentence)."""
    text = " ".join(sentence.text.split())
    words = [t for t in sentence.tokens if t.pos not in ("PUNCT", "SPACE")]
    if not text or text.endswith(_END_PUNCT) or not 0 < len(words) <= 14:
        return False
    gap = (next_sentence.start_char - sentence.end_char) if next_sentence is not None else 2
    return first or gap >= 2


def _repeats(a: str, b: str) -> bool:
    """Whether one sentence repeats another (a refrain: most of the shorter one's words are
    in the other, "what big ears you have" / "what big eyes you have")."""
    wa, wb = set(re.findall(r"\w+", a)), set(re.findall(r"\w+", b))
    return min(len(wa), len(wb)) >= 3 and len(wa & wb) / min(len(wa), len(wb)) >= 0.6


def choose(annotations: Sequence[SentenceAnnotation], config: ChoiceConfig | None = None
           ) -> list[tuple[GestureTag, ...]]:
    """The tags to perform for each sentence of a story, in trigger order.

    Best priority first, a second one in a long sentence when it is another gesture far
    enough from the first; a gesture just performed in the last ``repeat_window`` sentences
    is skipped (the next tag of the sentence may take its place) unless the sentence repeats
    the one where it was performed; nothing on a title.
    """
    config = config or ChoiceConfig()
    out: list[tuple[GestureTag, ...]] = []
    last: dict[str, tuple[int, str]] = {}  # gesture -> (sentence index, its text)
    for k, ann in enumerate(annotations):
        sentence = ann.sentence
        text = " ".join(sentence.text.split()).lower()
        nxt = annotations[k + 1].sentence if k + 1 < len(annotations) else None
        if config.skip_titles and is_heading(sentence, nxt, k == 0):
            out.append(())
            continue
        words = sum(1 for t in sentence.tokens if t.pos not in ("PUNCT", "SPACE"))
        room = config.max_per_sentence if words >= config.long_sentence_words else 1
        picked: list[GestureTag] = []
        for tag in sorted(ann.gestures, key=lambda g: g.priority):
            if len(picked) >= room:
                break
            if any(p.gesture == tag.gesture or abs(p.trigger_index - tag.trigger_index) < config.min_gap_words
                   for p in picked):
                continue
            seen = last.get(tag.gesture)
            if seen is not None and k - seen[0] <= config.repeat_window and not _repeats(seen[1], text):
                continue
            picked.append(tag)
        for tag in picked:
            last[tag.gesture] = (k, text)
        out.append(tuple(sorted(picked, key=lambda g: g.trigger_index)))
    return out
