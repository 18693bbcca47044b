"""The S-AIML compiler: reads ``kb/aiml/*.aiml``, validates every element and attribute, and
turns the categories into python-aiml template trees.

S-AIML is AIML 1.0.1 (as python-aiml runs it) plus interaction states, an ontology query tag
and action tags; ``docs/s-aiml.md`` is the reference. python-aiml's own loader prints a parse
error and skips the category; this compiler instead raises :class:`NarrobError` naming the
file and the line, and refuses tags that run commands or read files (``<system>``,
``<learn>``, ``<gossip>``, ``<javascript>``).

Organisation: :func:`parse_file` builds a small tree of :class:`_Node` with line numbers
(expat), :class:`_Checker` walks it and emits :class:`Category` objects, and
:func:`compile_dir` compiles a folder and checks what needs every file (state names used by
``<transition>``, duplicate categories).
"""

from __future__ import annotations

import re
import unicodedata
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

from narrob_agent.dialogue.actions import TAGS as ACTION_DECLS
from narrob_agent.dialogue.actions import parse_bool
from narrob_agent.errors import NarrobError

#: Tags refused anywhere in a template: they run commands, read files or learn from users.
REFUSED = {
    "system": "runs shell commands",
    "learn": "loads files",
    "gossip": "stores what users say",
    "javascript": "runs scripts",
    "eval": "runs code",
    "sraix": "calls external services",
}

#: Template elements: name -> (required attributes, optional attributes, may have content).
_AIML_TAGS: dict[str, tuple[frozenset, frozenset, bool]] = {}


def _tag(name: str, required: str = "", optional: str = "", content: bool = False) -> None:
    _AIML_TAGS[name] = (frozenset(required.split()), frozenset(optional.split()), content)


# AIML 1.0.1 as python-aiml runs it (without the refused tags).
for _n in ("formal", "gender", "lowercase", "person", "person2", "sentence",
           "think", "uppercase", "random"):
    _tag(_n, content=True)
for _n in ("date", "id", "size", "sr", "version"):
    _tag(_n)
_tag("srai", optional="scope", content=True)
_tag("bot", "name")
_tag("get", "name")
_tag("set", "name", content=True)
_tag("condition", optional="name value", content=True)
_tag("li", optional="name value", content=True)
for _n in ("star", "thatstar", "topicstar", "input", "that"):
    _tag(_n, optional="index")
# The S-AIML extensions.
_tag("transition", "to")
_tag("query", "name", "as empty limit", content=True)
_tag("param", "name", content=True)
# The action tags, from their declarations: each argument is an attribute, a <param> or
# (the first one not given otherwise) the tag's content.
for _decl in ACTION_DECLS.values():
    _tag(_decl.tag, optional=" ".join(a.name for a in _decl.args), content=bool(_decl.args))

#: The S-AIML tags that ask for an action (the rest of the extensions are query/transition).
ACTION_TAGS = tuple(ACTION_DECLS)
TEMPLATE_TAGS = frozenset(_AIML_TAGS)

#: The name of the global (state-less) group of categories.
GLOBAL = "global"
_STATE_NAME = re.compile(r"^[a-z][a-z0-9_]{0,40}$")
_PRED_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,40}$")


@dataclass(frozen=True)
class Category:
    """One compiled category.

    ``state`` is the interaction state it belongs to (``"global"`` for none); ``kind`` is
    ``"input"`` for user input or ``"event"`` for an outcome the agent reports (never
    reachable from user text); ``pattern``/``that``/``topic`` are normalised upper-case
    word patterns; ``template`` is the python-aiml element tree; ``source`` is ``file:line``.
    """

    state: str
    kind: str
    pattern: str
    that: str
    topic: str
    template: list = field(compare=False, hash=False, repr=False)
    source: str = ""


@dataclass(frozen=True)
class CompiledKB:
    """Everything compiled from a folder: the categories and the states they name."""

    categories: tuple[Category, ...]
    states: frozenset[str]
    files: tuple[str, ...]


@dataclass
class _Node:
    tag: str
    attrs: dict[str, str]
    line: int
    children: list = field(default_factory=list)  # _Node | str


def _error(where: str, line: int, message: str) -> NarrobError:
    return NarrobError(f"{where}:{line}: {message}")


