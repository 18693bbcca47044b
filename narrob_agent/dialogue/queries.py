"""The named, read-only queries that S-AIML's ``<query>`` tag runs.

Each query takes its parameters as bound values (the stars and predicates of a turn) and
hands them to the knowledge base's own methods or named SPARQL queries; no query text is
ever built from what a user said. WordNet glosses answer what the ontology does not know.

:data:`QUERIES` is the registry the compiler checks ``<query name=...>`` against (name ->
parameter names); :class:`KBQueries` runs them against a ``KnowledgeBase``.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable

from narrob_agent.dialogue.storyqa import states_cause
from narrob_agent.errors import NarrobError

log = logging.getLogger(__name__)

#: query name -> its parameter names. ``kb:NAME`` runs the knowledge base's named query NAME
#: (see :func:`query_names`).
QUERIES: dict[str, tuple[str, ...]] = {
    "stories": (),
    "story": ("title",),
    "first_story": (),
    "gestures": (),
    "gesture": ("label",),
    "gesture_labels": ("name",),
    "gestures_for": ("text",),
    "gestures_for_emotion": ("emotion",),
    "concept": ("text",),
    "concept_label": ("text",),
    "concept_kind": ("text",),
    "concept_story": ("text",),
    "related": ("text",),
    "events": ("text",),
    "about": ("text",),
    "characters": ("story",),
    "places": ("story",),
    "objects": ("story",),
    "gloss": ("word",),
    # The understanding layer and answers from the story itself (storyqa.py).
    "lexicon": (),
    "user_name": ("text",),
    "story_answer": ("question", "story"),
    "story_like": ("text",),
    "story_length": ("story",),
    "story_mood": ("story",),
    "story_extreme": ("which",),
    "story_gestures": ("story",),
    "gesture_stories": ("gesture",),
    "story_summary": ("story",),
    "story_moral": ("story",),
    "gesture_label": ("label",),
    "label_taken": ("label", "gesture"),
    "has_label": ("label", "gesture"),
    "new_gesture_name": ("label",),
    # A character's age and trade, from what the story and the ontology say of it.
    "character_age": ("text",),
    "character_role": ("text", "asked"),
    "character_feelings": ("text", "question"),
}

_VALENCE: dict[str, float] = {}


def _valence(word: str) -> float:
    """A word's feeling (VADER's lexicon valence, -4..4; 0 for a word that is no feeling)."""
    if not _VALENCE:
        try:
            from vaderSentiment.vaderSentiment import SentimentIntensityAnalyzer
        except ImportError:  # no lexicon: no word is a feeling
            _VALENCE[""] = 0.0
        else:
            _VALENCE.update(SentimentIntensityAnalyzer().lexicon)
    return float(_VALENCE.get(word.lower(), 0.0))


def query_names() -> dict[str, tuple[str, ...]]:
    """:data:`QUERIES` plus the knowledge base's named queries as ``kb:NAME``."""
    from narrob_agent.ontology.queries import NAMED

    return {**QUERIES, **{f"kb:{name}": params for name, (params, _text) in NAMED.items()}}


_ARTICLES = re.compile(r"^(?:the|a|an|this|that|these|those|your|my|our|his|her|their)\s+", re.IGNORECASE)
_MAX_ROWS = 50
#: Which concept a few words mean first: a character, place or thing before an event, and an
#: event before a whole story.
_KIND_RANK = {"Character": 0, "Place": 0, "Object": 0, "Event": 1, "Story": 2}
#: Whose description a phrase most likely names: "the silver bell" is a thing the red ribbon
#: carries before it is part of Milo's portrait.
_DESCRIBED_RANK = {"Object": 0, "Place": 1, "Character": 2, "Event": 3, "Story": 4}
_WORD_RE = re.compile(r"[^\W_]+(?:'[^\W_]+)*")


def _words(text: str) -> list[str]:
    """Case-folded words without possessives: "the Cobbler's shop" -> [the, cobbler, shop]
    (the dialogue's normaliser drops the 's too)."""
    return [re.sub(r"'s$", "", w) for w in _WORD_RE.findall(text.casefold().replace("\u2019", "'"))]


def strip_article(text: str) -> str:
    """``the glass slipper`` -> ``glass slipper`` (repeatedly: "the the" is still a user)."""
    text = " ".join(text.split())
    while True:
        new = _ARTICLES.sub("", text)
        if new == text:
            return text
        text = new


def _label(item) -> str:
    for attr in ("label", "title"):
        value = getattr(item, attr, None)
        if value:
            return str(value)
    return str(getattr(item, "name", item))


#: Words that name no story in a request for one ("the storm one", "the story about ...").
_TITLE_FILLER = frozenset(["a", "an", "the", "one", "story", "tale", "about", "of", "please", "that", "with", "again", "once", "more", "now"])
#: Words that name no concept when a question mentions one ("where did Milo go?").
_NOT_CONCEPT = frozenset(["a", "an", "the", "this", "that", "these", "those", "of", "in", "on", "at", "to", "for", "with", "from", "by", "and", "or", "who", "what", "where", "when", "why", "how", "which", "is", "are", "was", "were", "be", "been", "do", "does", "did", "has", "have", "had", "can", "could", "will", "would", "shall", "should", "may", "might", "must", "i", "you", "he", "she", "it", "we", "they", "me", "him", "her", "us", "them", "my", "your", "his", "its", "our", "their", "go", "went", "goes", "get", "got", "story", "stories", "one", "old", "little", "small", "big"])



