"""The user's name (and age) in what follows "my name is", "I am", "call me" ...

"my name is lily and im 6" gives ``Name("Lily", age="6")``; "I am Mrs. Patel, I teach year 1."
gives ``Name("Mrs. Patel")``; "I am sad", "I am a teacher" or "I am 7" give no name (7 is an
age). The phrase ends at a clause boundary (a comma, "and", "but", "from", a verb the
sentence goes on with); titles keep their place ("Mrs.", "Dr", "Professor"). A word is not a
name when it says how someone is ("sad", "bored") or is a common English word that is not
one of the commonest first names; words the user capitalised are trusted more.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from narrob_agent.dialogue.normalise import english_frequencies

TITLES = {"mr": "Mr", "mrs": "Mrs", "ms": "Ms", "miss": "Miss", "dr": "Dr", "doctor": "Doctor",
          "prof": "Prof", "professor": "Professor", "sir": "Sir", "madam": "Madam", "mx": "Mx",
          "lady": "Lady", "lord": "Lord", "captain": "Captain", "uncle": "Uncle", "aunt": "Aunt",
          "auntie": "Auntie", "grandma": "Grandma", "grandpa": "Grandpa", "teacher": "Teacher"}
#: Words after which a name has ended ("lily and im 6", "Mrs. Patel from ...").
BOUNDARY = frozenset(["and", "but", "from", "of", "at", "in", "with", "who", "i", "i'm", "im", "iam", "am", "is", "my", "the", "a", "an", "so", "because", "cause", "here", "there", "aged", "age", "years", "year", "yrs", "teach", "teaching", "work", "working", "like", "love", "live", "living", "want", "wanna", "please", "thanks", "thank", "then", "too", "also", "now", "today,", "your", "you", "we", "our"])
#: Ways of being, never names ("I am sad").
STATES = frozenset(["sad", "happy", "bored", "tired", "sleepy", "scared", "afraid", "angry", "mad", "fine", "ok", "okay", "good", "great", "well", "sick", "ill", "hungry", "thirsty", "lonely", "excited", "cold", "hot", "busy", "ready", "done", "back", "here", "new", "lost", "confused", "sorry", "glad", "nervous", "upset", "grumpy", "cross", "silly", "a", "an", "the", "not", "very", "so", "really", "just", "feeling", "fed", "worried", "curious", "shy", "frightened", "alright", "awesome", "cool", "bad", "better", "sure", "only"])
#: Words that look common in English but are also common first names.
FIRST_NAMES = frozenset(["jake", "lily", "max", "rose", "grace", "mark", "jack", "will", "bob", "tom", "ben", "sam", "amy", "ruby", "oliver", "noah", "emma", "mia", "ava", "leo", "luna", "ella", "isla", "poppy", "daisy", "hope", "joy", "faith", "dean", "rich", "john", "paul", "peter", "james", "anna", "sofia", "sophia", "olivia", "chloe", "zoe", "kim", "pat", "bill", "art", "don", "ray", "joe", "jo", "ted"])
_AGE = re.compile(r"\b(?:i am|im|i'm|aged?)\s+(\d{1,3})\b|\b(\d{1,3})\s*(?:years?|yrs?)(?:\s+old)?\b", re.IGNORECASE)
_INTRO = re.compile(r"\b(?:my name is|my name's|my names|name is|i am called|i'm called|im called|"
                    r"call me|they call me|people call me|i am|i'm|im|it is|it's|its|this is)\s+(.+)$", re.IGNORECASE)


#: Number words an age is said in ("i am six", "im sevn", "i am sixx").
NUMBERS = {w: str(i) for i, w in enumerate(
    "zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen fifteen "
    "sixteen seventeen eighteen nineteen twenty".split())}
NUMBERS.update({"thirty": "30", "forty": "40", "fifty": "50", "sixty": "60", "seventy": "70",
                "eighty": "80", "ninety": "90"})
_YEARS = re.compile(r"^\s*(?:years?|yrs?|yo)\b", re.IGNORECASE)


def number(word: str, *, before_years: bool = False) -> str:
    """The digits a word says ("7", "seven", "sevn", "sixx", "twenty-one"), or "".

    A misspelling is one edit from a number word (after doubled letters are undone); a
    common English word is not taken for one ("fine", "nice") unless "years" follows."""
    low = word.lower().strip(".,!?")
    if low.isdigit() and len(low) <= 3:
        return low
    if "-" in low:
        tens, _, unit = low.partition("-")
        a, b = number(tens), number(unit)
        return str(int(a) + int(b)) if a and b and int(a) >= 20 and int(b) < 10 else ""
    if low in NUMBERS:
        return NUMBERS[low]
    if len(low) < 3 or not low.isalpha():
        return ""
    if english_frequencies().get(low, 0) > 200_000 and not before_years:
        return ""
    from rapidfuzz.distance import DamerauLevenshtein

    single = re.sub(r"(.)\1+", r"\1", low)
    if single in NUMBERS and single != low:
        return NUMBERS[single]
    near = [w for w in NUMBERS if abs(len(w) - len(low)) <= 1 and len(w) >= 4
            and DamerauLevenshtein.distance(low, w) <= 1]
    return NUMBERS[near[0]] if len(near) == 1 else ""


def age(text: str) -> str:
    """The age in "i am 6", "im sevn", "i'm nine years old", "aged seven", or ""."""
    found = _AGE.search(text)
    if found:
        return found.group(1) or found.group(2)
    m = re.search(r"\b(?:i am|im|i'm|aged?|age is)\s+([A-Za-z-]+)(.*)$", text, re.IGNORECASE)
    if m:
        return number(m.group(1), before_years=bool(_YEARS.match(m.group(2))))
    m = re.search(r"\b([A-Za-z-]+)\s+(?:years?|yrs?)(?:\s+old)?\b", text, re.IGNORECASE)
    return number(m.group(1), before_years=True) if m else ""


_MY_X_IS = re.compile(r"\b(my)\s+([a-z]{3,5})\s+(is|iz)\b", re.IGNORECASE)


def fix_intro(text: str) -> str:
    """ "my naim is Zoe", "my nmae is Zoe": a rare word two edits from "name" between "my"
    and "is" is "name" ("my mum is", "my aim is" stay)."""
    from rapidfuzz.distance import DamerauLevenshtein

    def sub(m: re.Match) -> str:
        word = m.group(2).lower()
        if word != "name" and english_frequencies().get(word, 0) < 1_000_000 and \
                DamerauLevenshtein.distance(word, "name") <= 2 and word[0] in "nm":
            return f"{m.group(1)} name is"
        return m.group(0)

    return _MY_X_IS.sub(sub, text)


@dataclass(frozen=True)
class Name:

    name: str
    age: str = ""


def extract(text: str, *, introduced: bool = True) -> Name | None:
    """The name in ``text``; with ``introduced`` False the whole text may be the name
    ("oliver" answering "what is your name?")."""
    text = " ".join(text.replace("\u2019", "'").split())
    m = _INTRO.search(text)
    rest = m.group(1) if m else (text if not introduced else "")
    if not rest:
        return None
    years = age(text)
    words = re.findall(r"[A-Za-z][A-Za-z'-]*\.?|\d+|[,;:!?]", rest)
    picked: list[str] = []
    for k, w in enumerate(words):
        bare = w.rstrip(".").lower()
        if w.isdigit() and not picked and years:
            return Name("", years)  # "im 7": an age in digits, not a name
        if w in ",;:!?" or w.isdigit():
            break
        if picked and bare in BOUNDARY:
            break
        if not picked and bare in TITLES:
            picked.append(TITLES[bare] + ("." if w.endswith(".") or bare in ("mr", "mrs", "ms", "dr") else ""))
            continue
        if not picked and (bare in BOUNDARY | STATES or number(bare, before_years=bool(
                words[k + 1:k + 2] and _YEARS.match(words[k + 1])))):
            return Name("", years) if years else None  # "i am sixx": an age, not a name
        if len(picked) >= 3 or not _name_like(w, bare, strict=not picked):
            break
        picked.append(w if w.endswith(".") and len(bare) <= 3 else w.rstrip("."))
        if w.endswith(".") and len(bare) > 3:  # a full stop after a name ends the sentence
            break
    names = [p for p in picked if p.rstrip(".") not in TITLES.values()]
    if not names:
        return None
    out = " ".join(_cap(p) for p in picked)
    return Name(out, years)


def _name_like(word: str, bare: str, strict: bool) -> bool:
    if bare in STATES or bare in BOUNDARY:
        return False
    if word[:1].isupper() or bare in FIRST_NAMES:
        return True
    freq = english_frequencies().get(bare, 0)
    if freq and re.search(r"[a-z]{3}(ing|ed)$", bare):
        return False  # "i am researching social robots": a verb, not a name
    # A lowercase word that is a common English word is more likely not a name ("i am
    # reading"); rare or unknown words are names ("jojo", "emma").
    return freq < (20_000_000 if strict else 5_000_000)


def _cap(word: str) -> str:
    return "-".join(p[:1].upper() + p[1:] for p in word.split("-")) if word.islower() else word


__all__ = ["NUMBERS", "Name", "age", "extract", "fix_intro", "number"]
