"""Discourse memory: what a conversation is about, and pronouns resolved against it.

The memory is a handful of session predicates (so it is kept in the session's event log
like every other predicate): ``last_story``, ``last_character``, ``last_he``, ``last_she``,
``last_place``, ``last_thing``, ``last_gesture`` and ``last_kind`` (which of them was
mentioned last). :meth:`Discourse.remember` updates it from a turn (what the user named,
else what the reply named, and the story or gesture an action used);
:meth:`Discourse.resolve` rewrites a sentence with its referents: "what did she do then?"
after Mira -> "what did Mira do then?", "who is in it?" after the storm story -> "who is in
The Storm at Greywater Castle?", "and the owl?" -> "tell me about the owl".
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

MEMORY = ("last_story", "last_character", "last_he", "last_she", "last_place", "last_thing",
          "last_gesture", "last_kind")
_KIND_SLOT = {"Story": "last_story", "Character": "last_character", "Place": "last_place",
              "Object": "last_thing", "Event": "", "Gesture": "last_gesture"}
_SKIP = frozenset(["a", "an", "the", "of", "and", "or", "to", "in", "on", "at", "by", "with", "from", "old", "little", "big", "small", "young", "wise", "good", "kind", "who", "got", "lost", "story", "tale", "one"])
_TITLE_WORDS = frozenset(["grandma", "grandpa", "king", "queen", "princess", "prince", "old", "mr", "mrs", "the", "sir", "lady"])
_STORY_HINT = re.compile(r"\b(in it|about|long|short|tell|read|take place|happen|end|sad|happy|scary|"
                         r"funny|moral|lesson|gestures?|characters?|places?|things|mood|emotions?|"
                         r"sentences|minutes|who is in|what is in|like it|that one|this one)\b", re.IGNORECASE)
_GESTURE_HINT = re.compile(r"\b(mean|means|again|show|label|rename|delete|remove|gesture|perform|do)\b", re.IGNORECASE)
_ELLIPSIS = re.compile(r"^\s*(?:and|what about|how about|and what about)\s+(.+?)\s*[?.!]*\s*$", re.IGNORECASE)
_PRONOUN = re.compile(r"\b(he|him|his|she|her|hers|it|that one|this one|that story|this story|"
                      r"the same one|that gesture|this gesture|the same gesture|that move|this move)\b", re.IGNORECASE)


@dataclass(frozen=True)
class Entry:
    kind: str      # Story, Character, Place, Object, Event, Gesture
    label: str
    story: str     # the story's title ("" for a story; a gesture's own name for a gesture)
    gender: str    # "m", "f" or ""
    aliases: tuple[tuple[str, ...], ...]


def _words(text: str) -> list[str]:
    return re.findall(r"[a-z0-9]+", text.lower().replace("'s", ""))


class Lexicon:
    """The names the robot knows, with the word sequences that mention each.

    A story is mentioned by its title, or by a word of its title no other title has followed
    by "story", "one" or "tale" ("the storm story"); a character, place or thing by its
    label, by a capitalised word of its label ("Milo", "Rowan") or by its label's last word
    when no other entry ends with it ("the owl"); a gesture by one of its labels.
    """

    def __init__(self, entries: Iterable[tuple[str, str, str, str]]):
        rows = list(entries)
        heads: dict[str, int] = {}
        for kind, label, _story, _g in rows:
            w = [x for x in _words(label) if x not in _SKIP]
            if w and kind not in ("Story", "Gesture"):
                heads[w[-1]] = heads.get(w[-1], 0) + 1
        title_words: dict[str, int] = {}
        for kind, label, _s, _g in rows:
            if kind == "Story":
                for x in set(_words(label)) - _SKIP:
                    title_words[x] = title_words.get(x, 0) + 1
        self.entries: list[Entry] = []
        for kind, label, story, gender in rows:
            words = _words(label)
            content = tuple(w for w in words if w not in _SKIP)
            aliases: set[tuple[str, ...]] = {tuple(words)}
            if content:
                aliases.add(content)
            if kind == "Story":
                for x in content:
                    if title_words.get(x) == 1:
                        for follow in ("story", "one", "tale"):
                            aliases.add((x, follow))
            elif kind == "Gesture":
                pass
            else:
                for raw in re.findall(r"[A-Za-z]+", label):
                    if raw[:1].isupper() and raw.lower() not in _TITLE_WORDS and raw.lower() not in _SKIP:
                        aliases.add((raw.lower(),))
                if content and heads.get(content[-1]) == 1 and kind != "Event":
                    aliases.add((content[-1],))
            self.entries.append(Entry(kind, label, story, gender, tuple(sorted(aliases, key=len, reverse=True))))
        # Which entries each word sequence is an alias of: a sentence is looked up by its own
        # word sequences instead of every alias being searched for in it (a turn asks twice).
        self._by_alias: dict[tuple[str, ...], list[int]] = {}
        self._always: list[int] = []  # entries with an empty alias (a label without words)
        for index, entry in enumerate(self.entries):
            for alias in entry.aliases:
                if not alias:
                    self._always.append(index)
                elif index not in self._by_alias.setdefault(alias, []):
                    self._by_alias[alias].append(index)
        self._lengths = sorted({len(a) for a in self._by_alias})
        self._cache: dict[tuple[str, tuple[str, ...] | None], tuple[tuple[int, Entry], ...]] = {}

    def mentions(self, text: str, kinds: Sequence[str] | None = None) -> list[tuple[int, Entry]]:
        """Entries ``text`` mentions, as (word position, entry), in the order said; a longer
        mention wins over the shorter ones inside it."""
        key = (text, tuple(kinds) if kinds is not None else None)
        cached = self._cache.get(key)
        if cached is None:
            cached = tuple(self._mentions(text, kinds))
            if len(self._cache) >= 4096:  # a bound, not an LRU: turns repeat few texts
                self._cache.clear()
            self._cache[key] = cached
        return list(cached)

    def _mentions(self, text: str, kinds: Sequence[str] | None) -> list[tuple[int, Entry]]:
        words = _words(text)
        # Every word sequence of the sentence that is some entry's alias, at its first position.
        first: dict[tuple[str, ...], int] = {}
        for n in self._lengths:
            for i in range(len(words) - n + 1):
                seq = tuple(words[i:i + n])
                if seq in self._by_alias and seq not in first:
                    first[seq] = i
        first[()] = 0
        candidates = set(self._always)
        for seq in first:
            candidates.update(self._by_alias.get(seq, ()))
        found: list[tuple[int, int, Entry]] = []
        for index in sorted(candidates):  # in the entries' order, as each is tried in turn
            e = self.entries[index]
            if kinds is not None and e.kind not in kinds:
                continue
            # An entry's longest alias the sentence says is the mention.
            alias = next(a for a in e.aliases if a in first)
            found.append((first[alias], len(alias), e))
        found.sort(key=lambda t: (t[0], -t[1]))
        out: list[tuple[int, Entry]] = []
        covered: set[int] = set()
        for i, n, e in sorted(found, key=lambda t: -t[1]):
            span = set(range(i, i + n))
            if span & covered and e.kind != "Story":
                continue
            covered |= span
            out.append((i, e))
        return sorted(out, key=lambda t: t[0])


class Discourse:
    """Remembers what a session talks about and resolves references against it."""

    def __init__(self, lexicon: Lexicon):
        self.lexicon = lexicon

    # -- resolving ------------------------------------------------------------------------
    def resolve(self, text: str, memory: Mapping[str, str], *, pronouns_only: bool = False) -> str:
        """``text`` with its pronouns and ellipsis replaced by what they refer to (itself when
        nothing is remembered). With ``pronouns_only``, "it" and ellipsis are left alone."""
        if not any(memory.get(k) for k in MEMORY):
            return text
        m = _ELLIPSIS.match(text)
        if m and re.match(r"(?i)(what|who|whom|where|why|how|when|which|did|does|do|is|was|are|were|can)\b", m.group(1)) \
                and text.lower().startswith("and "):
            m = None  # "and what does the queen want?": a question of its own, not "what about X"
        if m and not pronouns_only:
            rest = m.group(1)
            if self.lexicon.mentions(rest) or _PRONOUN.search(rest):
                return f"tell me about {self._replace(rest, memory, allow_it=True)}"
            return text
        return self._replace(text, memory, allow_it=not pronouns_only)

    def _replace(self, text: str, memory: Mapping[str, str], allow_it: bool) -> str:
        he = memory.get("last_he") or ""
        she = memory.get("last_she") or ""
        last_kind = memory.get("last_kind") or ""
        story = memory.get("last_story") or ""

        def it_target() -> str:
            gesture = memory.get("last_gesture") or ""
            if last_kind == "gesture" and gesture and _GESTURE_HINT.search(text):
                return f"the {gesture} gesture"
            if story and (last_kind == "story" or _STORY_HINT.search(text)):
                return story
            for kind, slot in (("thing", "last_thing"), ("place", "last_place"), ("character", "last_character")):
                if last_kind == kind and memory.get(slot):
                    return memory[slot]
            return story or ""

        def sub(m: re.Match) -> str:
            word = m.group(0)
            low = word.lower()
            if low in ("he", "him") and he:
                return he
            if low == "his" and he:
                return f"{he}'s"
            if low in ("she",) and she:
                return she
            if low in ("her", "hers") and she:
                # "what did she wish for" vs "her father": before a noun "her" is possessive.
                following = text[m.end():].split()[:1]
                nounish = bool(following) and following[0].lower().strip("?.!,") not in ("do", "did", "say", "go", "and", "")
                return f"{she}'s" if nounish else she
            if low in ("that gesture", "this gesture", "the same gesture", "that move", "this move"):
                # "what does that gesture mean?" after one was shown or talked about
                gesture = memory.get("last_gesture") or ""
                return f"the {gesture} gesture" if gesture else word
            if allow_it and low in ("it", "that one", "this one", "that story", "this story", "the same one"):
                before = text[:m.start()].strip().lower()
                after = text[m.end():].strip().lower()
                # "it is emma", "it was good", "i liked it", "do it again": not a reference.
                if low == "it" and (not before and re.match(r"^(is|was|s|has|looks|looked|means)\b", after)):
                    return word
                if low == "it" and re.search(r"\b(like|liked|love|loved|do|did)$", before):
                    return word
                if low == "it" and re.search(r"\b(which|what)( of (your|the))? (story|stories|tale|tales|one)\b", before):
                    return word  # "which story has a fisherman in it": the story asked for
                target = it_target()
                return target or word
            return word

        return _PRONOUN.sub(sub, text)

    # -- remembering ----------------------------------------------------------------------
    def remember(self, said: str, reply: str, actions: Sequence[object] = ()) -> dict[str, str]:
        """The memory predicates this turn changes."""
        out: dict[str, str] = {}
        found = self.lexicon.mentions(said)
        if not found:
            found = self.lexicon.mentions(reply)[:2]
        for _pos, e in found:
            self._note(e, out)
        for action in actions:
            name = type(action).__name__
            if name == "StartNarration":
                story = self._entry("Story", str(getattr(action, "story", "")))
                if story is not None:
                    self._note(story, out)
            elif name == "PerformGesture":
                gesture = self._entry("Gesture", str(getattr(action, "gesture", "")))
                if gesture is not None:
                    self._note(gesture, out)
        return out

    def _entry(self, kind: str, text: str) -> Entry | None:
        key = " ".join(text.split()).lower()
        for e in self.lexicon.entries:
            # A gesture row keeps the gesture's own name where others keep their story.
            names = (e.label.lower(), e.story.lower() if kind == "Gesture" else "")
            if e.kind == kind and key in names:
                return e
        hits = self.lexicon.mentions(text, kinds=(kind,))
        return hits[0][1] if hits else None

    def _note(self, e: Entry, out: dict[str, str]) -> None:
        slot = _KIND_SLOT.get(e.kind, "")
        if not slot:
            return
        out[slot] = e.label
        out["last_kind"] = {"Object": "thing"}.get(e.kind, e.kind.lower())
        if e.kind == "Character":
            if e.gender == "m":
                out["last_he"] = e.label
            elif e.gender == "f":
                out["last_she"] = e.label
        if e.story and e.kind not in ("Story", "Gesture"):
            out["last_story"] = e.story


__all__ = ["MEMORY", "Discourse", "Entry", "Lexicon"]
