"""Normalisation of a user's sentence before S-AIML matches it.

Two steps, each its own method, so the engine can try the lighter one first:

* :meth:`Normaliser.light` rewrites chat-speak and contractions ("ur" -> "your", "im" ->
  "i am", "thx" -> "thanks"), a whole-turn "ya" / "nah" into "yes" / "no", and letters
  repeated for emphasis ("helloooo" -> "hello", "yesss" -> "yes").
* :meth:`Normaliser.correct` also corrects the spelling of words the robot does not know
  against its own vocabulary (the words of its patterns, story titles, character, place and
  thing names, gesture labels), with symspellpy's edit-distance look-up. A word that is an
  ordinary English word (symspellpy's frequency list) is kept unless a vocabulary word at the
  same distance is far more frequent ("tel" -> "tell", but "jake" stays "jake"), and words
  the user capitalised are names unless they are close to one of the robot's own names.

* :func:`learner` repairs the grammar of a learner of English in the few shapes requests
  take: agreement ("my name are", "i has", "i are"), an age said the way other languages
  say it ("i have 7 years"), a missing auxiliary ("what stories you know", "you can tell
  a story?") and a missing article ("tell me story"). It is offered as a reading of its own
  before the sentence as typed, never instead of it.

Nothing here knows S-AIML: the engine decides which variant a category understood.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable
from importlib import resources

#: Chat-speak and contractions written without an apostrophe, word by word.
CHAT_WORDS: dict[str, str] = {
    "u": "you", "ur": "your", "r": "are", "ya": "you", "yo": "hello", "ty": "thank you",
    "thx": "thanks", "thanx": "thanks", "tnx": "thanks", "thnx": "thanks", "tks": "thanks",
    "pls": "please", "plz": "please", "plse": "please", "pleez": "please", "bc": "because",
    "cuz": "because", "coz": "because", "im": "i am", "ive": "i have", "id": "i would",
    "ill": "i will", "youre": "you are", "youve": "you have", "dont": "do not",
    "doesnt": "does not", "didnt": "did not", "cant": "cannot", "wont": "will not",
    "isnt": "is not", "wasnt": "was not", "arent": "are not", "aint": "is not",
    "whats": "what is", "wats": "what is", "wots": "what is", "wot": "what", "wat": "what",
    "wut": "what", "whos": "who is", "wheres": "where is", "hows": "how is", "howre": "how are",
    "thats": "that is", "theres": "there is", "lets": "let us", "its": "it is",
    "gonna": "going to", "wanna": "want to", "gotta": "have to", "gimme": "give me",
    "lemme": "let me", "dunno": "do not know", "idk": "i do not know", "idc": "i do not care", "nvm": "never mind",
    "nevermind": "never mind", "cya": "see you", "bbl": "goodbye", "gn": "good night",
    "gm": "good morning", "hru": "how are you", "wbu": "what about you", "abt": "about",
    "b4": "before", "2day": "today", "2moro": "tomorrow", "luv": "love", "gud": "good",
    "k": "ok", "kk": "ok", "okey": "okay", "okk": "ok", "ok": "ok", "alright": "all right",
    "whatcha": "what are you", "doin": "doing", "hav": "have", "gr8": "great", "l8r": "later",
    "pic": "picture", "sry": "sorry", "soz": "sorry", "omg": "oh my god",
    # Slips common enough to be real words in the frequency list, so never "corrected":
    "tel": "tell", "wich": "which", "wen": "when", "becuz": "because", "wy": "why",
}
#: A whole turn that is only this means yes / no ("ya" alone is yes; "see ya" is not).
WHOLE_TURN: dict[str, str] = {
    "ya": "yes", "yah": "yes", "yas": "yes", "yass": "yes", "yea": "yes", "yeh": "yes",
    "ye": "yes", "yep": "yep", "yup": "yup", "k": "ok", "kk": "ok", "mhm": "yes", "uh huh": "yes",
    "nah": "no", "naw": "no", "nope": "nope", "nay": "no", "uh uh": "no", "nop": "no",
}

#: Phrases a fast typist writes by sound ("do u no" is "do you know"), after CHAT_WORDS.
PHRASES: dict[str, str] = {"do you no": "do you know", "you no any": "you know any", "i no": "i know",
                           "wat is": "what is", "wot is": "what is", "r you": "are you"}
_PHRASE = re.compile(r"\b(" + "|".join(re.escape(p) for p in PHRASES) + r")\b", re.IGNORECASE)

_SIGNS = {"+": "plus", "-": "minus", "*": "times", "x": "times", "/": "divided by", "=": "is"}
_ARITHMETIC = re.compile(r"(\d)\s*([-+*x/=])\s*(?=(\d))", re.IGNORECASE)

_APOSTROPHE = str.maketrans({"\u2019": "'", "\u2018": "'", "`": "'"})
_TOKEN = re.compile(r"[A-Za-z0-9]+(?:'[A-Za-z]+)?|[^\sA-Za-z\d]+")
_REPEAT3 = re.compile(r"(.)\1{2,}")
_REPEAT2 = re.compile(r"(.)\1")


@functools.lru_cache(maxsize=1)
def english_frequencies() -> dict[str, int]:
    """symspellpy's English word frequencies (82,765 words), read once."""
    text = resources.files("symspellpy").joinpath("frequency_dictionary_en_82_765.txt").read_text("utf-8")
    out: dict[str, int] = {}
    for line in text.splitlines():
        word, _, count = line.partition(" ")
        if count.isdigit():
            out[word] = int(count)
    return out


