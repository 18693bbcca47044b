"""python-aiml's Kernel, extended into the S-AIML interpreter.

What changes from python-aiml 0.9.3 and why:

* **States.** Categories are kept in one pattern tree per (kind, state). A turn is matched in
  the session's current state first and then in the global tree, so a state's ``*`` beats a
  global exact pattern (python-aiml's ``topic`` would give the state the lowest priority).
  Event categories live in their own trees, which user text can never reach.
* **Matching.** Input is normalised once into words (contractions expanded, punctuation and
  symbols dropped, capped length); the matcher returns the captures of every wildcard with
  the match, so two consecutive stars both capture (python-aiml loses the first) and
  captures keep the user's spelling without punctuation. ``<that>`` is compared with the
  last sentence of the previous reply, as AIML 1.0.1 says, not the whole reply.
* **Conditions** compare case-insensitively (``yes`` = ``YES``).
* **Safety.** ``<system>``, ``<learn>``, ``<gossip>`` and ``<javascript>`` processors are
  removed (the compiler refuses them too); chained ``<srai>`` is capped.
* **S-AIML tags** append typed actions to the turn or run a read-only named query; they
  never drive the robot or write the knowledge base.

The kernel is shared by every session; python-aiml keeps predicates per session id and its
lock serialises turns.
"""

from __future__ import annotations

import logging
import re
import unicodedata
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import aiml
from aiml.PatternMgr import PatternMgr

from narrob_agent.dialogue import actions as A
from narrob_agent.dialogue.events import ActionRequested, Failure, PredicateSet, RuleMatched
from narrob_agent.dialogue.saiml import GLOBAL, Category

log = logging.getLogger(__name__)

#: Longest user turn looked at (characters) and most words matched; the rest is dropped.
MAX_INPUT_CHARS = 2000
MAX_WORDS = 48
#: Most sentences answered in one turn.
MAX_SENTENCES = 4
#: Most nested <srai>/<sr> in one turn.
MAX_SRAI = 10
#: Internal predicates python-aiml keeps per session (never logged as events).
_INTERNAL = ("_inputHistory", "_outputHistory", "_inputStack")

#: Contractions python-aiml's ``normal`` substitutions lack (added to them at start-up).
EXTRA_CONTRACTIONS = {
    "that's": "that is", "there's": "there is", "here's": "here is", "let's": "let us",
    "doesn't": "does not", "how's": "how is", "what're": "what are", "who're": "who are",
    "that'll": "that will", "i'd've": "i would have", "needn't": "need not", "mustn't": "must not",
}

#: Politeness and address around a request, dropped before matching (while words remain):
#: "NarRob, could you please tell me a story?" matches TELL ME A STORY. BOT_NAME stands for
#: the bot's name. Kept here beside the normaliser, like python-aiml's substitutions.
LEADING_FILLERS: tuple[tuple[str, ...], ...] = tuple(tuple(p.split()) for p in (
    "PLEASE", "HEY", "OK", "OKAY", "SO", "NOW", "AND", "FINE", "WHATEVER", "ALRIGHT", "BOT_NAME", "DEAR BOT_NAME",
    "CAN YOU", "COULD YOU", "WOULD YOU", "WILL YOU", "I WANT YOU TO", "I WOULD LIKE YOU TO",
    "WOULD YOU MIND", "KINDLY"))
TRAILING_FILLERS: tuple[tuple[str, ...], ...] = tuple(tuple(p.split()) for p in (
    "PLEASE", "BOT_NAME", "FOR ME", "THANKS", "THANK YOU", "NOW", "ANYWAY", "THOUGH"))

_POSSESSIVE = re.compile(r"(?<=\w)['\u2019]s\b", re.IGNORECASE)


def clean_text(text: str) -> str:
    """User text made safe to look at: control characters gone, length capped.

    Markup stays as plain text (it is never parsed); format characters (zero-width joiners,
    bidi controls) are dropped with the control characters.
    """
    if not isinstance(text, str):
        text = str(text)
    text = text[:MAX_INPUT_CHARS]
    out = []
    for ch in text:
        cat = unicodedata.category(ch)
        if cat in ("Cc", "Cf", "Cs", "Co", "Cn"):
            out.append(" " if ch in "\t\n\r\x0b\x0c" else "")
        else:
            out.append(ch)
    return " ".join("".join(out).split())


#: Words that alone make no sentence but address or lead into the next one ("NarRob! Pay
#: attention...", "Okay. End of gesture"): such a part is joined to the sentence after it.
ADDRESS_WORDS = frozenset(["ok", "okay", "so", "now", "please", "dear", "well", "um", "uh", "hmm", "and",
                           "fine", "whatever", "alright", "right"])


