"""The understanding layer between a user's sentence and S-AIML.

For each sentence it offers the engine *readings* to try in order, the lightest first, and
the engine keeps the first one a specific category understands:

0. a learner's grammar repaired, when a rule applies (each of the readings below of it first);
1. the sentence with chat-speak, contractions and repeated letters normalised, a name
   introduced ("my name is lily and im 6" -> "my name is Lily") and references resolved
   against the discourse memory ("what did she do?", "who is in it?", "and the owl?");
   then a character, place or thing named by a description replaced by its name ("who is
   the little cat?" -> "who is Milo the kitten?", describe.py);
2. the same without resolving (a pronoun that was no reference);
3. the spelling corrected against the robot's vocabulary, resolved, then not.

When none is understood, :meth:`Understanding.guess` gives the nearest intent (TF-IDF), and
:meth:`Understanding.remember` updates the discourse memory after the turn. Each part is its
own module (normalise, names, discourse, intents); this one only puts them in order.
"""

from __future__ import annotations

import logging
import re
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

from narrob_agent.dialogue import names as _names
from narrob_agent.dialogue.discourse import Discourse, Lexicon
from narrob_agent.dialogue.intents import Guess, IntentMatcher, read_intents
from narrob_agent.dialogue.normalise import Normaliser, learner
from narrob_agent.dialogue.describe import Describer, descriptions_of
from narrob_agent.dialogue.rephrase import Rephraser, load_wordnet

log = logging.getLogger(__name__)

#: A definite description starts so, or names a relation ("her father", "Rowan's dad", "the
#: father of Mira", "does Mira have a brother"): the only phrases describe.py looks at.
_DEFINITE = re.compile(r"\b(?:the|that|this|her|his)\b|\w's\b|\b(?:have|has|had|got) (?:a |an |any )?[a-z]+\??$",
                       re.IGNORECASE)

#: A question about what "that" / "this" / "it" (one, gesture, move) means.
_MEANING = re.compile(r"^(?:so |and |but |ok |okay )?(?:what|wat|wot|whats) (?:(?:does |do |did |is |s )?"
                      r"(?:that|this|it|thet|dat)(?: one| gesture| move| sign)? (?:mean|means|meaning)\b|"
                      r"(?:mean|means|meaning)(?: of)? (?:that|this|it)\b)", re.IGNORECASE)

#: The states where "it is Emma" or a bare "oliver" answers "what is your name?".
NAME_STATES = frozenset({"greeting", "asking_name"})