def parse_file(path: Path, text: str | None = None) -> _Node:
    """Parse one S-AIML file into a tree with line numbers (malformed XML fails with file:line)."""
    where = str(path)
    if text is None:
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise NarrobError(f"{where}: cannot read: {exc.strerror}") from None
    else:
        data = text.encode("utf-8")
    parser = xml.parsers.expat.ParserCreate("utf-8")
    # Entities stay unexpanded: a knowledge base file never needs DTDs.
    parser.SetParamEntityParsing(xml.parsers.expat.XML_PARAM_ENTITY_PARSING_NEVER)
    root = _Node("#document", {}, 1)
    stack = [root]

    def start(tag, attrs):
        node = _Node(tag, dict(attrs), parser.CurrentLineNumber)
        stack[-1].children.append(node)
        stack.append(node)

    def end(_tag):
        stack.pop()

    def chars(data_):
        children = stack[-1].children
        if children and isinstance(children[-1], str):
            children[-1] += data_
        else:
            children.append(data_)

    def doctype(*_args):
        raise _error(where, parser.CurrentLineNumber, "DOCTYPE declarations are not allowed")

    def entity(*_args):
        raise _error(where, parser.CurrentLineNumber, "entity declarations are not allowed")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = entity
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as exc:
        raise _error(where, exc.lineno, f"malformed XML: {xml.parsers.expat.errors.messages[exc.code]}"
                     ) from None
    elements = [c for c in root.children if isinstance(c, _Node)]
    if len(elements) != 1 or elements[0].tag != "aiml":
        raise _error(where, elements[0].line if elements else 1, "the root element must be <aiml>")
    return elements[0]


def normalise_pattern_text(text: str) -> list[str] | None:
    """Upper-case words of a pattern, or None when a word holds characters a pattern cannot."""
    words = text.split()
    out = []
    for word in words:
        if word in ("*", "_"):
            out.append(word)
            continue
        if not all(unicodedata.category(ch)[0] in "LN" for ch in word):
            return None
        out.append(word.upper())
    return out