_SENTENCE_END = re.compile(r"(?<!\bMr\.)(?<!\bMrs\.)(?<!\bMs\.)(?<!\bDr\.)(?<!\bSt\.)(?<!\bmr\.)"
                           r"(?<!\bmrs\.)(?<!\bdr\.)(?<!\bProf\.)(?<!\b[A-Z]\.)(?<=[.!?])\s+")


def split_sentences(text: str, bot_name: str = "NarRob") -> list[str]:
    """Sentences of a user turn (at most :data:`MAX_SENTENCES`; the last takes the rest).

    A part made only of the bot's name and :data:`ADDRESS_WORDS` is joined to the next
    sentence, so "NarRob! Pay attention to this new gesture!" is one request."""
    # A full stop after a title or an initial ends no sentence ("I am Mrs. Patel, ...").
    raw = [p.strip() for p in _SENTENCE_END.split(text) if p.strip()]
    address = ADDRESS_WORDS | {bot_name.lower()}
    parts: list[str] = []
    carry = ""
    for i, part in enumerate(raw):
        words = re.findall(r"[^\W_]+", part.lower())
        if i < len(raw) - 1 and words and all(w in address for w in words):
            carry += part + " "
            continue
        parts.append(carry + part)
        carry = ""
    if len(parts) > MAX_SENTENCES:
        parts = parts[:MAX_SENTENCES - 1] + [" ".join(parts[MAX_SENTENCES - 1:])]
    return parts or ([text] if text else [])


def last_sentence(text: str) -> str:
    parts = [p for p in re.split(r"(?<=[.!?])\s+", text.strip()) if p.strip()]
    return parts[-1] if parts else ""


def _word_chars(word: str) -> str:
    return "".join(ch for ch in word if unicodedata.category(ch)[0] in "LN")


@dataclass
class _Frame:
    """One match being processed: the words it saw and what each wildcard captured."""

    words: tuple[list[str], list[str], list[str]]  # display words of input, that, topic
    captures: tuple
    source: str


@dataclass
class TurnContext:
    """What one turn collects while templates run (created and read by the engine)."""

    query: Callable[[str, dict], list[str]] | None
    actions: list = field(default_factory=list)
    events: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    depth: int = 0
    global_scope: int = 0  # > 0 inside <srai scope="global">: match the global tree only
    understood: bool = True  # False once a template sets understood=no (a fallback)
    weak: bool = False       # a template set understood=weak: a look-up found nothing


class StateBrain(PatternMgr):
    """python-aiml's pattern tree with a matcher that also returns every wildcard's capture."""

    def match_words(self, words: Sequence[str], that: Sequence[str], topic: Sequence[str]):
        """``(template, captures)`` for upper-case word lists, or ``(None, ())``.

        Priority is AIML's (``_``, exact word, bot name, ``*``; shortest wildcard first).
        Captures are ``(segment, start, end)`` with segment 0 input, 1 that, 2 topic.
        """
        if not words:
            return None, ()
        seqs = (list(words), list(that) or ["ULTRABOGUSDUMMYTHAT"],
                list(topic) or ["ULTRABOGUSDUMMYTOPIC"])
        found = self._walk(self._root, seqs, 0, 0, ())
        return found if found is not None else (None, ())

    def _walk(self, node: dict, seqs, seg: int, pos: int, caps: tuple):
        words = seqs[seg]
        if pos == len(words):
            if seg < 2:
                child = node.get(self._THAT if seg == 0 else self._TOPIC)
                if child is not None:
                    found = self._walk(child, seqs, seg + 1, 0, caps)
                    if found is not None:
                        return found
                return None
            template = node.get(self._TEMPLATE)
            return (template, caps) if template is not None else None
        first = words[pos]
        under = node.get(self._UNDERSCORE)
        if under is not None:
            for end in range(pos + 1, len(words) + 1):
                found = self._walk(under, seqs, seg, end, caps + ((seg, pos, end),))
                if found is not None:
                    return found
        child = node.get(first)
        if child is not None:
            found = self._walk(child, seqs, seg, pos + 1, caps)
            if found is not None:
                return found
        bot = node.get(self._BOT_NAME)
        if bot is not None and first == self._botName.upper():
            found = self._walk(bot, seqs, seg, pos + 1, caps)
            if found is not None:
                return found
        star = node.get(self._STAR)
        if star is not None:
            for end in range(pos + 1, len(words) + 1):
                found = self._walk(star, seqs, seg, end, caps + ((seg, pos, end),))
                if found is not None:
                    return found
        return None


