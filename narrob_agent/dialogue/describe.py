"""Characters, places and things named by a description instead of their name.

Users rarely say "Milo the kitten"; they say "the little cat", "the kitty", "the cobbler's
daughter", "the girl of the shoe", "the boy who loves Milo", or ask "what is the kitten
called?". A :class:`Describer` finds the one story entity such a noun phrase describes from
what the knowledge base says of each entity (its label and description, its story, and the
gender the story's parse gives a character) and from WordNet:

* the phrase's *head* ("cat", "daughter", "lady") must fit a *kind* of the entity: a noun of
  its label, or the head of its description's first phrase ("A very small, very curious grey
  kitten with ..." -> kitten; "Grandma Nell's grandson" -> grandson, the possessor being a
  relation). It fits when both share a WordNet synset ("girl" is a sense of "daughter",
  "shoemaker" of "cobbler"), when the kind is a hyponym of the head ("owl" is a bird, "queen"
  a noblewoman: "lady"), when the head is in the kind's gloss (a kitten is "a young domestic
  cat"), or, for a person word ("boy", "woman"), when the entity is a person of that gender.
  A misspelt head ("kitens", "gaurd") is read as the entity's kind one edit away.
* every other content word (a modifier: "little", "grey"; a relation: "of the shoe", "who
  loves Milo", "the king's girl") counts for the entity when its label, description or story
  title holds the word or a WordNet synonym of it ("little" ~ "small"), and a little against
  it otherwise; "in the kitten story" restricts the phrase to that story.

The best entity wins when it is alone at the top (else the story talked about last breaks
the tie, else nothing). :meth:`Describer.rewrite` replaces the description in a sentence by
the entity's label, so the S-AIML's own questions ("who is X", "what did X do", "tell me
about X") answer it; "what is the name of X" and "what is X called" become "who is X".
WordNet is read when the describer is built (when first needed, or when the engine is
prepared: a service's turns never wait for it); its look-ups are cached.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from narrob_agent.dialogue.discourse import Entry, Lexicon

log = logging.getLogger(__name__)

_WORD = re.compile(r"[a-z0-9]+(?:'s)?")
#: Words that end the first phrase of a description (its head is the noun before them).
_PHRASE_END = frozenset("with who which that whose where in on at by from of because so and through beside "
                        "near for to under over".split())
#: Words that start the part of a noun phrase after its head.
_POST = frozenset("of in from with who that which at on by whose near about".split())
_DET = frozenset("the a an this that these those".split())
_STOP = frozenset("the a an this that these those of in on at to for with from by and or is are was were be "
                  "who which whose what where when why how it its his her their there very one story tale "
                  "stories tales book do does did has have had not".split())
_STORY_WORDS = frozenset(["story", "tale", "one"])
#: Heads that name the robot's own gestures, never a story's entity ("that gesture").
_NOT_ENTITY = frozenset("gesture gestures move moves movement movements motion motions".split())
#: What a phrase already names when the lexicon finds it (a gesture's label, "small", is no
#: name inside "the small cat").
_NAMED = ("Story", "Character", "Place", "Object")
#: Kinship classes (WordNet synset names, the most specific first) and their inverses.
_KIN_CLASSES = ("grandchild", "grandparent", "parent", "child", "offspring", "spouse", "sibling",
                "male_sibling", "female_sibling")
_KIN_NAMES = {"offspring": "child", "male_sibling": "sibling", "female_sibling": "sibling"}
_KIN_INVERSE = {"grandchild": "grandparent", "grandparent": "grandchild", "parent": "child", "child": "parent",
                "spouse": "spouse", "sibling": "sibling"}
#: Questions whose noun phrase is looked up, and where it starts.
_NAME_FRAMES = (
    re.compile(r"^(?:what|whats|what's) (?:is |was )?the name of (?P<np>.+?)\??$"),
    re.compile(r"^(?:what|whats|what's) (?:is |was )?(?P<np>the .+?)(?:'s|s)? name\??$"),
    re.compile(r"^(?:what|whats|what's|how) (?:is |was |are |were )?(?P<np>the .+?) (?:called|named)"
               r"(?P<rest> (?:in|of|from|at) .+?)?\??$"),
    re.compile(r"^what do (?:they|you|we|people) call (?P<np>the .+?)\??$"),
    re.compile(r"^(?:what|which) name (?:does|did|has|had) (?P<np>the .+?)(?: have| got)?\??$"),
)


#: Who a user tells or shows something to ("show the class a sad gesture"): never an entity.
_AUDIENCE = frozenset("class pupils students kids audience group everyone everybody".split())
_AUX = frozenset("does do did will can could would should may might".split())
#: Modifiers that say a person's age.
_AGE_OF_MODIFIER = {"old": "old", "elderly": "old", "aged": "old", "ancient": "old", "young": "young",
                    "little": "young", "small": "young", "tiny": "young", "baby": "young", "youthful": "young"}
#: "does Mira have a brother", "has Sam got a mum", a learner's "Mira have brother?": asked
#: as "who is Mira's brother" (a relation found, or nobody).
_HAVE_RELATIVE = re.compile(r"^(?:(?:does|did|has) )?(?P<owner>[a-z]+(?: [a-z]+)?) (?:have|has|had|got|have got|"
                            r"has got) (?:a |an |any )?(?P<rel>[a-z]+?)s?\??$")


@dataclass(frozen=True)
class _Features:
    entry: Entry
    kinds: tuple[str, ...]    # nouns naming what it is (label nouns, the description's head)
    words: frozenset[str]     # every content word said of it (stems)
    title: frozenset[str]     # its story's title words (stems)
    person: bool              # one of its kinds is a person in WordNet
    modifiers: frozenset[str]  # its label's other lower-case words ("golden" of "the golden bell")
    relations: tuple[tuple[str, str], ...] = ()  # (possessor, relation): "the king's daughter"


def _stem(word: str) -> str:
    word = word[:-2] if word.endswith("'s") else word
    if len(word) > 4 and word.endswith("ies"):
        return word[:-3] + "y"
    if len(word) > 3 and word.endswith("s") and not word.endswith("ss"):
        return word[:-1]
    return word


def _tokens(text: str) -> list[str]:
    return _WORD.findall(text.lower().replace("\u2019", "'"))


class Describer:
    """Finds the entity a description names (see the module docstring).

    Args:
        entries: the lexicon's entries (characters, places and things are described).
        descriptions: each entry label's description from the knowledge base.
        wordnet: the NLTK WordNet reader, or None (then only words said of an entity count,
            and a head must be one of its kinds as written).
    """

    def __init__(self, entries: Iterable[Entry], descriptions: Mapping[str, str], wordnet: object | None):
        self._wn = wordnet
        self._synsets: dict[tuple[str, str], tuple] = {}
        self._fits: dict[tuple[str, str], float] = {}
        self._gender_of: dict[str, str] = {}
        self._found: dict[tuple[str, str], Entry | None] = {}
        self._closures: dict[object, frozenset] = {}
        self._ups: dict[str, frozenset] = {}
        self._kinds: dict[str, tuple[frozenset, frozenset, frozenset, frozenset]] = {}
        entries = list(entries)
        titles = {e.label: frozenset(_stem(w) for w in _tokens(e.label) if w not in _STOP)
                  for e in entries if e.kind == "Story"}
        self.features: list[_Features] = []
        for e in entries:
            if e.kind not in ("Character", "Place", "Object"):
                continue
            description = descriptions.get(e.label, "")
            # A possessor is no kind ("the cobbler's shop" is a shop).
            label = re.findall(r"[A-Za-z]+(?:'s)?", e.label.replace("\u2019", "'"))
            # The label's words before a preposition ("the hut by the sea" is a hut).
            label = label[:next((i for i, w in enumerate(label) if i and w.lower() in _PHRASE_END), len(label))]
            kinds = [w.lower() for i, w in enumerate(label)
                     if not w.endswith("'s") and w.lower() not in _STOP and self._noun(w.lower()) and
                     # A capitalised word is a name ("Rowan" is no tree), but a title before one
                     # is a kind ("King Aldric", "Princess Rowan").
                     (w.islower() or i == 0 and len(e.label.split()) > 1 and self._is_person(w.lower()))]
            head = self._head(description)
            if head and head not in kinds:
                kinds.append(head)
            words = {_stem(w) for w in _tokens(f"{e.label} {description}") if w not in _STOP}
            person = any(self._is_person(k) for k in kinds)
            modifiers = frozenset(w for w in re.findall(r"\b[a-z]+\b", e.label) if w not in _STOP and w not in kinds)
            self.features.append(_Features(e, tuple(kinds), frozenset(words), titles.get(e.story, frozenset()),
                                           person, modifiers, self._relations(description)))
        self._kind_words = {k for f in self.features for k in f.kinds}
        for k in self._kind_words:  # WordNet read now, not on a user's turn
            self._kind_senses(k)
        for w in ("person", "female", "male"):
            self._up(w)
        for f in self.features:
            for _owner, rel in f.relations:
                self._kin(rel)

    # -- WordNet, cached --------------------------------------------------------------------
    def _syn(self, word: str, pos: str = "") -> tuple:
        key = (word, pos)
        found = self._synsets.get(key)
        if found is None:
            found = ()
            if self._wn is not None:
                try:
                    found = tuple(self._wn.synsets(word, pos=pos or None))  # type: ignore[attr-defined]
                    if not found and word.endswith("s"):
                        found = tuple(self._wn.synsets(_stem(word), pos=pos or None))  # type: ignore[attr-defined]
                except (LookupError, OSError) as exc:
                    log.warning("WordNet look-up failed: %s", exc)
            self._synsets[key] = found
        return found

    def _noun(self, word: str) -> bool:
        """A word used mostly as a noun (WordNet's sense counts): "kitten", not "small"."""
        if self._wn is None or len(word) < 3:
            return False
        counts: dict[str, int] = {}
        try:
            for lemma in self._wn.lemmas(word):  # type: ignore[attr-defined]
                counts[lemma.synset().pos()] = counts.get(lemma.synset().pos(), 0) + lemma.count() + 1
        except (LookupError, OSError):
            return False
        noun = counts.get("n", 0)
        return noun > 0 and noun >= sum(v for k, v in counts.items() if k != "n")

    def _head(self, description: str) -> str:
        """The head noun of a description's first phrase, after any possessor."""
        tokens = re.findall(r"[a-z]+(?:'s)?|[,;.:]", description.lower().replace("\u2019", "'"))
        head = ""
        for tok in tokens:
            if tok in _PHRASE_END or tok in ";.:" or tok == "," and head:
                break
            if tok == ",":
                continue
            if tok.endswith("'s"):
                head = ""  # "Grandma Nell's grandson": the possessor is a relation
                continue
            if tok not in _STOP and self._noun(tok):
                head = tok
        return head

    def _closure(self, synset) -> frozenset:
        found = self._closures.get(synset)
        if found is None:
            found = self._closures[synset] = frozenset(synset.closure(lambda s: s.hypernyms())) | {synset}
        return found

    def _up(self, word: str) -> frozenset:
        """The word's first two noun senses and everything they are a kind of."""
        found = self._ups.get(word)
        if found is None:
            found = frozenset().union(*(self._closure(s) for s in self._syn(word, "n")[:2]))
            self._ups[word] = found
        return found

    def _postposed(self, noun: str, adjective: str) -> bool:
        """Whether ``adjective`` (an adjective and no verb) follows a noun that can head a
        description ("girl small")."""
        if not (self._syn(adjective, "a") or self._syn(adjective, "s")) or self._syn(adjective, "v"):
            return False
        return self._fits_any(noun) and not self._fits_any(adjective)

    def _fits_any(self, word: str) -> bool:
        """Whether the word fits a kind of some entity (it can head a description)."""
        word = self._spelt(word)
        return any(self._fit(word, k) > 0 for f in self.features for k in f.kinds) or bool(self._gender(word))

    def _age_of_word(self, word: str) -> str:
        """ "young" or "old" when a noun says it ("boy", "kitten": "a young ...";
        "grandmother": a grandparent), else ""."""
        up = {s.name().split(".")[0] for s in self._up(word)}
        if up & {"grandparent", "old_person"}:
            return "old"
        for s in self._syn(word, "n")[:1]:
            gloss = set(_tokens(s.definition()))
            if gloss & {"young", "youthful", "child", "juvenile"} and not gloss & {"offspring"}:
                return "young"
            if gloss & {"old", "elderly"}:
                return "old"
        return ""

    def _age(self, f: _Features) -> str:
        """What is known of an entity's age: said of it ("old King Aldric", "a small girl"),
        else what its kinds say."""
        return self._age_known(f, 2)

    def _age_known(self, f: _Features, depth: int) -> str:
        said = {w for w in f.words if w in _AGE_OF_MODIFIER}
        if said:
            return _AGE_OF_MODIFIER[sorted(said)[0]]
        for k in f.kinds:
            age = self._age_of_word(k)
            if age:
                return age
        # From its relatives: the child of someone old is young ("the king's daughter"), the
        # spouse of someone old is old.
        for owner, rel in f.relations if depth else ():
            kin = self._kin(rel)
            if kin not in ("child", "grandchild", "spouse"):
                continue
            for g in self.features:
                if g is not f and g.entry.story == f.entry.story and self._refers(owner, g):
                    age = self._age_known(g, depth - 1)
                    if age == "old":
                        return "young" if kin != "spouse" else "old"
        return ""

    def _is_person(self, word: str) -> bool:
        person = self._syn("person", "n")[:1]
        return bool(person) and person[0] in self._up(word)

    def _gender(self, word: str) -> str:
        """ "f" or "m" for a person word ("girl", "lady", "man", "boy"), else ""."""
        if word not in self._gender_of:
            gender = ""
            female, male = self._syn("female", "n")[1:2], self._syn("male", "n")[1:2]  # female person, male person
            for s in self._syn(word, "n")[:2]:
                up = self._closure(s)
                if female and female[0] in up:
                    gender = "f"
                    break
                if male and male[0] in up:
                    gender = "m"
                    break
            self._gender_of[word] = gender
        return self._gender_of[word]

    def _kind_senses(self, kind: str) -> tuple[frozenset, frozenset, frozenset, frozenset]:
        """A kind's WordNet look-ups, made when the describer is built: its senses, its first
        two senses, what they are a kind of or their glosses say they are (synsets), and
        their glosses' head words."""
        found = self._kinds.get(kind)
        if found is None:
            senses = self._syn(kind, "n")
            up: set = set()
            heads: set[str] = set()
            for s in senses[:2]:
                # A kind of it (an owl is a bird), or what its gloss says it is (a kitten is
                # "a young domestic cat"; a bell's "a push button at an outer door" is no door).
                up |= self._closure(s)
                gloss_head = self._head(s.definition())
                if gloss_head:
                    heads.add(_stem(gloss_head))
                    up |= set(self._syn(gloss_head, "n")[:3])
            found = self._kinds[kind] = (frozenset(senses), frozenset(senses[:2]), frozenset(up), frozenset(heads))
        return found

    def _fit(self, head: str, kind: str) -> float:
        """How well the head noun said fits a kind of an entity: 1 the same sense, 0.8 a
        kind of it or what its gloss says it is, 0.6 the head a kind of it, 0 not."""
        key = (head, kind)
        if key in self._fits:
            return self._fits[key]
        score = 0.0
        if _stem(head) == _stem(kind):
            score = 1.0
        else:
            said = set(self._syn(head, "n"))
            senses, first, up, gloss_heads = self._kind_senses(kind)
            if said and said & first:
                score = 0.95  # a synonym: the word itself (1) wins a tie ("the king", not the queen)
            elif said and said & senses:
                score = 0.6  # a synonym only in a later sense of the kind ("king" is queen's fifth)
            elif said and (said & up or _stem(head) in gloss_heads):
                score = 0.8
            elif said and first & self._up(head):
                score = 0.6  # the head is a kind of it ("the angler" for a fisherman)
        self._fits[key] = score
        return score

    def _similar(self, word: str, words: frozenset[str]) -> bool:
        """The word, or a WordNet synonym of it ("little" ~ "small"), is in ``words``."""
        if _stem(word) in words:
            return True
        for s in self._syn(word)[:4]:
            for lemma in s.lemma_names():
                if _stem(lemma.lower()) in words:
                    return True
            # An adjective's satellites too ("tiny" is like small, so like "little"), when
            # that is the satellite word's first sense ("old" is like hoary "grey", but
            # grey is first a colour).
            for near in (s.similar_tos() if s.pos() in "as" else ()):
                for lemma in near.lemma_names():
                    low = lemma.lower()
                    if _stem(low) in words and self._syn(low, "s")[:1] + self._syn(low, "a")[:1] and (
                            (self._syn(low, "a") or self._syn(low, "s"))[0] == near):
                        return True
        return False

    def _opposed(self, word: str, f: _Features) -> bool:
        """An antonym of the word (WordNet) is said of the entity or in its kinds' glosses."""
        opposite = {_stem(a.name().lower()) for s in self._syn(word, "a")[:3] for lemma in s.lemmas()
                    for a in lemma.antonyms()}
        if not opposite:
            return False
        said = set(f.words)
        for k in f.kinds:
            for s in self._syn(k, "n")[:1]:
                said |= {_stem(w) for w in _tokens(s.definition())}
        return bool(opposite & said)

    def _spelt(self, head: str) -> str:
        """A head WordNet does not know read as the one kind word one edit away ("kitens")."""
        if self._syn(head, "n") or len(head) < 4:
            return head
        from rapidfuzz.distance import DamerauLevenshtein

        near = {k for k in self._kind_words if DamerauLevenshtein.distance(_stem(head), k) <= 1 or
                DamerauLevenshtein.distance(head, k) <= 1}
        return near.pop() if len(near) == 1 else head

    # -- relations between entities ---------------------------------------------------------
    def _relations(self, description: str) -> tuple[tuple[str, str], ...]:
        """What a description says the entity is to another: (possessor, relation noun) for
        "Grandma Nell's grandson" (nell, grandson), "the daughter of Old Bram" (bram, daughter)."""
        tokens = _tokens(description)
        out: list[tuple[str, str]] = []
        for i, tok in enumerate(tokens):
            if tok.endswith("'s") and i + 1 < len(tokens):
                # The possessed noun: the first noun after any adjectives ("the king's old guard").
                for nxt in tokens[i + 1:i + 4]:
                    if nxt in _PHRASE_END or nxt.endswith("'s"):
                        break
                    if nxt not in _STOP and self._noun(nxt):
                        out.append((tok[:-2], nxt))
                        break
            elif tok == "of" and 0 < i < len(tokens) - 1 and tokens[i - 1] not in _STOP and self._noun(tokens[i - 1]):
                owner = next((w for w in tokens[i + 1:i + 4] if w not in _DET), "")
                if owner:
                    out.append((_stem(owner), tokens[i - 1]))
        return tuple(out)

    def _kin(self, word: str) -> str:
        """The kinship class of a relation noun ("dad" -> parent, "granddaughter" ->
        grandchild), from WordNet's hypernyms, or ""."""
        up = {s.name() for s in self._up(word)}
        for cls in _KIN_CLASSES:
            if any(name.split(".")[0] == cls for name in up):
                return _KIN_NAMES.get(cls, cls)
        return ""

    def _gloss_gender(self, word: str) -> str:
        """A kinship word's gender from its glosses, or those of what it is a kind of ("father":
        "a male parent"; "mum": ma, "informal terms for a mother": mother, "a woman who ...")."""
        for sense in self._syn(word, "n")[:2]:
            for s in (sense, *sense.hypernyms()[:1]):
                gloss = set(_tokens(s.definition()))
                if gloss & {"male", "man", "boy"}:
                    return "m"
                if gloss & {"female", "woman", "girl"}:
                    return "f"
        return ""

    def _refers(self, word: str, f: _Features) -> bool:
        """A word said as a possessor names the entity: a word of its label ("nell") or a
        kind of it ("the king", "the cobbler")."""
        word = _stem(word)
        if word in {w for w in _tokens(f.entry.label) if not w.endswith("'s")} - _STOP:
            return True
        return any(self._fit(word, k) >= 0.8 for k in f.kinds)

    def related(self, owner: Entry, relation: str) -> Entry | None:
        """The one entity that is ``relation`` ("father", "dad", "grandson", "guard") to
        ``owner``: said so in its own description ("Old Bram: ... Mira's father") or, for a
        kinship, the inverse said in the owner's ("Princess Rowan: The king's daughter" ->
        her father is the king; the gender must fit: her mother is not the king)."""
        of = next((f for f in self.features if f.entry == owner), None)
        if of is None:
            return None
        relation = self._spelt(relation)
        kin = self._kin(relation)
        gender = self._gender(relation) or self._gloss_gender(relation)
        person = bool(kin) or self._is_person(relation)
        found: list[Entry] = []
        for f in self.features:
            if f.entry == owner or f.entry.story != owner.story or person and f.entry.kind != "Character":
                continue
            if gender and f.entry.gender and f.entry.gender != gender:
                continue
            direct = any(self._refers(p, of) and (self._fit(relation, r) >= 0.6 or kin and self._kin(r) == kin)
                         for p, r in f.relations)
            inverse = bool(kin) and any(self._refers(p, f) and _KIN_INVERSE.get(self._kin(r)) == kin
                                        for p, r in of.relations)
            if direct or inverse:
                found.append(f.entry)
        return found[0] if len(found) == 1 else None

    def _relation_rewrite(self, words: list[str], lexicon: Lexicon, memory: Mapping[str, str],
                          story_of: Callable[[list[str]], str | None]) -> list[str] | str | None:
        """``words`` with one entity named by its relation to another ("rowan's father",
        "her dad", "the father of mira", "miras dad") replaced by its label, or None; a
        kinship nobody has ("Mira's brother") as ``no relative REL of OWNER``."""
        missing = None
        for i, w in enumerate(words):
            if i + 1 >= len(words):
                break
            owner: Entry | None = None
            start, end, rel = i, i + 2, words[i + 1].strip("?,.!")
            if w in ("her", "his"):
                label = memory.get("last_she" if w == "her" else "last_he") or ""
                owner = next((e for e in lexicon.entries if e.label == label and e.kind == "Character"), None)
            elif w.endswith("'s") or w.endswith("s") and len(w) > 3:
                base = w[:-2] if w.endswith("'s") else w[:-1]
                for k in range(max(0, i - 2), i + 1):
                    said = " ".join([*words[k:i], base])
                    named = [e for at, e in lexicon.mentions(said, kinds=("Character",)) if at == 0]
                    if named and (w.endswith("'s") or base in {x.lower() for x in re.findall(r"[A-Za-z]+", named[0].label)
                                                               if x[:1].isupper()}):
                        owner, start = named[0], k
                        break
                if owner is None and w.endswith("'s") and i > 0 and words[i - 1] in _DET:
                    # "the princess's dad": the owner named by a description of its own
                    e = self.find(f"the {base}", memory, story_of)
                    owner, start = (e, i - 1) if e is not None and e.kind == "Character" else (None, i)
            if owner is None and w == "of" and i > 0:
                # "the father of mira", "the dad of the princess"
                rel, start = words[i - 1], i - 1 - (i > 1 and words[i - 2] in _DET)
                for j in range(min(len(words), i + 5), i + 1, -1):
                    said = " ".join(words[i + 1:j]).strip("?,.!")
                    named = [e for at, e in lexicon.mentions(said, kinds=("Character",)) if at <= 1]
                    if not named and said.split()[0] in _DET:
                        e = self.find(said, memory, story_of)
                        named = [e] if e is not None and e.kind == "Character" else []
                    if named:
                        owner, end = named[0], j
                        break
            if owner is None or rel in _STOP or not self._noun(rel):
                continue
            entry = self.related(owner, rel)
            if entry is None and missing is None and self._kin(rel) and not rel.endswith("s"):
                missing = f"no relative {rel} of {owner.label}"
            if entry is not None:
                if start > 0 and words[start - 1] in _DET:
                    start -= 1  # "the king's daughter": the whole phrase
                tail = words[end - 1][len(words[end - 1].rstrip("?,.!")):] if end <= len(words) else ""
                return [*words[:start], entry.label + tail, *words[end:]]
        return missing

    # -- finding ----------------------------------------------------------------------------
    def find(self, phrase: str, memory: Mapping[str, str], story_of: Callable[[list[str]], str | None]) -> Entry | None:
        """The one entity the noun phrase describes ("the little cat", "the girl of the
        shoe"), or None. ``story_of`` names the story a few words refer to ("kitten" -> The
        Kitten Who Got Lost), for "in the kitten story"."""
        key = (phrase, memory.get("last_story", ""))
        if key in self._found:
            return self._found[key]
        found = self._find(phrase, memory.get("last_story", ""), story_of)
        if len(self._found) > 4096:
            self._found.clear()
        self._found[key] = found
        return found

    def _find(self, phrase: str, last_story: str, story_of: Callable[[list[str]], str | None]) -> Entry | None:
        tokens = _tokens(phrase)
        owners = {w[:-2] for w in tokens if w.endswith("'s")}  # "the prince's father": not the prince
        words = [w[:-2] if w.endswith("'s") else w for w in tokens]
        while words and words[0] in _DET:
            words = words[1:]
        if not words or len(words) > 9:
            return None
        cut = next((i for i, w in enumerate(words) if w in _POST and i > 0), len(words))
        pre, post = words[:cut], words[cut:]
        story = ""
        if post and post[-1] in _STORY_WORDS:
            # "in the kitten story": the story, and not a word describing the entity.
            j = len(post) - 1
            while j > 0 and post[j - 1] not in _DET and post[j - 1] not in _POST:
                j -= 1
            named = post[j:len(post) - 1]
            story = story_of(named) or ""
            if not story and not [w for w in named if w not in _DET]:
                story = last_story  # "in the story", a learner's "in story": the one talked about
            elif not story:
                return None
            post = post[:j]
            while post and (post[-1] in _DET or post[-1] in _POST):
                post = post[:-1]
        head = self._spelt(pre[-1])
        if head in _STOP or head in _STORY_WORDS or head in _NOT_ENTITY or head in _AUDIENCE:
            return None
        others = [w for w in pre[:-1] + post if w not in _STOP]
        gender = self._gender(head)
        scored: list[tuple[float, Entry]] = []
        fits: list[tuple[_Features, float]] = []
        for f in self.features:
            if story and f.entry.story != story:
                continue
            if owners & set(f.kinds) or owners & set(_tokens(f.entry.label)):
                continue
            fit = max((self._fit(head, k) for k in f.kinds), default=0.0)
            if fit == 0.0 and gender and f.person and f.entry.gender == gender:
                fit = 0.5  # "the boy" for a grandson the story calls "he"
            if fit > 0.0:
                fits.append((f, fit))
        # A modifier tells apart only the entities the head fits: "old" said of the king and
        # the owl does not exclude the grandmother from "the old woman".
        said_of = {w for w in others if any(_stem(w) in g.words for g, _fit in fits)}
        head_age = self._age_of_word(head)
        for f, fit in fits:
            score = 2 * fit
            age = self._age(f)
            if head_age and age and head_age != age:
                continue  # "the boy" is not the old cobbler
            if not story and last_story and f.entry.story == last_story:
                score += 0.75  # the story being talked about ("the old lady" while on the kitten tale)
            for w in others:
                said_age = _AGE_OF_MODIFIER.get(w, "")
                if said_age and f.person:
                    # An age said of a person: it must fit what is known of its age, and a
                    # person who only loosely fits the head needs it said ("the old lady" is
                    # not the princess).
                    if age == said_age:
                        score += 1.0
                        continue
                    if age or fit < 0.95:
                        break
                if self._similar(w, f.words) or _stem(w) in f.title:
                    score += 1.0
                elif w in pre and (w in said_of or f.modifiers - set(pre)):
                    # A modifier said of another entity and not of this one, or in place of
                    # its label's own ("the silver bell" is not the golden one).
                    break
                elif self._opposed(w, f):
                    score -= 1.0  # "the old woman" is not "a young woman" (a girl)
                else:
                    score -= 0.25
            else:
                scored.append((score, f.entry))
        if not scored:
            return None
        scored.sort(key=lambda t: -t[0])
        top = [e for s, e in scored if s == scored[0][0]]
        if len(top) > 1 and last_story:
            top = [e for e in top if e.story == last_story] or top
        return top[0] if len(top) == 1 else None

    def rewrite(self, text: str, lexicon: Lexicon, memory: Mapping[str, str],
                story_of: Callable[[list[str]], str | None]) -> str:
        """``text`` with a definite description replaced by the entity's label ("who is the
        little cat?" -> "who is Milo the kitten?"), a name asked for as "who is LABEL"; ""
        when nothing is described (or the phrase already names something the lexicon knows)."""
        low = " ".join(text.lower().replace("\u2019", "'").split())
        low = re.sub(r"[!.,]+$", "", low)
        low = _HAVE_RELATIVE.sub(lambda m: f"who is {m.group('owner')}'s {m.group('rel')}", low)
        related = self._relation_rewrite(low.split(), lexicon, memory, story_of)
        if isinstance(related, str):
            return related  # "how old is Mira's brother": she has none
        if related is not None:
            # "who is rowan's father?" -> "who is King Aldric?"; a name asked of it as below.
            low = " ".join(related)
        out = self._described(low, lexicon, memory, story_of)
        return out or (low if related is not None else "")

    def _described(self, low: str, lexicon: Lexicon, memory: Mapping[str, str],
                   story_of: Callable[[list[str]], str | None]) -> str:
        for frame in _NAME_FRAMES:
            m = frame.match(low)
            if m is not None:
                np = m.group("np") + (m.groupdict().get("rest") or "")
                named = [e for at, e in lexicon.mentions(np, kinds=_NAMED[1:])
                         if at <= 1 and "'s " not in np]
                entry = named[0] if named else self.find(np, memory, story_of)
                return f"who is {entry.label}" if entry is not None else ""
        words = low.rstrip("?").split()
        ask = low.endswith("?")
        for i, w in enumerate(words):
            if w not in ("the", "that", "this"):
                continue
            if w != "the" and i > 0 and words[i - 1] in _AUX and i + 2 == len(words):
                continue  # "what does that mean": a pronoun and its verb, no description
            for j in range(min(len(words), i + 9), i + 1, -1):
                span = " ".join(words[i:j])
                if any(at <= 1 for at, _e in lexicon.mentions(span, kinds=_NAMED)) and not words[i + 1].endswith("'s"):
                    break  # a name the lexicon knows ("the owl", "the storm story"): as said
                said = span
                if j == len(words) and j - i >= 3 and words[0] in ("who", "what", "which") and \
                        self._postposed(words[j - 2], words[j - 1]):
                    # a learner's "who is the girl small": the adjective before its noun
                    said = " ".join([*words[i:j - 2], words[j - 1], words[j - 2]])
                entry = self.find(said, memory, story_of)
                if entry is not None:
                    out = " ".join([*words[:i], entry.label, *words[j:]])
                    return out + ("?" if ask else "")
        return ""


def descriptions_of(rows: Sequence[tuple[str, str, str, str]]) -> dict[str, str]:
    """The lexicon's description rows (kind ``Description``: text, label) as label -> text."""
    return {label: text for kind, text, label, _story in rows if kind == "Description"}


__all__ = ["Describer", "descriptions_of"]