class _Checker:
    """Validates one file's tree and collects its categories."""

    def __init__(self, where: str, queries: dict[str, tuple[str, ...]] | None):
        self.where = where
        self.queries = queries
        self.categories: list[Category] = []
        self.transitions: list[tuple[str, int]] = []
        self.states: set[str] = set()

    def fail(self, node: _Node, message: str) -> NarrobError:
        return _error(self.where, node.line, message)

    def check_attrs(self, node: _Node, required: frozenset, optional: frozenset) -> None:
        for a in sorted(required):
            if a not in node.attrs:
                raise self.fail(node, f"<{node.tag}> needs the attribute {a!r}")
        for a in node.attrs:
            if a not in required and a not in optional and not a.startswith("xml:"):
                allowed = ", ".join(sorted(required | optional)) or "none"
                raise self.fail(node, f"<{node.tag}> has an unknown attribute {a!r} (allowed: {allowed})")

    def no_text(self, node: _Node, where: str) -> None:
        for c in node.children:
            if isinstance(c, str) and c.strip():
                raise self.fail(node, f"text {c.strip()[:30]!r} is not allowed directly inside {where}")

    # -- structure ------------------------------------------------------------------------
    def run(self, root: _Node) -> None:
        self.check_attrs(root, frozenset(), frozenset({"version", "xmlns"}))
        self.no_text(root, "<aiml>")
        for child in root.children:
            if isinstance(child, str):
                continue
            if child.tag == "category":
                self.category(child, GLOBAL, "")
            elif child.tag in ("state", "topic"):
                self.group(child)
            else:
                raise self.fail(child, f"unknown element <{child.tag}> in <aiml> "
                                       "(expected <category>, <state> or <topic>)")

    def group(self, node: _Node) -> None:
        self.check_attrs(node, frozenset({"name"}), frozenset())
        self.no_text(node, f"<{node.tag}>")
        name = node.attrs["name"].strip()
        state, topic = GLOBAL, ""
        if node.tag == "state":
            if not _STATE_NAME.match(name) or name == GLOBAL:
                raise self.fail(node, f"bad state name {name!r} (lower-case letters, digits, _; "
                                      f"not {GLOBAL!r})")
            state = name
            self.states.add(name)
        else:
            words = normalise_pattern_text(name)
            if not words:
                raise self.fail(node, f"malformed topic name {name!r}")
            topic = " ".join(words)
        for child in node.children:
            if isinstance(child, str):
                continue
            if child.tag != "category":
                raise self.fail(child, f"unknown element <{child.tag}> in <{node.tag}> (expected <category>)")
            self.category(child, state, topic)

    def category(self, node: _Node, state: str, topic: str) -> None:
        self.check_attrs(node, frozenset(), frozenset())
        self.no_text(node, "<category>")
        parts = [c for c in node.children if isinstance(c, _Node)]
        tags = [p.tag for p in parts]
        if tags not in (["pattern", "template"], ["pattern", "that", "template"],
                        ["event", "template"], ["event", "that", "template"]):
            bad = next((p for p in parts if p.tag not in ("pattern", "event", "that", "template")), None)
            if bad is not None:
                if bad.tag in REFUSED:
                    raise self.fail(bad, f"<{bad.tag}> is refused: it {REFUSED[bad.tag]}")
                raise self.fail(bad, f"unknown element <{bad.tag}> in <category>")
            raise self.fail(node, "a category holds <pattern> (or <event>), an optional <that>, "
                                  f"then <template>; found {', '.join('<%s>' % t for t in tags) or 'nothing'}")
        kind = "event" if parts[0].tag == "event" else "input"
        pattern = self.pattern_text(parts[0])
        that = self.pattern_text(parts[1]) if parts[1].tag == "that" else "*"
        template = ["template", {"source": f"{self.where}:{node.line}"}]
        # How many wildcards <star>/<sr> and <thatstar> can refer to.
        self._wildcards = {"star": sum(w in ("*", "_") for w in pattern.split()),
                           "thatstar": sum(w in ("*", "_") for w in that.split()) if parts[1].tag == "that" else 0}
        self.template_children(parts[-1], template, inside=("template",))
        self.categories.append(Category(state, kind, pattern, that, topic or "*", template,
                                        f"{self.where}:{node.line}"))

    def pattern_text(self, node: _Node) -> str:
        self.check_attrs(node, frozenset(), frozenset())
        text = ""
        for c in node.children:
            if isinstance(c, str):
                text += c
            elif c.tag == "bot" and c.attrs == {"name": "name"} and not c.children:
                text += " BOT_NAME "
            else:
                raise self.fail(c, f"<{c.tag}> is not allowed in <{node.tag}> (only words, *, _ "
                                   "and <bot name=\"name\"/>)")
        words = normalise_pattern_text(text.replace(" BOT_NAME ", " BOTNAMEPLACEHOLDER "))
        if words is None:
            raise self.fail(node, f"malformed <{node.tag}> {text.strip()[:60]!r}: words may hold only "
                                  "letters and digits, or be * or _")
        if not words:
            raise self.fail(node, f"empty <{node.tag}>")
        if node.tag == "event" and any(w in ("*", "_") for w in words):
            raise self.fail(node, "an <event> name cannot hold wildcards")
        return " ".join("BOT_NAME" if w == "BOTNAMEPLACEHOLDER" else w for w in words)

    # -- templates ------------------------------------------------------------------------
    def template_children(self, node: _Node, out: list, inside: tuple[str, ...]) -> None:
        for c in node.children:
            if isinstance(c, str):
                if out and out[-1] and isinstance(out[-1], list) and len(out) > 2 and out[-1][0] == "text":
                    out[-1][2] += c
                else:
                    out.append(["text", {"xml:space": "default"}, c])
            else:
                out.append(self.element(c, inside))

    def element(self, node: _Node, inside: tuple[str, ...]) -> list:
        tag = node.tag
        if tag in REFUSED:
            raise self.fail(node, f"<{tag}> is refused: it {REFUSED[tag]}")
        if tag not in _AIML_TAGS:
            raise self.fail(node, f"unknown tag <{tag}>")
        required, optional, content = _AIML_TAGS[tag]
        self.check_attrs(node, required, optional)
        parent = inside[-1]
        attrs = dict(node.attrs)
        has_content = any(isinstance(c, _Node) or c.strip() for c in node.children)
        if has_content and not content:
            raise self.fail(node, f"<{tag}> cannot have content")
        # Where tags may appear.
        if tag == "li" and parent not in ("random", "condition"):
            raise self.fail(node, f"<li> must be inside <random> or <condition>, not <{parent}>")
        if tag == "param" and parent != "query" and not ACTION_DECLS.get(parent, None):
            raise self.fail(node, "<param> must be inside <query> or an action tag with arguments")
        if parent == "random" and tag != "li":
            raise self.fail(node, "<random> can only contain <li>")
        if parent == "query" and tag != "param":
            raise self.fail(node, "<query> can only contain <param>")
        # Attribute values.
        if tag in ("star", "thatstar", "topicstar", "input", "that") and "index" in attrs:
            index = attrs["index"].split(",")[0] if tag in ("input", "that") else attrs["index"]
            if not index.strip().isdigit() or int(index) < 1:
                raise self.fail(node, f"<{tag}> index must be a positive integer, not {attrs['index']!r}")
        if tag in ("star", "thatstar", "sr"):
            kind = "thatstar" if tag == "thatstar" else "star"
            position = int(attrs.get("index", "1"))
            have = getattr(self, "_wildcards", {}).get(kind)
            if have is not None and position > have:
                where = "<that>" if kind == "thatstar" else "pattern"
                raise self.fail(node, f"<{tag}{' index=%s' % attrs['index'] if 'index' in attrs else ''}/> "
                                      f"refers to wildcard {position}, but the {where} has "
                                      f"{have or 'no'} wildcard{'s' if have != 1 else ''}")
        for key in ("name",) if tag in ("get", "set", "condition", "li") else ():
            if key in attrs and not _PRED_NAME.match(attrs[key]):
                raise self.fail(node, f"<{tag}> name {attrs[key]!r} is not a predicate name")
        if tag == "set" and attrs["name"] == "state":
            raise self.fail(node, "set the state with <transition to=\"...\"/>, not <set name=\"state\">")
        if tag == "srai" and attrs.get("scope", "state") not in ("state", "global"):
            raise self.fail(node, f"<srai> scope must be 'state' or 'global', not {attrs['scope']!r}")
        if tag == "transition":
            to = attrs["to"].strip()
            if not (_STATE_NAME.match(to)):
                raise self.fail(node, f"bad state name {to!r} in <transition>")
            self.transitions.append((to, node.line))
        if tag in ACTION_DECLS:
            self.action(node)
        if tag == "condition":
            self.condition(node)
        if tag == "query":
            self.query(node)
        if tag == "query" and "limit" in attrs and not (attrs["limit"].isdigit() and int(attrs["limit"]) >= 1):
            raise self.fail(node, f"<query> limit must be a positive integer, not {attrs['limit']!r}")
        if tag == "query" and "as" in attrs and not _PRED_NAME.match(attrs["as"]):
            raise self.fail(node, f"<query> as={attrs['as']!r} is not a predicate name")
        elem = [tag, attrs]
        if tag in ("random",) or (tag == "condition" and not ("name" in attrs and "value" in attrs)) \
                or tag == "query":
            self.no_text(node, f"<{tag}>")
            children = [c for c in node.children if isinstance(c, _Node)]
            node = _Node(node.tag, node.attrs, node.line, children)
        self.template_children(node, elem, inside + (tag,))
        return elem

    def condition(self, node: _Node) -> None:
        attrs = node.attrs
        if "value" in attrs and "name" not in attrs:
            raise self.fail(node, "<condition value=...> also needs a name")
        if "name" in attrs and "value" in attrs:
            return
        items = [c for c in node.children if isinstance(c, _Node)]
        for i, li in enumerate(items):
            if li.tag != "li":
                raise self.fail(li, "this <condition> can only contain <li>")
            last = i == len(items) - 1
            keys = set(li.attrs)
            want = {"value"} if "name" in attrs else {"name", "value"}
            if keys != want and not (last and not keys):
                raise self.fail(li, f"<li> in this <condition> needs {' and '.join(sorted(want))}"
                                    " (only the last may have none)")

    def action(self, node: _Node) -> None:
        """An action tag's arguments: each required one given once (attribute, <param> or
        content), literal values checked against the declaration."""
        decl = ACTION_DECLS[node.tag]
        by_name = {a.name: a for a in decl.args}
        given = set(node.attrs)
        for p in node.children:
            if isinstance(p, _Node) and p.tag == "param":
                pname = p.attrs.get("name", "")
                if pname not in by_name:
                    raise self.fail(p, f"<{node.tag}> has no argument {pname!r} "
                                       f"(arguments: {', '.join(by_name) or 'none'})")
                if pname in given:
                    raise self.fail(p, f"argument {pname!r} of <{node.tag}> given twice")
                given.add(pname)
        content = any((isinstance(c, _Node) and c.tag != "param") or (isinstance(c, str) and c.strip())
                      for c in node.children)
        missing = [a.name for a in decl.args if decl.required(a) and a.name not in given]
        if content:
            if not missing:
                raise self.fail(node, f"<{node.tag}> has content but every argument is already given")
            missing = missing[1:]
        if missing:
            how = " or content" if len(missing) == 1 and not content else ""
            raise self.fail(node, f"<{node.tag}> needs {', '.join(repr(m) for m in missing)} "
                                  f"(an attribute{how} or <param name=...>)")
        for name, value in node.attrs.items():
            arg = by_name.get(name)
            if arg is None:
                continue
            try:
                if decl.kind(arg) == "bool":
                    parse_bool(value, f"<{node.tag} {name}>")
                elif arg.choices and value.strip().lower() not in arg.choices:
                    raise self.fail(node, f"unknown {arg.field} {value!r} in <{node.tag}> "
                                          f"(known: {', '.join(arg.choices)})")
            except NarrobError as exc:
                if str(exc).startswith(self.where):
                    raise
                raise self.fail(node, str(exc)) from None

    def query(self, node: _Node) -> None:
        name = node.attrs["name"]
        params = [c for c in node.children if isinstance(c, _Node) and c.tag == "param"]
        if self.queries is None:
            return
        if name not in self.queries:
            raise self.fail(node, f"unknown query {name!r} (known: {', '.join(sorted(self.queries))})")
        allowed = self.queries[name]
        seen = set()
        for p in params:
            pname = p.attrs.get("name", "")
            if pname not in allowed:
                raise self.fail(p, f"query {name!r} has no parameter {pname!r} "
                                   f"(parameters: {', '.join(allowed) or 'none'})")
            if pname in seen:
                raise self.fail(p, f"parameter {pname!r} given twice")
            seen.add(pname)