class SAimlKernel(aiml.Kernel):
    """The S-AIML interpreter: python-aiml's element processors plus the dialect's tags."""

    _REFUSED_PROCESSORS = ("system", "learn", "gossip", "javascript")

    def __init__(self, bot_name: str = "NarRob"):
        super().__init__()
        self.verbose(False)
        for name in self._REFUSED_PROCESSORS:
            self._elementProcessors.pop(name, None)
        self._brains: dict[tuple[str, str], StateBrain] = {}
        self._word_cache: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {}
        self._filler_cache: tuple[str, list[list[str]], list[list[str]]] | None = None
        for short, long in EXTRA_CONTRACTIONS.items():
            self._subbers["normal"][short] = long
        self._ctx: TurnContext | None = None
        self.setBotPredicate("name", bot_name)
        self._elementProcessors.update({
            "transition": self._processTransition,
            "query": self._processQuery,
            "param": self._processTemplate,
            "condition": self._processConditionFolded,
            "star": self._processCapture(0),
            "thatstar": self._processCapture(1),
            "topicstar": self._processCapture(2),
            "sr": self._processSrShort,
            "srai": self._processSraiCapped,
        })
        # Every action tag, from its one declaration in actions.py.
        for tag, decl in A.TAGS.items():
            self._elementProcessors[tag] = self._action(decl)

    # -- loading --------------------------------------------------------------------------
    def load(self, categories: Sequence[Category]) -> None:
        """Add compiled categories (replacing ones with the same key)."""
        for cat in categories:
            brain = self._brains.get((cat.kind, cat.state))
            if brain is None:
                brain = self._brains[(cat.kind, cat.state)] = StateBrain()
                brain.setBotName(self.getBotPredicate("name"))
            brain.add((cat.pattern, cat.that, cat.topic), cat.template)

    def setBotPredicate(self, name, value):
        super().setBotPredicate(name, value)
        if name == "name":
            for brain in getattr(self, "_brains", {}).values():
                brain.setBotName(value)

    def numCategories(self) -> int:
        return sum(b.numTemplates() for b in self._brains.values())

    def states(self) -> set[str]:
        return {state for (_kind, state) in self._brains}

    # -- sessions: the public face the engine uses (only this module knows python-aiml) ----
    @property
    def lock(self):
        """The lock every turn holds while it runs (python-aiml's respond lock)."""
        return self._respondLock

    @contextmanager
    def running(self, ctx: TurnContext):
        """Hold the lock and collect a turn's actions and events into ``ctx``."""
        with self._respondLock:
            self._ctx = ctx
            try:
                yield self
            finally:
                self._ctx = None

    def install_session(self, session_id: str, predicates: dict, inputs: Sequence[str],
                        replies: Sequence[str]) -> None:
        """Start ``session_id`` afresh with these predicates and recent exchanges."""
        self._deleteSession(session_id)
        self._addSession(session_id)
        session = self._sessions[session_id]
        session.update(predicates)
        session[self._inputHistory] = list(inputs)
        session[self._outputHistory] = list(replies)

    def drop_session(self, session_id: str) -> None:
        self._deleteSession(session_id)

    def has_session(self, session_id: str) -> bool:
        return session_id in self._sessions

    def predicates(self, session_id: str) -> dict[str, str]:
        """A session's predicates without python-aiml's internal ones."""
        return {k: v for k, v in self._sessions.get(session_id, {}).items() if not k.startswith("_")}

    def predicate(self, name: str, session_id: str) -> str:
        value = self._sessions.get(session_id, {}).get(name, "")
        return value if isinstance(value, str) else ""

    def remember_input(self, session_id: str, text: str) -> None:
        history = self.getPredicate(self._inputHistory, session_id)
        history.append(text)
        del history[:-self._maxHistorySize]

    def remember_reply(self, session_id: str, text: str) -> None:
        out = self.getPredicate(self._outputHistory, session_id)
        out.append(text)
        del out[:-self._maxHistorySize]

    def snapshot(self, session_id: str) -> dict:
        """A copy of a session's state, to try a reading of a sentence and undo it."""
        data = self._sessions.get(session_id, {})
        return {k: (list(v) if isinstance(v, list) else v) for k, v in data.items()}

    def restore(self, session_id: str, snapshot: dict) -> None:
        session = self._sessions.setdefault(session_id, {})
        session.clear()
        session.update({k: (list(v) if isinstance(v, list) else v) for k, v in snapshot.items()})

    @property
    def bot_name(self) -> str:
        return self.getBotPredicate("name")

    def vocabulary(self) -> set[str]:
        """Every word of every pattern (what spelling correction corrects towards)."""
        words: set[str] = set()

        def walk(node):
            for key, child in node.items():
                if isinstance(key, str) and key.isalpha() and key.isupper():
                    words.add(key)
                if isinstance(child, dict):
                    walk(child)

        for (kind, _state), brain in self._brains.items():
            if kind == "input":
                walk(brain._root)
        return words

    # -- predicates as events ---------------------------------------------------------------
    def setPredicate(self, name, value, sessionID=aiml.Kernel._globalSessionID):
        if name == "understood":  # <set name="understood">no</set>: a fallback said so
            value = str(value).strip().lower()
            if self._ctx is not None and value == "no":
                self._ctx.understood = False
            elif self._ctx is not None and value == "weak":
                self._ctx.weak = True
            return
        super().setPredicate(name, value, sessionID)
        if self._ctx is not None and name not in _INTERNAL:
            self._ctx.events.append(PredicateSet(str(name), str(value)))

    # -- normalising and matching ---------------------------------------------------------
    def words(self, text: str) -> tuple[list[str], list[str]]:
        """(upper-case words for matching, the same words as the user spelled them)."""
        cached = self._word_cache.get(text)
        if cached is None:
            cached = self._words(text)
            if len(self._word_cache) >= 4096:  # a bound, not an LRU: turns repeat few texts
                self._word_cache.clear()
            self._word_cache[text] = cached
        return list(cached[0]), list(cached[1])

    def _words(self, text: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
        text = text.replace("\u2019", "'").replace("\u2018", "'")  # typographic apostrophes
        text = self._subbers["normal"].sub(text)
        text = _POSSESSIVE.sub("", text)
        display = []
        for raw in text.split():
            # Punctuation and symbols separate words ("well-known" -> "well known").
            pieces = re.split(r"[^\w]+|_", raw)
            display += [p for p in (_word_chars(x) for x in pieces) if p]
        display = display[:MAX_WORDS]
        return tuple(w.upper() for w in display), tuple(display)

    def strip_fillers(self, words: list[str], display: list[str]) -> tuple[list[str], list[str]]:
        """Drop :data:`LEADING_FILLERS` and :data:`TRAILING_FILLERS` while other words remain."""
        leading, trailing = self._fillers()
        changed = True
        while changed and len(words) > 1:
            changed = False
            for p in leading:
                if len(words) > len(p) and words[:len(p)] == p:
                    words, display, changed = words[len(p):], display[len(p):], True
                    break
            for p in trailing:
                if len(words) > len(p) and words[-len(p):] == p:
                    words, display, changed = words[:-len(p)], display[:-len(p)], True
                    break
        return words, display

    def _fillers(self) -> tuple[list[list[str]], list[list[str]]]:
        """The filler phrases with BOT_NAME as the bot's name, made once per name."""
        bot = self.getBotPredicate("name").upper()
        cached = self._filler_cache
        if cached is None or cached[0] != bot:
            def resolve(phrases):
                return [[bot if w == "BOT_NAME" else w for w in phrase] for phrase in phrases]
            cached = self._filler_cache = (bot, resolve(LEADING_FILLERS), resolve(TRAILING_FILLERS))
        return cached[1], cached[2]

    def match(self, kind: str, text: str, session_id: str):
        """Find the category for ``text`` in the session's state, then globally."""
        words, display = self.words(text)
        if kind == "input":
            words, display = self.strip_fillers(words, display)
        replies = self.getPredicate(self._outputHistory, session_id)
        that_words, that_display = self.words(last_sentence(replies[-1]) if replies else "")
        topic_words, topic_display = self.words(self.getPredicate("topic", session_id))
        state = self.getPredicate("state", session_id) or GLOBAL
        if self._ctx is not None and self._ctx.global_scope:
            state = GLOBAL
        for where in ((state, GLOBAL) if state != GLOBAL else (GLOBAL,)):
            brain = self._brains.get((kind, where))
            if brain is None:
                continue
            template, caps = brain.match_words(words, that_words, topic_words)
            if template is not None:
                return template, _Frame((display, that_display, topic_display), caps,
                                        template[1].get("source", "")), where, " ".join(words)
        return None, None, state, " ".join(words)

    def _respond(self, input_, sessionID):
        """One sentence (or one srai) answered; called by respond() and by <srai>."""
        return self.answer("input", input_, sessionID)

    def answer(self, kind: str, text: str, session_id: str) -> str:
        ctx = self._ctx
        if not text.strip():
            return ""
        if ctx is not None:
            if ctx.depth > MAX_SRAI:
                ctx.events.append(Failure(f"more than {MAX_SRAI} chained srai at {text[:60]!r}"))
                return ""
            ctx.depth += 1
        try:
            template, frame, state, pattern = self.match(kind, text, session_id)
            if template is None:
                return ""
            if ctx is not None:
                ctx.events.append(RuleMatched(frame.source, state, pattern))
                ctx.frames.append(frame)
            try:
                return " ".join(self._processElement(template, session_id).split())
            finally:
                if ctx is not None:
                    ctx.frames.pop()
        finally:
            if ctx is not None:
                ctx.depth -= 1

    # -- AIML fixes ----------------------------------------------------------------------
    def _processCapture(self, segment: int):
        def process(elem, sessionID):
            try:
                index = int(elem[1].get("index", "1"))
            except ValueError:
                index = 1
            if self._ctx is None or not self._ctx.frames:
                return ""
            frame = self._ctx.frames[-1]
            caps = [c for c in frame.captures if c[0] == segment]
            if not 1 <= index <= len(caps):
                return ""
            _seg, start, end = caps[index - 1]
            return " ".join(frame.words[segment][start:end])
        return process

    def _processSrShort(self, elem, sessionID):
        return self._respond(self._processCapture(0)(["star", {}], sessionID), sessionID)

    def _processSraiCapped(self, elem, sessionID):
        text = "".join(self._processElement(e, sessionID) for e in elem[2:])
        scoped = elem[1].get("scope") == "global" and self._ctx is not None
        if scoped:
            self._ctx.global_scope += 1
        try:
            return self._respond(text, sessionID)
        finally:
            if scoped:
                self._ctx.global_scope -= 1

    def _processConditionFolded(self, elem, sessionID):
        """<condition> with values compared case- and space-insensitively."""
        def same(name, value):
            return " ".join(str(self.getPredicate(name, sessionID)).split()).casefold() == \
                " ".join(value.split()).casefold()

        attrs = elem[1]
        body = elem[2:]
        if "name" in attrs and "value" in attrs:
            if same(attrs["name"], attrs["value"]):
                return "".join(self._processElement(e, sessionID) for e in body)
            return ""
        items = [e for e in body if e[0] == "li"]
        for li in items:
            li_attrs = li[1]
            if "value" not in li_attrs:
                return self._processElement(li, sessionID)  # the default item
            name = attrs.get("name", li_attrs.get("name"))
            if same(name, li_attrs["value"]):
                return self._processElement(li, sessionID)
        return ""

    # -- S-AIML tags ---------------------------------------------------------------------
    def _content(self, elem, sessionID) -> str:
        return " ".join("".join(self._processElement(e, sessionID) for e in elem[2:]).split())

    def _action(self, decl: A.Declaration) -> Callable:
        def process(elem, sessionID):
            values = {name: value.strip() for name, value in elem[1].items()}
            rest = []
            for e in elem[2:]:
                if e[0] == "param":
                    values[e[1]["name"]] = self._content(e, sessionID)
                else:
                    rest.append(e)
            content = " ".join("".join(self._processElement(e, sessionID) for e in rest).split())
            if content:  # the content is the first required argument not given otherwise
                first = next((a for a in decl.args if decl.required(a) and a.name not in values), None)
                if first is not None:
                    values[first.name] = content
            action = decl.make(values)
            if self._ctx is not None:
                self._ctx.actions.append(action)
                self._ctx.events.append(ActionRequested(action.to_json()))
            return ""
        return process

    def _processTransition(self, elem, sessionID):
        self.setPredicate("state", elem[1]["to"].strip(), sessionID)
        return ""

    def _processQuery(self, elem, sessionID):
        """Run a named, read-only query; parameters are bound values, never query text."""
        params = {}
        for p in elem[2:]:
            if p[0] == "param":
                params[p[1]["name"]] = self._content(p, sessionID)
        name = elem[1]["name"]
        if self._ctx is None or self._ctx.query is None:
            rows: list[str] = []
        else:
            rows = [str(r) for r in self._ctx.query(name, params)]
        if "limit" in elem[1]:
            rows = rows[:int(elem[1]["limit"])]
        text = join_list(rows)
        target = elem[1].get("as")
        if target:
            self.setPredicate(target, text, sessionID)
            self.setPredicate(f"{target}_count", str(len(rows)), sessionID)
        if not rows and "empty" in elem[1]:
            return elem[1]["empty"]
        return text


def join_list(items: Sequence[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    items = [i for i in items if i]
    if len(items) <= 1:
        return items[0] if items else ""
    return ", ".join(items[:-1]) + " and " + items[-1]


__all__ = ["SAimlKernel", "StateBrain", "TurnContext", "clean_text", "join_list", "split_sentences"]