class Normaliser:
    """Light and full normalisation against the robot's vocabulary.

    Args:
        vocabulary: words the robot's patterns contain (any case).
        names: names the robot knows (story titles, characters, places, things, gesture
            labels); their words join the vocabulary and may correct capitalised words.
    """

    def __init__(self, vocabulary: Iterable[str], names: Iterable[str] = ()):
        from symspellpy import SymSpell

        self.english = english_frequencies()
        words = {w.lower() for w in vocabulary if w.isalpha()}
        self.names = {w.lower() for n in names for w in re.findall(r"[A-Za-z]+", n) if len(w) > 2}
        self.vocabulary = frozenset(words | self.names)
        self._spell = SymSpell(max_dictionary_edit_distance=2, prefix_length=7)
        for w in self.vocabulary:
            # The English frequency ranks candidates at the same distance; the robot's own
            # names count as common words so that "mlio" becomes "milo".
            self._spell.create_dictionary_entry(w, max(self.english.get(w, 0), 1_000_000))
        self._cache: dict[str, tuple[str, str]] = {}
        self._light_cache: dict[str, str] = {}

    # -- the two variants -------------------------------------------------------------------
    def variants(self, text: str) -> list[str]:
        """``[light, corrected]`` (one entry when correcting changes nothing)."""
        cached = self._cache.get(text)
        if cached is None:
            light = self.light(text)
            cached = (light, self._correct_light(light))
            if len(self._cache) > 8192:
                self._cache.clear()
            self._cache[text] = cached
        return [cached[0]] if cached[0] == cached[1] else list(cached)

    def light(self, text: str) -> str:
        cached = self._light_cache.get(text)
        if cached is None:
            cached = self._light(text)
            if len(self._light_cache) > 8192:  # a bound, not an LRU: turns repeat few texts
                self._light_cache.clear()
            self._light_cache[text] = cached
        return cached

    def _light(self, text: str) -> str:
        text = " ".join(text.translate(_APOSTROPHE).split())
        bare = re.sub(r"[^\w\s]", "", text.lower()).strip()
        bare = _REPEAT3.sub(r"\1", bare)
        if bare in WHOLE_TURN:
            return WHOLE_TURN[bare]
        out = []
        for tok in _TOKEN.findall(text):
            low = tok.lower()
            if not low.isalpha() and low not in CHAT_WORDS:
                out.append(tok)
                continue
            low = self._unrepeat(low)
            if low not in CHAT_WORDS and low not in self.vocabulary and low not in self.english and tok.islower() \
                    and not (out and out[-1].lower().split()[-1] in _BEFORE_NAME):
                # A word no dictionary has, spelt as a word of the robot's sounds ("wif",
                # "agen"): read so before anything looks for titles in the sentence (not a
                # name being given: "im kai" is no key).
                sounded = self._sounded(low)
                low = sounded.term if sounded is not None else low
            if low in CHAT_WORDS and not (low in ("its", "ill", "id") and low in self.vocabulary):
                out.append(CHAT_WORDS[low])
            elif tok[:1].isupper() and low == tok.lower() and low not in CHAT_WORDS:
                out.append(tok if self._unrepeat(tok.lower()) == tok.lower() else low)
            else:
                out.append(low if low != tok.lower() else tok)
        out_text = _PHRASE.sub(lambda m: PHRASES[m.group(1).lower()], _join(out))
        # "2+2", "7x8": arithmetic signs between numbers are words ("what is 2 plus 2").
        return _ARITHMETIC.sub(lambda m: f"{m.group(1)} {_SIGNS[m.group(2).lower()]} ", out_text)

    def correct(self, text: str) -> str:
        return self.variants(text)[-1]

    # -- words ---------------------------------------------------------------------------
    def known(self, word: str) -> bool:
        return word.lower() in self.vocabulary

    def _unrepeat(self, word: str) -> str:
        """Letters repeated for emphasis: three or more become one or two, whichever is a
        word ("hellooo" -> "hello", "yesss" -> "yes"); doubled letters are undone only when
        the word is unknown and the undoubled one is known ("noo" -> "no")."""
        if _REPEAT3.search(word):
            one = _REPEAT3.sub(r"\1", word)
            two = _REPEAT3.sub(r"\1\1", word)
            for cand in (two, one):
                if cand in self.vocabulary or cand in self.english:
                    return cand
            return one
        if word not in self.vocabulary and word not in self.english and _REPEAT2.search(word):
            single = _REPEAT2.sub(r"\1", word)
            if single in self.vocabulary:
                return single
        return word

    def _sounded(self, low: str):
        """The one vocabulary word two edits away that sounds like ``low`` (a child spells by
        sound: "agen", "wif", "storee"), or None."""
        from symspellpy import Verbosity

        if len(low) < 3 or low in self.english and self.english[low] > 100_000:
            return None
        key = _sound(low)
        near = [s for s in self._spell.lookup(low, Verbosity.ALL, max_edit_distance=2, transfer_casing=False)
                if s.term != low and _sound(s.term) == key]
        if not near:
            return None
        near.sort(key=lambda s: (s.distance, -s.count))
        if len(near) > 1 and (near[1].distance, near[1].count) == (near[0].distance, near[0].count):
            return None
        return near[0]

    def _correct_light(self, text: str) -> str:
        out = []
        for tok in text.split():
            core = re.match(r"^([A-Za-z]+)(\W*)$", tok)
            if core is None:
                out.append(tok)
                continue
            word, tail = core.groups()
            fixed = self.correct_word(word)
            out.append(fixed + tail)
        return " ".join(out)

    def correct_word(self, word: str) -> str:
        """The vocabulary word ``word`` most likely misspells, or ``word`` itself."""
        low = word.lower()
        if len(low) < 3 or low in self.vocabulary:
            return word
        from symspellpy import Verbosity

        distance = 1 if len(low) <= 6 else 2
        found = self._spell.lookup(low, Verbosity.CLOSEST, max_edit_distance=distance,
                                   transfer_casing=False)
        sounded = self._sounded(low)
        if sounded is not None and (not found or _sound(found[0].term) != _sound(low)):
            found = [sounded]  # spelt as it sounds: "agen" is "again", not "age"
        if not found:
            return word
        # At the same distance a letter left out is the likeliest slip ("helo" is "hello",
        # not "help"; "wich" is "which"), then the commoner word.
        found.sort(key=lambda s: (s.distance, 0 if len(s.term) > len(low) else 1, -s.count))
        best = found[0]
        if len(found) > 1 and (found[1].distance, len(found[1].term) > len(low), found[1].count) == \
                (best.distance, len(best.term) > len(low), best.count):
            return word  # two equally good candidates: do not guess
        capitalised = word[:1].isupper()
        if capitalised and best.term not in self.names:
            return word  # a name the user wrote ("Jake"), not a misspelt pattern word
        own = self.english.get(low, 0)
        if own:
            # A real English word is kept unless the candidate is far commoner ("tel" is
            # rare beside "tell"; "jake" is not rare enough beside "make").
            theirs = self.english.get(best.term, 1_000_000)
            if own * 1000 > theirs or best.distance > 1:
                return word
        return best.term if not capitalised else best.term.capitalize()