class Understanding:
    """Normaliser + names + discourse + intents (see the module docstring)."""

    def __init__(self, normaliser: Normaliser, discourse: Discourse | None = None,
                 intents: IntentMatcher | None = None, rephraser: Rephraser | None = None,
                 describer: Describer | None = None,
                 describe: Callable[[], Describer | None] | None = None):
        self.normaliser, self.discourse, self.intents = normaliser, discourse, intents
        self.rephraser, self._describer = rephraser, describer
        # Builds the describer when first needed (it reads WordNet: 2 s), or at prepare().
        self._describe = describe
        self._describe_lock = threading.Lock()

    @property
    def describer(self) -> Describer | None:
        if self._describe is not None:
            with self._describe_lock:
                if self._describe is not None:
                    self._describer, self._describe = self._describe(), None
        return self._describer

    def prepare(self) -> None:
        """Build what is built on first use (the describer and its WordNet look-ups), so that
        no turn waits for it (the service's answers run on its event loop)."""
        _ = self.describer

    @classmethod
    def build(cls, vocabulary: Iterable[str], lexicon: Iterable[tuple[str, str, str, str]] = (),
              intents_file: str | Path | None = None) -> Understanding:
        everything = list(lexicon)
        described = descriptions_of(everything)
        rows = [r for r in everything if r[0] != "Description"]
        normaliser = Normaliser(vocabulary, [r[1] for r in rows])
        discourse = Discourse(Lexicon(rows)) if rows else None
        matcher = None
        if intents_file is not None and Path(intents_file).is_file():
            matcher = IntentMatcher(read_intents(intents_file))
        describe = None
        if discourse is not None and described:
            entries = discourse.lexicon.entries

            def describe() -> Describer:
                try:
                    wn = load_wordnet()
                except Exception as exc:  # noqa: BLE001 - no WordNet: descriptions by their own words only
                    log.warning("no WordNet for descriptions: %s", exc)
                    wn = None
                return Describer(entries, described, wn)
        rephraser = Rephraser(discourse.lexicon) if discourse else None
        return cls(normaliser, discourse, matcher, rephraser, describe=describe)

    def readings(self, text: str, memory: Mapping[str, str], state: str = "global") -> list[str]:
        """The readings of one sentence to try, in order, without repeats: a learner's
        grammar repaired ("my name are Marco", normalise.learner) first, then as typed."""
        light = self.normaliser.light(text)
        repaired = learner(light)
        out = self._readings(repaired, memory, state) if repaired != light else []
        return out + [r for r in self._readings(light, memory, state) if r not in out]

    def _readings(self, light: str, memory: Mapping[str, str], state: str) -> list[str]:
        light = self._named(light, state)
        out: list[str] = []

        def add(reading: str) -> None:
            if reading and reading not in out:
                out.append(reading)

        d = self.discourse
        corrected = self.normaliser.correct(light)
        # A request said the long way round, rewritten (rephrase.py): a confident frame first.
        # As typed first ("the shoo story" is the shoe's; corrected it would be "show").
        rephrased = self.rephraser.rewrite(light, memory, state) if self.rephraser else []
        if self.rephraser and corrected != light and not any(r.first for r in rephrased):
            rephrased += self.rephraser.rewrite(corrected, memory, state)

        gesture = memory.get("last_gesture") or ""
        if gesture and memory.get("last_kind") == "gesture" and _MEANING.search(light):
            # "what does that mean?", a learner's "what mean this gesture": the gesture just
            # shown or talked about (never a story's thing the describer would find).
            add(f"what does the {gesture} gesture mean")
        first = [r.text for r in rephrased if r.first]
        describer = self.describer if _DEFINITE.search(f"{light} {corrected}") or self._possessive(light) or \
            any(_DEFINITE.search(t) for t in first) else None
        for text in first:
            if describer is not None and d is not None and self.rephraser is not None and \
                    text.startswith(("what is the job of", "how does ")):
                # "what is the job of the old man", "how does the boy feel": the person
                # described, then as said.
                add(describer.rewrite(text, d.lexicon, memory, self.rephraser.story))
            add(text)
        if describer is not None and d is not None and self.rephraser is not None:
            # "who is the little cat?" -> "who is Milo the kitten?" (describe.py), before
            # the sentence as said, whose "the little cat" a dictionary would answer.
            for said in dict.fromkeys((light, corrected)):
                described = describer.rewrite(said, d.lexicon, memory, self.rephraser.story)
                if described:
                    add(described)
                    break
        add(d.resolve(light, memory) if d else light)
        add(light)
        if corrected != light:
            corrected = self._named(corrected, state)
            add(d.resolve(corrected, memory) if d else corrected)
            add(corrected)
        for r in rephrased:
            if not r.first:
                add(r.text)
        return out

    def _possessive(self, text: str) -> bool:
        """A character's name with an "s" run on, as a child writes a possessive ("miras
        dad")."""
        d = self.discourse
        if d is None:
            return False
        return any(w.endswith("s") and len(w) > 3 and d.lexicon.mentions(w[:-1], kinds=("Character",))
                   for w in re.findall(r"[a-z]+", text.lower()))

    def _named(self, text: str, state: str) -> str:
        """A name introduced in ``text`` rewritten as "my name is NAME" (what follows the name
        dropped), or ``text`` itself."""
        text = _names.fix_intro(text)  # "my naim is Zoe"
        low = text.lower()
        introduced = re.search(r"\b(my name is|my name's|my names|call me|i am called|i am|this is|"
                               r"it is|its|i'm)\b", low)
        if introduced is None and state in NAME_STATES:
            introduced = re.search(r"\b(here)\b$", low)
            if introduced is not None:  # "mia here"
                found = _names.extract(text[:introduced.start()], introduced=False)
                return f"my name is {found.name}" if found is not None and found.name else text
        if introduced is None:
            if state in NAME_STATES and len(text.split()) <= 3:
                found = _names.extract(text, introduced=False)
                if found is not None and found.name and not self._known_request(text):
                    return f"my name is {found.name}"
            return text
        if introduced.group(1) in ("it is", "its", "this is") and state not in NAME_STATES:
            return text
        found = _names.extract(text)
        if found is not None and not found.name and found.age and introduced.group(1) in ("i am", "i'm"):
            return f"my age is {found.age}"  # "i am sixx", "im nine years old": an age, not a name
        if found is None or not found.name:
            return text
        prefix = text[:introduced.start()].strip()
        if prefix and re.fullmatch(r"(?i)(people|they|everyone|my friends|friends|everybody)[ ,!.]*", prefix):
            prefix = ""  # "people call me Jojo"
        if prefix and re.fullmatch(r"(?i)(good (morning|afternoon|evening|day)|hi there|hello there)[ ,!.]*", prefix):
            prefix = "hello"  # "Good afternoon, I am Mr. Okafor": greeted by name
        if prefix and not re.fullmatch(r"(?i)(hi|hello|hey|hiya|well|ok|okay|so|and)[ ,!.]*", prefix):
            return text

        return f"{prefix} my name is {found.name}".strip()

    def _known_request(self, text: str) -> bool:
        """A short answer that starts with a word of the robot's ("stories", "help me") or a
        misspelling of one ("helo") is a request, not a name."""
        words = re.findall(r"[a-z]+", text.lower())
        if not words:
            return False
        first = words[0]
        return self.normaliser.known(first) or self.normaliser.correct_word(first) != first

    def guess(self, text: str) -> Guess | None:
        if self.intents is None:
            return None
        return self.intents.match(self.normaliser.correct(self.normaliser.light(text)))

    def remember(self, said: str, reply: str, actions: Sequence[object]) -> dict[str, str]:
        out = self.discourse.remember(said, reply, actions) if self.discourse else {}
        if self.rephraser is not None:
            # The story property asked about, for "and the castle one?" (rephrase.py).
            out["last_ask"] = self.rephraser.asked(said)
        return out


__all__ = ["NAME_STATES", "Understanding"]
