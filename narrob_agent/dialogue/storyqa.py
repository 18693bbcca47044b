"""Answers from the story itself, and the properties that choose a story.

A :class:`StoryProfile` is a story's text as its annotations see it: its sentences with
spaCy lemmas and parts of speech, and each sentence's mood and gestures from the narrate
annotator. Building one loads the parser, WordNet and the LSA space (seconds), so profiles
are cached per story text: the built-in stories ship theirs (``kb/stories/profiles/``, made
by :func:`write_builtin_profiles`), others are cached under the user's cache folder.

From a profile:

* :meth:`StoryProfile.answer` finds the sentences that answer "why did Milo jump in the
  basket?" or "what did the owl do?": the sentences that name the character asked about (or
  follow one that does, for "he"/"she") and share the most of the question's words, rarer
  words and verbs counting more; for "why" the sentence around it that gives a reason.
* the story's length (sentences, words, minutes at the storyteller's pace), its dominant
  mood (the Ekman emotion with the highest mean score over its sentences) and its gestures.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import re
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from narrob_agent.errors import NarrobError
from narrob_agent.fileio import atomic_write_text

log = logging.getLogger(__name__)

#: Words per minute a story is told at (a calm storyteller's pace).
WORDS_PER_MINUTE = 140
VERSION = 1
#: A phrase saying where to or where at ("down a narrow lane", "into the palace").
_PLACE_PHRASE = re.compile(r"\b(?:into|onto|to|towards|through|along|down|up|across|over|out of|under|"
                           r"inside|behind|at|in)\s+(?:the|a|an|his|her|their)\s+(?:[a-z]+\s+){0,2}[a-z]+",
                           re.IGNORECASE)
_STOP = frozenset(["a", "an", "the", "this", "that", "these", "those", "of", "in", "on", "at", "to", "for", "with", "from", "by", "and", "or", "but", "so", "who", "what", "where", "when", "why", "how", "which", "is", "are", "was", "were", "be", "been", "being", "do", "does", "did", "done", "has", "have", "had", "can", "could", "will", "would", "shall", "should", "may", "might", "must", "i", "you", "he", "she", "it", "we", "they", "me", "him", "her", "us", "them", "my", "your", "his", "its", "our", "their", "there", "then", "than", "very", "just", "also", "not", "no", "yes", "did", "story", "tale", "one", "please", "tell", "say", "said", "about", "happen", "happened", "happens", "make", "made", "get", "got", "go", "went", "come", "came"])
_PRONOUNS = {"he": "m", "him": "m", "his": "m", "she": "f", "her": "f", "hers": "f", "it": "n", "its": "n"}
_FEMALE = frozenset(["queen", "princess", "girl", "grandma", "grandmother", "mother", "mum", "mom", "daughter", "lady", "woman", "sister", "aunt", "wife", "witch"])
_MALE = frozenset(["king", "prince", "boy", "grandpa", "grandfather", "father", "dad", "son", "grandson", "lord", "man", "brother", "uncle", "husband", "guard"])
_CAUSE = re.compile(r"\b(because|so that|so|since|when|as|to)\b", re.IGNORECASE)
#: A clause that states a cause ("..., because she was cold", "..., so the village wakes",
#: "as she was alone"): a why-question's answer is the sentence that has one.
_CAUSE_CLAUSE = re.compile(r"\bbecause\b|\bsince\b|\bso that\b|,\s*(?:so|as)\b|\b(?:was|were) so \w+ that\b",
                           re.IGNORECASE)
#: Words before an effect that say it ended or never was ("stopped crying", "not afraid").
_ENDED = frozenset(["stop", "stopped", "stops", "not", "no", "never", "longer"])
_WORD = re.compile(r"[A-Za-z]+(?:'[a-z]+)?")


def states_cause(text: str) -> bool:
    """Whether a sentence says why in a clause of its own ("..., because she was cold")."""
    return _CAUSE_CLAUSE.search(text) is not None


@dataclass
class StoryProfile:
    """A story's sentences with their parse and annotations (see the module docstring)."""

    name: str
    title: str
    sentences: list[str]
    lemmas: list[list[str]]
    pos: list[list[str]]
    moods: list[str]
    scores: list[dict[str, float]]
    gestures: list[list[str]]
    text_hash: str = ""
    version: int = VERSION
    _forms: dict[str, str] = field(default_factory=dict, repr=False, compare=False)

    # -- properties -----------------------------------------------------------------------
    @property
    def n_sentences(self) -> int:
        return len(self.sentences)

    @property
    def n_words(self) -> int:
        return sum(len(_WORD.findall(s)) for s in self.sentences)

    @property
    def minutes(self) -> float:
        return self.n_words / WORDS_PER_MINUTE

    def mood_means(self) -> dict[str, float]:
        total: Counter = Counter()
        for s in self.scores:
            total.update(s)
        n = max(1, len(self.scores))
        return {k: v / n for k, v in total.items()}

    @property
    def mood(self) -> str:
        means = self.mood_means()
        return max(means, key=lambda k: (means[k], k)) if means else "neutral"

    def gesture_names(self) -> list[str]:
        """Gestures the annotations give this story, the most used first."""
        counts = Counter(g for gs in self.gestures for g in gs)
        return [g for g, _ in counts.most_common()]

    def words(self) -> set[str]:
        """Every noun and adjective lemma of the story (what "a story about a cat" looks in)."""
        return {lem for lems, tags in zip(self.lemmas, self.pos) for lem, tag in zip(lems, tags)
                if tag in ("NOUN", "PROPN", "ADJ")}

    # -- answers --------------------------------------------------------------------------
    def lemma(self, word: str) -> str:
        if not self._forms:
            for sent, lems in zip(self.sentences, self.lemmas):
                for form, lem in zip(_WORD.findall(sent), lems):
                    self._forms.setdefault(form.lower(), lem)
        low = word.lower()
        if low in self._forms:
            return self._forms[low]
        for suffix, repl in (("ies", "y"), ("ed", ""), ("ing", ""), ("es", ""), ("s", "")):
            if low.endswith(suffix) and low[:-len(suffix)] + repl in self._forms.values():
                return low[:-len(suffix)] + repl
        return low

    def answer(self, question: str, focus: Sequence[str] = (), limit: int = 2,
               exclude: Sequence[str] = ()) -> list[str]:
        """The sentences (in story order) that best answer ``question`` about the character or
        thing whose name words are ``focus``; nothing when no sentence shares a word.
        ``exclude`` are words of the question that only name the focus ("Princess")."""
        return self.scored_answer(question, focus, limit, exclude)[1]

    def scored_answer(self, question: str, focus: Sequence[str] = (), limit: int = 2,
                      exclude: Sequence[str] = ()) -> tuple[float, list[str]]:
        """:meth:`answer` with the best sentence's score (0 for no answer)."""
        words = [w for w in _WORD.findall(question.lower()) if w not in _STOP]
        focus_words = {w.lower() for f in focus for w in _WORD.findall(f) if w.lower() not in _STOP}
        skip = focus_words | {w.lower() for w in exclude}
        wanted = [self.lemma(w) for w in words if w not in skip]
        if not wanted and not focus_words:
            return 0.0, []
        df = Counter(lem for lems in self.lemmas for lem in set(lems))
        n = len(self.sentences)
        about = self._mentions(focus_words)
        where = question.lower().lstrip().startswith("where")
        why = question.lower().lstrip().startswith("why")
        scored = []
        for i, lems in enumerate(self.lemmas):
            if focus_words and not about[i]:
                continue
            have = set(lems)
            score = 0.0
            for lem in wanted:
                if lem in have:
                    idf = math.log((n + 1) / (df[lem] + 0.5))
                    verb = any(t == "VERB" for le, t in zip(lems, self.pos[i]) if le == lem)
                    score += idf * (2.0 if verb else 1.0)
            if i > 0:  # "what did Milo do at the market": the market is named just before
                before = set(self.lemmas[i - 1])
                score += 0.5 * sum(math.log((n + 1) / (df[lem] + 0.5)) for lem in wanted
                                   if lem in before and lem not in have)
            if about[i] == 2:
                score += 0.5  # named in the sentence itself, not only by a pronoun
            if self._acts(i, focus_words or set(words)):
                score += 0.75  # the focus (or a word asked about) does something here: then a verb
            if where and _PLACE_PHRASE.search(self.sentences[i]):
                score += 1.0  # "where did Milo go": a sentence that says where to
            if why and score > 0:
                score += self._why_bonus(i, set(wanted))
            if score > 0 and (wanted and score > 0.5 or not wanted):
                scored.append((score, i))
        if not scored:
            return 0.0, []
        scored.sort(key=lambda t: (-t[0], t[1]))
        best = scored[0][1]
        if not focus_words and wanted:
            # Without a character to anchor it, most of the question's words must be in the
            # sentence: "why is the sky blue?" is not answered by "the sky turned black".
            have = set(self.lemmas[best])
            if sum(1 for lem in set(wanted) if lem in have) < math.ceil(0.6 * len(set(wanted))):
                return 0.0, []
        picked = {best}
        if question.lower().lstrip().startswith("why"):
            reason = self._reason(best)
            if reason is not None:
                picked.add(reason)
        else:
            for score, i in scored[1:limit]:
                if score >= scored[0][0] * 0.6:
                    picked.add(i)
        return scored[0][0], [_balanced(self.sentences[i]) for i in sorted(picked)]

    def _acts(self, i: int, focus_words: set[str]) -> bool:
        """Whether a focus word is followed, within two words, by a verb in sentence ``i``."""
        if not focus_words:
            return False
        _lems, tags = self.lemmas[i], self.pos[i]
        forms = [w.lower() for w in _WORD.findall(self.sentences[i])]
        for k, form in enumerate(forms[:len(tags)]):
            if form in focus_words and any(t == "VERB" for t in tags[k + 1:k + 3]):
                return True
        return False

    def _mentions(self, focus_words: set[str]) -> list[int]:
        """Per sentence: 2 when it names the focus, 1 when a pronoun may mean it (the focus
        was named in the sentence before or this one continues its paragraph), else 0."""
        out = []
        active = False
        for sent in self.sentences:
            low = {w.lower() for w in _WORD.findall(sent)}
            if focus_words and focus_words & low:
                out.append(2)
                active = True
            elif active and low & set(_PRONOUNS):
                out.append(1)
            else:
                active = False
                out.append(0)
        return out

    def _why_bonus(self, i: int, wanted: set[str]) -> float:
        """How much sentence ``i`` looks like the cause of what a why-question asks about:
        it holds an asked word with a cause clause after it ("she began to cry, because she
        was cold": +1.5), and not where the effect has ended ("Pip stopped crying": -1.5)."""
        lems = self.lemmas[i]
        at = [k for k, lem in enumerate(lems) if lem in wanted]
        if not at:
            return 0.0
        forms = [w.lower() for w in _WORD.findall(self.sentences[i])]
        if all(any(f in _ENDED for f in forms[max(0, k - 2):k]) for k in at):
            return -1.5
        m = _CAUSE_CLAUSE.search(self.sentences[i])
        if m is not None and len(_WORD.findall(self.sentences[i][:m.start()])) >= min(at):
            return 1.5
        return 0.0

    def _reason(self, i: int) -> int | None:
        """The sentence next to ``i`` that gives a reason, when ``i`` itself does not."""
        if _CAUSE.search(self.sentences[i]) and re.search(r"\b(because|so|since|when)\b", self.sentences[i], re.IGNORECASE):
            return None
        for j in (i - 1, i + 1):
            if 0 <= j < len(self.sentences) and re.search(r"\b(because|so|since|when)\b", self.sentences[j], re.IGNORECASE):
                return j
        return i - 1 if i > 0 else None

    def gender(self, name_words: Sequence[str]) -> str:
        """"m", "f" or "" for a character, from the pronouns after its name in the story and
        the words of its name ("the Queen" is "f")."""
        words = {w.lower() for w in name_words}
        if words & _FEMALE:
            return "f"
        if words & _MALE:
            return "m"
        votes: Counter = Counter()
        for i, sent in enumerate(self.sentences):
            tokens = [w.lower() for w in _WORD.findall(sent)]
            if not words & set(tokens):
                continue
            at = tokens.index(next(t for t in tokens if t in words))
            after = tokens[at + 1:]
            # The name as the sentence's subject ("Old Bram shook his head") says most: its
            # pronoun in the same sentence counts three times. Elsewhere the next pronoun may
            # be another character's ("the daughter of Old Bram. Every day she swept").
            subject = at <= 1 or tokens[at - 1] in ("and", "said", "asked", "cried")
            weight = 3 if subject else 1
            if not subject and i + 1 < len(self.sentences):
                after += [w.lower() for w in _WORD.findall(self.sentences[i + 1])][:6]
            for t in after:
                if _PRONOUNS.get(t) in ("m", "f"):
                    votes[_PRONOUNS[t]] += weight
                    break
        return votes.most_common(1)[0][0] if votes else ""

    # -- storage --------------------------------------------------------------------------
    def to_json(self) -> dict:
        data = asdict(self)
        data.pop("_forms", None)
        return data

    @classmethod
    def from_json(cls, data: dict) -> StoryProfile:
        data = {k: v for k, v in data.items() if not k.startswith("_")}
        return cls(**data)