#: Spellings of one sound, as a child writes it: "th" said and written as "f" ("wif") or "v"
#: ("bruvver"), "ph" as "f", a hard "c"/"ck"/"q" as "k", "z" as "s", "y" ending a word as a vowel.
_SOUNDS = (("th", "f"), ("ph", "f"), ("v", "f"), ("ck", "k"), ("q", "k"), ("c", "k"), ("z", "s"),
           ("wh", "w"), ("gh", ""), ("x", "ks"))


#: Words a name follows ("i am kai", "call me liv", "my name is zack").
_BEFORE_NAME = frozenset("am im is me called named its i'm name names".split())


def _sound(word: str) -> str:
    """A rough key of how a word sounds: the spellings of one sound made one, doubled letters
    undone, a silent final "e" dropped and each run of vowels made one ("again", "agen" ->
    "agan"; "with", "wif" -> "waf"; "story", "storee" -> "stara"; but "nien" is not "none")."""
    w = word.lower()
    for spelt, sound in _SOUNDS:
        w = w.replace(spelt, sound)
    w = re.sub(r"(?<=[^aeiouy])e$", "", w) if len(w) > 3 else w
    w = re.sub(r"(.)\1+", r"\1", w)
    return w[:1] + re.sub(r"[aeiouy]+", "a", w[1:])