def compile_text(text: str, where: str = "<text>",
                 queries: dict[str, tuple[str, ...]] | None = None) -> CompiledKB:
    """Compile one S-AIML document given as text (tests and tools)."""
    checker = _Checker(where, queries)
    checker.run(parse_file(Path(where), text))
    return _finish([checker], (where,))


def compile_dir(folder: str | Path, queries: dict[str, tuple[str, ...]] | None = None) -> CompiledKB:
    """Compile every ``*.aiml`` file under ``folder`` (sorted, recursively).

    ``queries`` maps the known query names to their parameter names; with it, ``<query>``
    names and parameters are checked too (the engine passes its registry).
    """
    root = Path(folder)
    if not root.is_dir():
        raise NarrobError(f"{root}: not a folder of S-AIML files")
    files = sorted(root.rglob("*.aiml"))
    if not files:
        raise NarrobError(f"{root}: holds no .aiml files")
    checkers = []
    for path in files:
        checker = _Checker(str(path), queries)
        checker.run(parse_file(path))
        checkers.append(checker)
    return _finish(checkers, tuple(str(p) for p in files))


def _finish(checkers: list[_Checker], files: tuple[str, ...]) -> CompiledKB:
    states = set().union(*(c.states for c in checkers))
    seen: dict[tuple, str] = {}
    categories: list[Category] = []
    for c in checkers:
        for to, line in c.transitions:
            if to != GLOBAL and to not in states:
                raise _error(c.where, line, f"<transition> to an unknown state {to!r} "
                                            f"(states: {', '.join(sorted(states)) or 'none'})")
        for cat in c.categories:
            key = (cat.state, cat.kind, cat.pattern, cat.that, cat.topic)
            if key in seen:
                raise NarrobError(f"{cat.source}: duplicate category (pattern {cat.pattern!r} in "
                                  f"state {cat.state!r}); the first is at {seen[key]}")
            seen[key] = cat.source
            categories.append(cat)
    return CompiledKB(tuple(categories), frozenset(states), files)