def _balanced(sentence: str) -> str:
    """A sentence cut out of dialogue without a lone quotation mark at either end."""
    s = sentence.strip()
    if s.count('"') % 2:
        s = s[1:] if s.startswith('"') else s[:-1] if s.endswith('"') else s + '"'  # close a quote opened inside
    return s.strip()


def text_hash(text: str) -> str:
    return hashlib.sha1(" ".join(text.split()).encode("utf-8")).hexdigest()[:16]


def builtin_profile_dir() -> Path:
    from narrob_agent.paths import builtin_kb_dir

    return builtin_kb_dir() / "stories" / "profiles"


def build_profile(name: str, title: str, text: str, annotator) -> StoryProfile:
    """A profile from the annotator's sentences (spaCy tokens, moods, gestures)."""
    from narrob_agent.narrate import StoryDoc

    doc = annotator.annotate_doc(StoryDoc(text=text, name=name))
    sentences, lemmas, pos, moods, scores, gestures = [], [], [], [], [], []
    for ann in doc.annotations():
        if title and ann.index == 0 and ann.text.strip() == title.strip():
            continue  # the title line is not a sentence of the story
        sentences.append(ann.text)
        toks = [t for t in ann.sentence.tokens if re.match(r"[A-Za-z]", t.text)]
        lemmas.append([(t.lemma or t.text).lower() for t in toks])
        pos.append([t.pos for t in toks])
        moods.append(ann.mood.emotion)
        scores.append({k: round(float(v), 4) for k, v in ann.mood.scores.items()})
        gestures.append([g.gesture for g in ann.gestures])
    return StoryProfile(name, title, sentences, lemmas, pos, moods, scores, gestures, text_hash(text))