# -- choosing a story by what it is like -------------------------------------------------
#: Words that ask for a story by its mood.
MOOD_WORDS = {
    "sadness": "sad sadness unhappy crying cry tearful tragic",
    "joy": "happy joyful cheerful funny fun nice lovely jolly silly laugh glad kind",
    "fear": "scary frightening spooky fear afraid creepy exciting thrilling adventure",
    "anger": "angry anger",
    "surprise": "surprising surprise amazing magical",
    "disgust": "disgusting gross",
}
_MOOD_OF = {w: m for m, words in MOOD_WORDS.items() for w in words.split()}
#: Words that ask for a calm story (the least fear, anger and sadness).
_CALM = frozenset("calm gentle quiet peaceful relaxing soothing soft sleepy cosy cozy restful".split())
_MOOD_ADJ = {"sadness": "sad", "joy": "happy", "fear": "scary", "anger": "angry", "surprise": "surprising",
             "disgust": "disgusting", "neutral": "calm"}
#: How a person feels each emotion ("scary" is a story's, "afraid" a person's).
_FEEL_ADJ = {"sadness": "sad", "joy": "happy", "fear": "afraid", "anger": "angry", "surprise": "surprised",
             "disgust": "disgusted"}
_SHORT = frozenset(["short", "shortest", "quick", "quickest", "brief", "little", "small", "tiny", "young", "kids", "children", "child", "old", "olds", "toddler", "toddlers", "class"])
_LONG = frozenset(["long", "longest", "big", "biggest", "older"])
_LIKE_FILLER = frozenset(["a", "an", "the", "one", "ones", "story", "stories", "tale", "tales", "about", "with", "of", "for", "please", "me", "us", "something", "some", "any", "that", "is", "are", "has", "have", "there", "which", "your", "my", "our", "year", "years", "who", "where", "kind", "really", "very", "bit", "in", "by", "and", "or", "to", "nice", "good",
                           "would", "be", "suit", "two", "three", "four", "five", "six", "seven", "eight",
                           "nine", "ten"])
#: Words around a gesture's label that name no gesture ("the waving one", "nod your head").
_GESTURE_FRAME = frozenset("one thing move motion sign movement your my his her their the a an with head hand "
                           "hands arm arms please".split())
#: Words that say how old someone is ("the old king", "a small girl").
_AGE_WORDS = frozenset(["old", "young", "little", "small", "tiny", "elderly", "aged", "ancient", "baby", "infant",
                        "teenage", "grown"])
_TITLES = frozenset(["the", "old", "grandma", "grandpa", "king", "queen", "princess", "prince", "mr", "mrs", "sir", "lady", "lord"])
_ANIMALS = frozenset(["animal", "animals", "pet", "pets", "creature", "creatures"])