_SUBJECT = r"(?:i|you|we|they)"
#: Verbs a question about the robot asks with an auxiliary ("what do you know").
_ASKED = ("know|like|love|have|want|use|mean|think|prefer|call|need|do|play|remember|enjoy|"
          "recommend|say|tell|show|make|feel|wish")
#: Verbs of a request whose modal a learner leaves in front ("you can tell a story?").
_REQUESTED = "tell|show|read|do|play|sing|make|help|say|know|dance|wave|teach|learn|give|explain|perform"
_AUX = "do|does|did|can|could|will|would|should|are|is|am|was|were|have|has|had|may|might|must|shall"
#: (pattern, replacement) applied in order on the lower-cased sentence.
_LEARNER: tuple[tuple[re.Pattern[str], str], ...] = tuple((re.compile(p), r) for p, r in (
    # "me name is", "mine name are": the possessive.
    (r"^(?:me|mine|i) name\b", "my name"),
    # Agreement of "be" and "have" with the subject.
    (r"\b(my (?:name|age)) (?:are|be|am|were|was)\b", r"\1 is"),
    (r"\b(?:my name|my names|my name's) (?:it is|its)\b", "my name is"),
    (r"(^|[,.!?] |\band )i (?:is|are|be|ams?)\b", r"\1i am"),
    (r"(^|[,.!?] |\band )(you|we|they) (?:is|am|be)\b", r"\1\2 are"),
    (r"(^|[,.!?] |\band )i has\b", r"\1i have"),
    # An age as a possession: "i have 7 years", "i am have seven year", "i got 6 years old".
    (r"\bi (?:am )?(?:have|has|got|having) (\w+) (?:years?|yrs?)(?: old)?\b", r"i am \1 years old"),
    (r"\bmy age (?:have|has) (\w+)\b", r"my age is \1"),
    # A question word with no auxiliary: "what stories you know", "which one you like".
    (rf"^((?:what|which|how many|how much|where|when|why|who)(?: (?!{_AUX}\b)\w+)?) ({_SUBJECT}) ({_ASKED})\b",
     r"\1 do \2 \3"),
    (rf"^((?:what|which|how many|how much|where|when|why|who)(?: (?!{_AUX}\b)\w+)?) ({_SUBJECT}) "
     r"(can|could|will|would|should|did)\b", r"\1 \3 \2"),
    # A question word with the verb before its subject: "where go Milo", "what want the queen".
    (r"^(where|what|why|how) (go|goes|went|live|lives|lived|want|wants|wanted|find|finds|found|run|runs|ran|"
     r"cry|cries|cried|come|comes|came|hide|hides|hid)( the| a| his| her)? ([a-z]+)\s*(\?|$)", r"\1 did\3 \4 \2\5"),
    # "why Milo is crying", "where the kitten was going": the auxiliary after the subject.
    (r"^(where|what|why|how) ((?:the |a )?[a-z]+) (is|was|are|were) ([a-z]+ing|[a-z]+ed|sad|happy|afraid|angry|lost)"
     r"\b", r"\1 \3 \2 \4"),
    # An embedded question's order ("how old the king is", "why Pip cried"), as said when
    # passed on for someone else.
    (r"^(how old|how|what|where|who|which one) ((?:the |a )?[a-z]+) (is|are|was|were)\s*(\?|$)", r"\1 \3 \2\4"),
    (r"^(why|where|how|when) ((?:the |a )?[a-z]+) ([a-z]+ed|went|ran|came|cried|found|lost|knew|saw)\b",
     r"\1 did \2 \3"),
    # "how many story": the plural.
    (r"^how many (story|tale|gesture|joke|song|move)\b", r"how many \1s"),
    (r"\bhow many storys\b", "how many stories"),
    # "what gesture can you do": asking what there is, the plural.
    (r"^(what|which) (gesture|joke|song|move) (do|can|could|will) (you) (know|have|do|make|show|perform|tell)"
     r"(?: me| us)?\s*(\?|$)", r"\1 \2s \3 \4 \5\6"),
    (r"^(what|which) (story|tale) (do|can|could) (you) (know|have|tell|read)(?: me| us)?\s*(\?|$)",
     r"\1 stories \3 \4 \5\6"),
    # A modal or auxiliary left in front of its subject: "you can tell a story?".
    (rf"^({_SUBJECT}) (can|could|will|would|do|did|should) ((?:{_REQUESTED})\b.*)$", r"\2 \1 \3"),
    (r"^(you) ((?:know|like|have|remember)\b.*\?)$", r"do \1 \2"),
    # A gesture's label after the word: "show me gesture wave".
    (r"\b(show|do|make|perform)( me| us)? (?:a |the )?gesture (?!please|now|again|for|to|of|with|that|you|me)"
     r"([a-z]+)(\?|$)", r"\1\2 the \3 gesture\4"),
    # A missing article before a counted noun: "tell me story"; asking what there is, the
    # plural: "do you know gesture?".
    (r"\b(you (?:know|have)) (story|tale|gesture|joke|song|move)\b(?! of| about| with| called)", r"\1 any \2s"),
    (r"\b(tell|show|know|have|want|hear|read|sing|learn)( me| us)? (story|tale|gesture|joke|song)\b",
     r"\1\2 a \3"),
    (r"^(what|who|which) (is|are|was) (story|name|title|moral|end|ending|mood|lesson|characters?|places?) "
     r"(of|in|about)\b", r"\1 \2 the \3 \4"),
))


def learner(text: str) -> str:
    """``text`` with a learner's grammar repaired (see the module docstring); the text itself
    when no rule applies. Case is kept where nothing changed."""
    low = " ".join(text.lower().split())
    fixed = low
    for pattern, replacement in _LEARNER:
        fixed = pattern.sub(replacement, fixed)
    fixed = re.sub(r"\ba a\b", "a", fixed).replace("storys", "stories")
    if fixed == low:
        return text
    # The user's capitals back on the words kept (a name: "my name are Marco").
    capitals = {w.lower(): w for w in text.split() if w[:1].isupper()}
    return " ".join(capitals.get(w, w) if w != "i" else w for w in fixed.split())


def _join(tokens: list[str]) -> str:
    out = ""
    for tok in tokens:
        if out and (tok[:1].isalnum() or tok[:1] in "\"(“") or out and not tok[:1].isalnum() and out[-1:].isalnum() and tok[:1] in "-–&":
            out += " "
        out += tok
    return out


__all__ = ["CHAT_WORDS", "WHOLE_TURN", "Normaliser", "english_frequencies", "learner"]