class Profiles:
    """Profiles of a knowledge base's stories, built once per story text and cached.

    ``story_text(name) -> text`` and ``annotator()`` come from the caller (the dialogue's
    queries); the annotator is only built when a story has no cached profile.
    """

    def __init__(self, story_text: Callable[[str], str], annotator: Callable[[], object] | None,
                 cache: Path | None = None):
        self._text = story_text
        self._annotator_factory = annotator
        self._annotator: object | None = None
        self._cache = cache
        self._profiles: dict[str, StoryProfile | None] = {}

    def get(self, name: str, title: str) -> StoryProfile | None:
        if name in self._profiles:
            return self._profiles[name]
        profile = None
        try:
            text = self._text(name)
        except (NarrobError, OSError) as exc:  # a story without its text has no profile; say why
            log.warning("no text for story %s: %s", name, exc)
            self._profiles[name] = None
            return None
        digest = text_hash(text)
        for folder in (builtin_profile_dir(), self._cache):
            if folder is None:
                continue
            path = folder / f"{name}.json"
            if path.is_file():
                try:
                    data = json.loads(path.read_text(encoding="utf-8"))
                    if data.get("text_hash") == digest and data.get("version") == VERSION:
                        profile = StoryProfile.from_json(data)
                        break
                except (ValueError, TypeError, OSError) as exc:
                    log.warning("%s: unreadable story profile (%s); rebuilding it", path, exc)
        if profile is None and self._annotator_factory is not None:
            if self._annotator is None:
                self._annotator = self._annotator_factory()
            profile = build_profile(name, title, text, self._annotator)
            if self._cache is not None:
                self._cache.mkdir(parents=True, exist_ok=True)
                atomic_write_text(self._cache / f"{name}.json", json.dumps(profile.to_json()))
        self._profiles[name] = profile
        return profile


def write_builtin_profiles() -> list[Path]:
    """Rebuild the shipped profiles of the built-in stories (run after changing a story)."""
    import tempfile

    from narrob_agent.narrate import Annotator
    from narrob_agent.ontology import open_kb

    with tempfile.TemporaryDirectory() as tmp:
        kb = open_kb(Path(tmp) / "kb")
        annotator = Annotator(kb.labels())
        out = builtin_profile_dir()
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for story in kb.stories():
            profile = build_profile(story.name, story.label, kb.story_text(story.name), annotator)
            path = out / f"{story.name}.json"
            atomic_write_text(path, json.dumps(profile.to_json(), ensure_ascii=False) + "\n")
            paths.append(path)
        return paths


__all__ = [
    "WORDS_PER_MINUTE",
    "Profiles",
    "StoryProfile",
    "build_profile",
    "text_hash",
    "write_builtin_profiles",
]