class KBQueries:
    """Runs :data:`QUERIES` against a knowledge base (and WordNet for ``gloss``).

    ``kb`` needs the KnowledgeBase methods used here (``gestures``, ``find``, ``concept``,
    ``concepts``, ``stories``); ``wordnet`` is a WordNet reader or a callable giving one
    (None: glosses are not looked up).
    """

    names = QUERIES

    def __init__(self, kb, wordnet: Callable | object | None = None):
        self.kb = kb
        self._wordnet = wordnet
        self._has_cache: dict[tuple[str, str, str], float] = {}
        self._all_concepts: list | None = None  # the story domain, read once (the dialogue never changes it)
        self._by_key: dict[str, object] = {}
        self._heads: dict[str, list] = {}
        self._label_words: dict[str, list[str]] = {}
        self._description_words: dict[str, str] = {}
        self._mention: dict[str, tuple[list[str], list[str]]] = {}
        self._profiles = None

    def _concepts(self) -> list:
        """Every story concept, read once, with lookups by name and label and by the last
        word of each label (what :meth:`_mentioned` matches)."""
        if self._all_concepts is None:
            concepts = list(self.kb.concepts())
            by_key = {" ".join(c.name.split()).lower(): c for c in concepts}
            by_key.update({" ".join(c.label.split()).lower(): c for c in concepts})  # a label wins, as in kb.concept
            heads: dict[str, list] = {}
            mention: dict[str, tuple[list[str], list[str]]] = {}
            for c in concepts:
                label = [w for w in _words(c.label) if w not in _NOT_CONCEPT]
                name = [w for w in _words(re.sub(r"(?<=[a-z])(?=[A-Z])", " ", c.name)) if w not in _NOT_CONCEPT]
                mention[c.name] = (label, name)
                if label:
                    heads.setdefault(label[-1], []).append(c)
            self._by_key, self._heads, self._mention = by_key, heads, mention
            # Each concept's label words (without articles) and description as " w1 w2 ... ".
            self._label_words = {c.name: _words(strip_article(c.label)) for c in concepts}
            self._description_words = {c.name: f" {' '.join(_words(c.description or ''))} " for c in concepts}
            self._all_concepts = concepts
        return self._all_concepts

    def _lookup(self, text):
        """The concept whose name or label is ``text`` (case-insensitive), or None."""
        if self.kb is None:
            return None
        self._concepts()
        return self._by_key.get(" ".join(str(text).split()).lower())

    def __call__(self, name: str, params: dict) -> list[str]:
        if name.startswith("kb:"):
            # The knowledge base's own named queries; it binds the parameters itself.
            rows = self.kb.run_query(name[3:], **{k: str(v) for k, v in params.items()})
            return [" ".join(str(x) for x in row) for row in rows][:_MAX_ROWS]
        if name not in QUERIES:
            raise KeyError(f"unknown query {name!r}")
        handler = getattr(self, f"q_{name}")
        rows = handler(**{k: str(params.get(k, "")) for k in QUERIES[name]})
        # The lexicon is read by the understanding layer, not said: it is never cut short.
        return [str(r) for r in rows][:None if name == "lexicon" else _MAX_ROWS]

    def prepare(self) -> None:
        """Load what the queries load on first use: WordNet, and every story's profile (a
        story without a cached one is annotated now, not when a user first asks about it)."""
        wn = self._wn()
        if wn is not None:
            wn.synsets("castle")
        for story in self._stories():
            self._profiles_get(story)

    # -- stories --------------------------------------------------------------------------
    def _stories(self):
        return [c for c in self._concepts() if c.kind == "Story"] if self.kb is not None else []

    def q_stories(self):
        return [_label(s) for s in self._stories()]

    def q_first_story(self):
        stories = self._stories()
        return [str(getattr(stories[0], "name", stories[0]))] if stories else []

    def q_story(self, title):
        from narrob_agent.ontology.stories import match_story  # the one story look-up

        found = match_story(self._stories(), title)
        return [str(found.name)] if found is not None else []

    # -- gestures -------------------------------------------------------------------------
    def q_gestures(self):
        if self.kb is None:
            return []
        return [g.labels[0] if g.labels else g.name for g in self.kb.gestures()]

    def q_gesture(self, label):
        found = self._gesture_match(label)
        return [found[0]] if found else []

    def _gesture_match(self, label) -> tuple[str, str] | None:
        """(the gesture's name, the words that matched one of its labels or lemmas)."""
        if self.kb is None:
            return None
        words = strip_article(label).lower().split()
        # "the gesture cry", "the cry gesture": the word gesture names no gesture.
        while words and words[0] == "gesture":
            words = strip_article(" ".join(words[1:])).split()
        while words and words[-1] == "gesture":
            words = words[:-1]
        while words and words[0] in ("of", "for", "gesture"):  # "the gesture of bowing"
            words = strip_article(" ".join(words[1:])).split()
        text = " ".join(words)
        if not text:
            return None
        for key in ("label", "lemma"):
            found = self.kb.find(**{key: text})
            if found:
                return found[0].name, text
        try:  # a gesture's own name ("WaveGesture")
            return self.kb.gesture(text).name, text
        except NarrobError:
            pass
        # An inflected or derived form of a label ("bowing", "the waving one", "nodding
        # thing", "nod your head"): each word's WordNet lemma, without the words that only
        # frame it.
        wn = self._wn()
        content = [w for w in words if w not in _GESTURE_FRAME]
        if wn is None or not content or content == words and len(words) == 1 and wn.morphy(words[0], "v") == words[0]:
            return None
        lemmas = [wn.morphy(w, "v") or wn.morphy(w, "n") or w for w in content]
        for text in dict.fromkeys((" ".join(lemmas), " ".join(content))):
            for key in ("label", "lemma"):
                found = self.kb.find(**{key: text})
                if found:
                    return found[0].name, text
        return None

    def q_gesture_labels(self, name):
        if self.kb is None:
            return []
        try:
            gesture = self.kb.gesture(name)
        except NarrobError:  # an unknown name is an empty answer here, not a failure
            return []
        return list(gesture.labels) if gesture is not None else []

    def q_gestures_for(self, text):
        """Gestures the ontology suggests for a story concept ("the storm" -> ThunderGesture)."""
        c = self._concept(text)
        if c is None:
            return []
        return [self._gesture_label(row[0]) for row in self.kb.run_query("gestures_suggested_by", concept=c.name)]

    def _gesture_label(self, name: str) -> str:
        labels = self.kb.gesture(name).labels
        return labels[0] if labels else name

    def q_gestures_for_emotion(self, emotion):
        if self.kb is None:
            return []
        try:
            return [g.labels[0] if g.labels else g.name for g in self.kb.find(emotion=emotion.strip().lower())]
        except NarrobError:  # not an emotion the ontology knows
            return []

    # -- concepts -------------------------------------------------------------------------
    def _concept(self, text):
        """The concept a user means: its label or name, with or without articles; else the
        one concept whose label holds all the words; with "the", the best of several such
        concepts (characters, places and things before events and stories, then the fewest
        other words: "the castle" -> "Greywater Castle", not "The Storm at Greywater Castle");
        else the story the words name ("the kitten story"); else, for two words or more not
        after "a" or "an", the one thing whose description holds them ("the silver bell",
        "Milo's ribbon" -> "the red ribbon")."""
        if self.kb is None:
            return None
        bare = strip_article(text)
        if not bare:
            return None
        for candidate in (text, bare, f"the {bare}"):
            found = self._lookup(candidate)
            if found is not None:
                return found
        self._concepts()
        want = _words(bare)
        if not want:
            return None
        if {"story", "tale"} & set(want):  # "the kitten story" is the story, not Milo the kitten
            story = self.q_story(text)
            if story:
                return self._lookup(story[0])
        exact = [c for c in self._all_concepts if self._label_words[c.name] == want]
        if exact:
            return exact[0]
        partial = []
        for c in self._all_concepts:
            label = self._label_words[c.name]
            if set(want) <= set(label):
                partial.append((_KIND_RANK.get(c.kind, 1), len(label) - len(want), c))
        # "the castle" means one thing of the stories; a bare "castle" or "a kitten" is the
        # general word while several labels hold it (WordNet's gloss answers it).
        definite = re.match(r"(?i)the\s", text.strip()) is not None
        if len(partial) == 1:
            return partial[0][2]
        if partial and definite:
            partial.sort(key=lambda t: t[:2])
            if partial[0][:2] != partial[1][:2]:
                return partial[0][2]
        if partial:
            return None
        story = self.q_story(text)  # "the kitten story" -> The Kitten Who Got Lost
        if story:
            return self._lookup(story[0])
        if not re.match(r"(?i)an?\s", text.strip()) and len(want) >= 2:  # not "a silver bell"
            phrase = f" {' '.join(want)} "
            hits = sorted(((_DESCRIBED_RANK.get(c.kind, 5), c.name, c) for c in self._all_concepts
                           if phrase in self._description_words[c.name]),
                          key=lambda t: t[:2])
            if hits and (len(hits) == 1 or hits[0][0] != hits[1][0]):
                return hits[0][2]
        return None

    def q_concept(self, text):
        c = self._concept(text)
        return [c.description] if c is not None and c.description else []

    def q_concept_label(self, text):
        c = self._concept(text)
        return [c.label] if c is not None else []

    def q_concept_kind(self, text):
        c = self._concept(text)
        return [c.kind.lower()] if c is not None else []

    def q_concept_story(self, text):
        c = self._concept(text)
        if c is None or not c.story:
            return []
        story = self._lookup(c.story)
        return [story.label if story is not None else c.story]

    def q_related(self, text):
        c = self._concept(text)
        if c is None:
            return []
        out = []
        for name in c.related:
            other = self._lookup(name)
            out.append(other.label if other is not None else name)
        return out

    def q_events(self, text):
        """What happens in a story, or to a character, place or thing: the descriptions of
        its events in the story's order, as one text ("what happened to Milo?")."""
        c = self._concept(text)
        if c is None:
            return []
        if c.kind == "Event":
            events = [c]
        else:
            story = c if c.kind == "Story" else (self._lookup(c.story) if c.story else None)
            order = list(story.related) if story is not None else list(c.related)
            events = [e for e in (self._lookup(n) for n in order) if e is not None and e.kind == "Event"]
            if c.kind != "Story":
                events = [e for e in events if e.name in c.related or c.name in e.related]
        texts = [e.description.strip() for e in events if e.description and e.description.strip()]
        return [" ".join(t if t.endswith((".", "!", "?")) else t + "." for t in texts)] if texts else []

    def _mentioned(self, text):
        """The story concept a question mentions somewhere ("who rings the bell?" -> the golden
        bell): all the words of its name or of its label, or its label's last word when no
        other concept ends with that word; characters, places and things first, then the
        most words, then the last named in the sentence."""
        if self.kb is None:
            return None
        self._concepts()
        heads = self._heads
        said = _words(text)
        where = {w: i for i, w in reversed(list(enumerate(said)))}
        best = None
        for c in self._all_concepts:
            label, name = self._mention[c.name]
            for words in (label, name):
                if words and all(w in where for w in words):
                    break
            else:
                words = label[-1:] if label and label[-1] in where and len(
                    [o for o in heads[label[-1]] if _KIND_RANK.get(o.kind, 1) == _KIND_RANK.get(c.kind, 1)]) == 1 else []
            if not words:
                continue
            # The last one named wins a tie: in "Milo's ribbon" the ribbon is asked about.
            key = (_KIND_RANK.get(c.kind, 1), -len(words), -max(where[w] for w in words))
            if best is None or key < best[0]:
                best = (key, c)
        return best[1] if best is not None else None

    def q_about(self, text):
        """What the robot can say about the concept a question mentions: its description,
        then what happens to it (one row), or nothing when the question names none."""
        c = self._mentioned(text)
        if c is None:
            return []
        said = f"{c.label[:1].upper()}{c.label[1:]}: {c.description.strip()}" if c.description else c.label
        if not said.endswith((".", "!", "?")):
            said += "."
        events = self.q_events(c.name) if c.kind != "Event" else []
        return [f"{said} {events[0]}" if events else said]

    def _kind(self, kind, story):
        if self.kb is None:
            return []
        want = strip_article(story).casefold()
        # "the kitten story", "the storm one": the story as a request for it would find it.
        chosen = self.q_story(story) if want else []
        rows = []
        for c in (c for c in self._concepts() if c.kind == kind):
            if chosen:
                if str(c.story) != chosen[0]:
                    continue
            elif want:
                parent = self._lookup(c.story) if c.story else None
                names = {str(c.story).casefold()} | ({parent.label.casefold()} if parent else set())
                if not any(want == n or want in n for n in names):
                    continue
            rows.append(c.label)
        return rows

    def q_characters(self, story):
        return self._kind("Character", story)

    def q_places(self, story):
        return self._kind("Place", story)

    def q_objects(self, story):
        return self._kind("Object", story)

    # -- WordNet --------------------------------------------------------------------------
    def q_gloss(self, word):
        if self._wordnet is None:
            return []
        try:
            wn = self._wordnet() if callable(self._wordnet) and not hasattr(self._wordnet, "synsets") \
                else self._wordnet
        except NarrobError as exc:  # WordNet not set up: no gloss, and say why in the log
            log.warning("no WordNet for glosses: %s", exc)
            return []
        words = strip_article(word).lower().split()
        if not words or len(words) > 4:
            return []
        # The phrase itself, or the head of a short one ("magic shoe" -> shoe); the last word
        # of a longer one is seldom what was asked ("the weather like today" is not "today").
        for candidate in ("_".join(words), *(words[-1:] if len(words) <= 2 else ())):
            synsets = wn.synsets(candidate)
            if synsets:
                return [synsets[0].definition()]
        return []

    # -- the story itself: answers and properties (storyqa.py) --------------------------
    def _story_profiles(self):
        """The stories' profiles (storyqa.Profiles), made on first use."""
        if self._profiles is None:
            from narrob_agent.dialogue.storyqa import Profiles
            from narrob_agent.paths import cache_dir

            kb = self.kb

            def annotator():
                from narrob_agent.narrate import Annotator

                return Annotator(kb.labels())

            self._profiles = Profiles(kb.story_text, annotator, cache_dir() / "story-profiles")
        return self._profiles

    def _profile(self, story):
        """The profile of the story ``story`` names (title, name, "the storm one")."""
        if self.kb is None or not str(story).strip():
            return None, None
        found = self._lookup(story)
        if found is None or found.kind != "Story":
            names = self.q_story(story)
            found = self._lookup(names[0]) if names else None
        if found is None or found.kind != "Story":
            return None, None
        return found, self._profiles_get(found)

    def _profiles_get(self, story):
        """The profile of a story concept, or None."""
        return self._story_profiles().get(story.name, story.label)

    # -- a character's age and trade ---------------------------------------------------------
    def _character(self, text):
        """The character a question's words name (its label, else the one it mentions)."""
        c = self._concept(text)
        if c is None or c.kind != "Character":
            c = self._mentioned(text)
        return c if c is not None and c.kind == "Character" else None

    def _pronoun(self, c) -> tuple[str, str]:
        """(subject, object) pronouns of a character, from the story's parse."""
        story = self._lookup(c.story) if c.story else None
        prof = self._profiles_get(story) if story is not None else None
        gender = prof.gender(re.findall(r"[A-Za-z]+", c.label)) if prof is not None else ""
        return {"f": ("she", "her"), "m": ("he", "him")}.get(gender, ("it", "it"))

    def _kinds(self, c) -> list[str]:
        """What a character is, most telling first: a title before its name ("King Aldric"),
        a lower-case noun of its label ("Tomas the guard"), the head of its description's
        first phrase ("The cobbler, Mira's father, ..." -> cobbler)."""
        out: list[str] = []
        label = re.findall(r"[A-Za-z]+", c.label)
        for i, w in enumerate(label):
            low = w.lower()
            if low in _NOT_CONCEPT or low == "the":
                continue
            if w.islower() or (i == 0 and len(label) > 1 and low in _TITLES):
                out.append(low)
        first = re.split(r"[;,]| who | which | with | in | of | that | whose ", f" {c.description or ''} ")[0]
        words = [w for w in _words(first) if w not in _NOT_CONCEPT and not w.endswith("'s")]
        wn = self._wn()
        nouns = [w for w in words if wn is None or wn.synsets(w, "n")]
        if nouns and nouns[-1] not in out:
            out.append(nouns[-1])
        return out

    def _first_sense_up(self, word: str) -> set[str]:
        wn = self._wn()
        if wn is None:
            return set()
        # Its first two senses: "queen" is first the insect's, then a woman's rank.
        senses = wn.synsets(word, "n")[:2]
        return {s.name().split(".")[0] for s in senses for s in [s, *s.closure(lambda x: x.hypernyms())]}

    def q_character_age(self, text):
        """How old a character is: an age the story gives ("seven years old" in a sentence
        naming it), else what its label and description say of its age ("the old king", "a
        small girl"), else that the story does not say."""
        c = self._character(text)
        if c is None:
            return []
        subject, _obj = self._pronoun(c)
        name = c.label[:1].upper() + c.label[1:]
        story = self._lookup(c.story) if c.story else None
        prof = self._profiles_get(story) if story is not None else None
        names = [w for w in re.findall(r"[A-Za-z]+", c.label) if w[:1].isupper() and w.lower() not in _TITLES] or \
            [w for w in re.findall(r"[A-Za-z]+", c.label) if w.lower() != "the"][-1:]
        for sentence in (prof.sentences if prof is not None else []):
            if any(re.search(rf"\b{re.escape(n)}\b", sentence, re.IGNORECASE) for n in names):
                m = re.search(r"\b(\d+|[a-z]+(?:-[a-z]+)?) years? old\b", sentence, re.IGNORECASE)
                if m is not None:
                    return [f"{name} is {m.group(1)} years old: {sentence.strip()}"]
        said = _words(f"{c.label} {re.split(r'[;]| who | which | with ', c.description or '')[0]}")
        age = next((w for w in said if w in _AGE_WORDS), "")
        kinds = self._kinds(c)
        kind = kinds[-1] if kinds else ""
        if not age and kind:
            wn = self._wn()
            gloss = set(_words(wn.synsets(kind, "n")[0].definition())) if wn is not None and wn.synsets(kind, "n") else set()
            age = next((w for w in ("young", "old", "baby", "child") if w in gloss), "")
            if not age and "grandparent" in self._first_sense_up(kind):
                return [f"The story does not say how old {c.label} is, but {subject} is a {kind}, so not young."]
            if age:
                return [f"The story does not say how old {c.label} is, but {subject} is a {kind}, and that is {age}."]
        if age and kind:
            article = "an" if age[0] in "aeiou" else "a"
            return [f"The story does not say how old {c.label} is, but {subject} is {article} {age} {kind}."]
        return [f"The story does not say how old {c.label} is."]

    def q_character_feelings(self, text, question):
        """How a character feels in its story, from the moods the annotator gave the sentences
        that name it: at the moment ``question`` asks about ("when Milo is lost") when a
        sentence answers it with a mood, else each mood in the story's order with its first
        sentence."""
        c = self._character(text)
        if c is None:
            return []
        story = self._lookup(c.story) if c.story else None
        prof = self._profiles_get(story) if story is not None else None
        if prof is None:
            return []
        label_words = re.findall(r"[A-Za-z]+", c.label)
        names = [w for w in label_words if w[:1].isupper() and w.lower() not in _TITLES] or \
            [w for w in label_words if w.lower() != "the"][-1:]
        names += [w for w in label_words if w.lower() in _TITLES - {"the", "old"} and w not in names]
        pattern = re.compile(r"\b(?:" + "|".join(re.escape(n) for n in names) + r")\b", re.IGNORECASE)
        subject, _obj = self._pronoun(c)
        if str(question).strip():
            _score, said = prof.scored_answer(f"how does {c.label} feel {question}", names, exclude=label_words)
            for sentence in said:
                i = prof.sentences.index(sentence) if sentence in prof.sentences else -1
                if i >= 0 and prof.moods[i] not in ("", "neutral"):
                    return [f"{c.label} feels {_FEEL_ADJ.get(prof.moods[i], prof.moods[i])} then: "
                            f"{sentence.strip().rstrip('.')}"]
        seen: dict[str, str] = {}
        for sentence, mood in zip(prof.sentences, prof.moods):
            if mood not in ("", "neutral") and mood not in seen and pattern.search(sentence):
                seen[mood] = sentence.strip()
        if not seen:
            return [f"The story does not say much about how {c.label} feels"]
        parts = [f"{_FEEL_ADJ.get(m, m)} (\"{s}\")" for m, s in list(seen.items())[:3]]
        said = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and then " + parts[-1]
        return [f"In the story {c.label} feels {said}"]

    def q_character_role(self, text, asked):
        """What a character does for a living: its kind when that is a trade or a rank ("Old
        Bram is the cobbler, ..."), not a relative, a child or an animal. ``asked`` "job" (a
        question about work: said either way) or "do" ("what does X do": nothing when it has
        no trade, so its actions answer)."""
        c = self._character(text)
        if c is None:
            return []
        name = c.label[:1].upper() + c.label[1:]
        kinds = self._kinds(c)
        role = ""
        for kind in kinds:
            up = self._first_sense_up(kind)
            if "person" in up and not up & {"relative", "juvenile", "child", "female_child", "male_child", "adult"}:
                role = kind
                break
        description = (c.description or "").strip().rstrip(".")
        # "The cobbler, ..." said after "is": its article in lower case, a name as it is.
        said = re.sub(r"^(The|A|An) ", lambda m: m.group(1).lower() + " ", description)
        if role:
            if description and role in _words(re.split(r";| who | which ", description)[0]):
                return [f"{name} is {said}."]
            return [f"{name} is the {role}" + (f": {said}." if said else ".")]
        if str(asked).strip().lower() != "job":
            return []
        subject, _obj = self._pronoun(c)
        rest = f" {subject[:1].upper()}{subject[1:]} is {said}." if said else ""
        return [f"The story does not say that {c.label} has a job.{rest}"]

    def q_lexicon(self):
        if self.kb is None:
            return []
        rows = []
        titles = {s.name: s.label for s in self._stories()}
        for c in self._concepts():
            gender = ""
            if c.kind == "Character" and c.story:
                story = self._lookup(c.story)
                prof = self._profiles_get(story) if story is not None else None
                gender = prof.gender(re.findall(r"[A-Za-z]+", c.label)) if prof is not None else ""
            rows.append("\t".join((c.kind, c.label, titles.get(c.story or "", ""), gender)))
            if c.kind in ("Character", "Place", "Object") and (c.description or "").strip():
                # What the knowledge base says of it, for a user who names it by a
                # description ("the little cat": dialogue/describe.py).
                text = " ".join(c.description.replace("\t", " ").split())
                rows.append("\t".join(("Description", text, c.label, titles.get(c.story or "", ""))))
        for g in self.kb.gestures():
            for label in g.labels[:1]:
                rows.append(f"Gesture\t{label}\t{g.name}\t")
        return rows

    def q_user_name(self, text):
        from narrob_agent.dialogue.names import extract

        found = extract(text, introduced=False)
        return [found.name] if found is not None and found.name else []

    def q_story_answer(self, question, story):
        """The sentences of a story that answer ``question`` (about the character or thing
        it mentions); the story is the one named, else that character's."""
        focus = self._mentioned(question)
        chosen = None
        if focus is not None:
            chosen = focus if focus.kind == "Story" else (self._lookup(focus.story) if focus.story else None)
        if chosen is None and story.strip():
            chosen, _ = self._profile(story)
        # No story known: every story is searched ("what did the fisherman do?").
        candidates = [chosen] if chosen is not None else self._stories()
        focus_words: list[str] = []
        label_words: list[str] = []
        if focus is not None and focus.kind in ("Character", "Object", "Place"):
            label_words = re.findall(r"[A-Za-z]+", focus.label)
            # A character is found by its name ("Rowan"), not by its title ("Princess").
            focus_words = [w for w in label_words if w[:1].isupper() and w.lower() not in _TITLES] \
                if focus.kind == "Character" else []
            focus_words = focus_words or [w for w in label_words if w.lower() not in ("the", "a", "an")][-1:]
            if focus.kind == "Character":
                # The story may call it by its title ("the King" for King Aldric) when no other
                # character of the story has that title.
                others = [c for c in self._concepts() if c.kind == "Character" and c.story == focus.story and c != focus]
                focus_words += [w for w in label_words if w.lower() in _TITLES - {"the", "old"} and w not in focus_words
                                and not any(w.lower() in self._label_words[c.name] for c in others)]
        if focus is not None and focus.description and re.match(r"(?i)\s*why\b", question):
            # The ontology's description was written to say why ("the Queen, sad because she
            # lost her mother's silver shoe"): it answers when it has the question's words.
            names = {w for c in self._concepts() for w in self._label_words[c.name]}
            asked = {w for w in _words(question) if w not in _NOT_CONCEPT} - names
            if asked & set(_words(focus.description)):
                return self.q_about(question)
        best: tuple[float, list[str]] = (0.0, [])
        best_prof = None
        for candidate in candidates:
            prof = self._profiles_get(candidate)
            if prof is not None:
                scored = prof.scored_answer(question, focus_words, exclude=label_words)
                if scored[0] > best[0]:
                    best, best_prof = scored, prof
        if re.match(r"(?i)\s*why\b", question) and not (best[1] and states_cause(" ".join(best[1]))):
            # No sentence of the story says why: the cause the ontology gives, if any.
            cause = self._why_known(question, focus, chosen, best_prof, " ".join(best[1]))
            if cause:
                return [cause]
        return [" ".join(best[1])] if best[1] else []

    def _why_known(self, question, focus, story, prof, told=""):
        """The ontology's cause of what a why-question asks, when the story's sentences give
        none: an event of the story named by the question's words ("why did Milo get lost":
        the event "Milo gets lost"), else, for a feeling ("why did the Queen cry"), the
        focus's description when it says because ("sad because she lost ...")."""
        names = {w for c in self._concepts() for w in self._label_words[c.name] if c.kind != "Event"}
        wn = self._wn()

        def lemma(word: str) -> str:
            found = prof.lemma(word) if prof is not None else word
            if found == word and wn is not None:  # a form the story does not use ("gets")
                found = wn.morphy(word, "v") or word
            return found

        asked = {lemma(w) for w in _words(question)} - _NOT_CONCEPT - names
        if story is not None and asked:
            for name in story.related:
                event = self._lookup(name)
                if event is None or event.kind != "Event" or not event.description:
                    continue
                said = _words(event.label)
                words = {lemma(w) for w in said} - _NOT_CONCEPT - names
                # An event named by a clause (a verb said in its inflected form: "gets lost").
                if words and words <= asked and any(lemma(w) != w for w in said):
                    return event.description.strip()
        feeling = sum(_valence(w) for w in _words(question))
        if focus is not None and focus.description and re.search(r"(?i)\bbecause\b|\bso that\b", focus.description):
            tone = sum(_valence(w) for w in _words(re.split(r"(?i)\bbecause\b|\bso that\b", focus.description)[0]))
            if abs(feeling) >= 1.0 and tone * feeling >= 0:  # "sad because" answers "cry", not "smile"
                said = focus.description.strip()
                return f"{focus.label[:1].upper()}{focus.label[1:]}: {said}"
        if focus is not None and story is not None and abs(feeling) >= 1.0:
            # A feeling is caused by what happens to the character that feels the same way:
            # "why did Milo cry" -> the event "Milo gets lost".
            best = None
            for name in story.related:
                event = self._lookup(name)
                if event is None or event.kind != "Event" or not event.description or not (
                        event.name in focus.related or focus.name in event.related):
                    continue
                tone = sum(_valence(w) for w in _words(event.label))
                if tone * feeling > 0 and (best is None or abs(tone) > best[0]):
                    best = (abs(tone), event.description.strip())
            if best is not None:
                # The cause, then the moment the story tells it ("... Milo began to cry.").
                return f"{best[1]} {told}".strip() if told and told not in best[1] else best[1]
        return ""

    def q_story_like(self, text):
        """The story a description fits best ("sad", "a short one", "about a cat", "with a
        princess"), or nothing when no word of it says anything about the stories."""
        stories = self._stories()
        if not stories:
            return []
        words = [w for w in re.findall(r"[a-z]+", text.lower()) if w not in _LIKE_FILLER]
        if not words:
            return []
        profs = [(s, self._profiles_get(s)) for s in stories]
        profs = [(s, p) for s, p in profs if p is not None]
        if not profs:
            return []
        score = {s.name: 0.0 for s, _ in profs}
        hits = {s.name: 0 for s, _ in profs}  # how many of the words each story answers
        said = False
        for w in words:
            before = dict(score)
            if w in _CALM:
                # A calm story: the least of fear, anger and sadness over its sentences.
                upset = {s.name: sum(p.mood_means().get(m, 0.0) for m in ("fear", "anger", "sadness")) for s, p in profs}
                most = max(upset.values()) or 1.0
                for name, v in upset.items():
                    score[name] += 1.0 - v / most
                said = True
            elif w in _MOOD_OF:
                mood = _MOOD_OF[w]
                means = {s.name: p.mood_means().get(mood, 0.0) for s, p in profs}
                best = max(means.values())
                if best > 0:
                    for name, v in means.items():
                        score[name] += v / best
                    said = True
            elif w in _SHORT or w in _LONG:
                sizes = {s.name: p.n_sentences for s, p in profs}
                pick = (min if w in _SHORT else max)(sizes, key=lambda n: sizes[n])
                score[pick] += 1.0
                said = True
            else:
                for s, p in profs:
                    hit = self._story_has(s, p, w)
                    if hit:
                        score[s.name] += hit
                        said = True
            for name, value in score.items():
                if value > before[name]:
                    hits[name] += 1
        if not said:
            return []
        best = max(profs, key=lambda sp: (hits[sp[0].name], score[sp[0].name], -stories.index(sp[0])))
        # Every word must say something about the story chosen: "Snow White" is a title this
        # robot does not know, not a story with snow in it.
        return [best[0].name] if hits[best[0].name] == len(words) else []

    def _story_has(self, story, prof, word):
        """How strongly a story is about ``word``: 2 for a character, place or thing whose
        label or description holds it, 1 for a noun of the story, or a noun of it that
        WordNet says is a kind of ``word`` ("kitten" is an animal, a "cat" by its gloss)."""
        # Remembered per story and word: the WordNet closures cost 16-28 ms a turn, and the
        # story domain is read once (see _concepts).
        key = (story.name, story.label, word)
        cached = self._has_cache.get(key)
        if cached is None:
            cached = self._has_cache[key] = self._story_has_uncached(story, prof, word)
        return cached

    def _story_has_uncached(self, story, prof, word):
        singular = word[:-1] if word.endswith("s") and len(word) > 3 else word
        forms = {word, singular}
        for c in self._concepts():
            if c.story == story.name and c.kind in ("Character", "Place", "Object"):
                text = f"{c.label} {c.description}".lower()
                if forms & set(re.findall(r"[a-z]+", text)):
                    return 2.0
        nouns = prof.words()
        if forms & nouns or any(f in story.label.lower().split() for f in forms):
            return 1.0
        wn = self._wn()
        if wn is None:
            return 1.0 if singular in _ANIMALS and {"kitten", "owl", "dog", "cat"} & nouns else 0.0
        # WordNet only for the story's own characters, places and things and its title: "a
        # cat" finds the kitten ("young domestic cat"), "animals" the kitten and the owl.
        own = {w for c in self._concepts() if c.story == story.name and c.kind in ("Character", "Place", "Object")
               for w in re.findall(r"[a-z]+", c.label.lower())} | set(re.findall(r"[a-z]+", story.label.lower()))
        own = {w for w in own if w in nouns}
        characters = {w for c in self._concepts() if c.story == story.name and c.kind == "Character"
                      for w in re.findall(r"[a-z]+", c.label.lower())}
        try:
            targets = set(wn.synsets(singular, pos="n"))
            if not targets:
                return 0.0
            for noun in sorted(own):
                for syn in wn.synsets(noun, pos="n")[:1]:
                    # A kind of it ("kitten" is an animal), or a character whose word's
                    # gloss names it ("kitten": "young domestic cat").
                    if syn in targets or targets & set(syn.closure(lambda x: x.hypernyms())) or \
                            (noun in characters and singular in re.findall(r"[a-z]+", syn.definition().lower())):
                        return 1.0
        except (LookupError, OSError) as exc:  # WordNet half set up: no kinds, say why in the log
            log.warning("WordNet look-up failed: %s", exc)
        return 0.0

    def _wn(self):
        if self._wordnet is None:
            return None
        try:
            return self._wordnet() if callable(self._wordnet) and not hasattr(self._wordnet, "synsets") \
                else self._wordnet
        except NarrobError:
            return None

    def q_story_length(self, story):
        s, prof = self._profile(story)
        if prof is None:
            return []
        minutes = max(1, round(prof.minutes))
        return [(f"{s.label} has {prof.n_sentences} sentences; I tell it in about {minutes} "
                f"minute{'s' if minutes != 1 else ''}")]

    def q_story_mood(self, story):
        s, prof = self._profile(story)
        if prof is None:
            return []
        means = prof.mood_means()
        ranked = sorted((m for m in means if means[m] > 0), key=lambda m: -means[m])[:2]
        if not ranked:
            return [f"{s.label} is a calm story"]
        moods = " and ".join(_MOOD_ADJ.get(m, m) for m in ranked)
        return [f"{s.label} is mostly {moods} (its strongest emotion is {ranked[0]})"]

    def q_story_extreme(self, which):
        rows = [(s, self._profiles_get(s)) for s in self._stories()]
        rows = [(s, p) for s, p in rows if p is not None]
        if not rows:
            return []
        said = _words(which)
        mood = self._superlative_mood(said)
        if mood:
            # "the happiest", "the most frightening", "the least scary": by the stories' mean
            # score of that emotion over their sentences.
            least = "least" in said
            s, p = (min if least else max)(rows, key=lambda sp: sp[1].mood_means().get(mood, 0.0))
            at = next(i for i, w in enumerate(said) if w.endswith("est") or w in ("most", "least"))
            phrase = " ".join(said[at:at + (2 if said[at] in ("most", "least") else 1)])
            return [f"The {phrase} of my stories is {s.label}"]
        if not {"shortest", "longest", "short", "long", "max", "min"} & set(said):
            return []
        longest = which.strip().lower() in ("longest", "long", "max")
        s, p = (max if longest else min)(rows, key=lambda sp: sp[1].n_sentences)
        minutes = max(1, round(p.minutes))
        return [f"{s.label}, with {p.n_sentences} sentences (about {minutes} minute{'s' if minutes != 1 else ''})"]

    def _superlative_mood(self, words: list[str]) -> str:
        """The emotion a superlative asks about ("happiest", "most frightening", "least
        scary"), or ""."""
        wn = self._wn()
        for i, w in enumerate(words):
            base = ""
            if w.endswith("est") and wn is not None:
                base = wn.morphy(w, "a") or ""
            elif i > 0 and words[i - 1] in ("most", "least"):
                base = w
            if base and base in _MOOD_OF:
                return _MOOD_OF[base]
        return ""

    def q_story_gestures(self, story):
        _s, prof = self._profile(story)
        if prof is None:
            return []
        out = []
        for name in prof.gesture_names():
            try:
                out.append(self._gesture_label(name))
            except NarrobError:  # a gesture deleted since the story was annotated
                continue
        return out

    def q_gesture_stories(self, gesture):
        names = self.q_gesture(gesture)
        if not names:
            return []
        return [s.label for s in self._stories()
                if (p := self._profiles_get(s)) is not None and names[0] in p.gesture_names()]

    def q_story_summary(self, story):
        s, _prof = self._profile(story)
        if s is None:
            return []
        events = self.q_events(s.name)
        return [events[0] if events else s.description]

    def q_story_moral(self, story):
        s, prof = self._profile(story)
        if s is None:
            return []
        ending = prof.sentences[-1] if prof is not None and prof.sentences else ""
        return [f"{s.description.rstrip('.')}. It ends: {ending}".strip()]

    # -- gestures by dialog ------------------------------------------------------------------
    def q_gesture_label(self, label):
        """The label of the gesture ``label`` names, as the knowledge base spells it ("the cry
        gesture" -> "cry"), the first label when it was named otherwise."""
        found = self._gesture_match(label)
        if not found:
            return []
        labels = self.kb.gesture(found[0]).labels
        said = " ".join(w for w in strip_article(label).lower().split() if w != "gesture")
        for text in labels:
            if text.lower() in (said, found[1].lower()):  # as said, or its lemma ("waving" -> wave)
                return [text]
        return list(labels[:1])

    def q_label_taken(self, label, gesture):
        """The gestures other than ``gesture`` (a label or name) that already carry exactly
        this label; with ``gesture`` empty, every gesture that does."""
        if self.kb is None:
            return []
        text = " ".join(strip_article(label).split()).casefold()
        if not text:
            return []
        own = self.q_gesture(gesture) if gesture.strip() else []
        return [g.name for g in self.kb.gestures()
                if text in (t.casefold() for t in g.labels) and g.name not in own]

    def q_has_label(self, label, gesture):
        """``["yes"]`` when the gesture ``gesture`` names already has this label."""
        own = self.q_gesture(gesture)
        if not own:
            return []
        text = " ".join(strip_article(label).split()).casefold()
        return ["yes"] if text in (t.casefold() for t in self.kb.gesture(own[0]).labels) else []

    def q_new_gesture_name(self, label):
        """A gesture name for a label: "hi there" -> "HiThereGesture"."""
        words = re.findall(r"[A-Za-z0-9]+", label)
        return [("".join(w[:1].upper() + w[1:].lower() for w in words) + "Gesture")] if words else []
