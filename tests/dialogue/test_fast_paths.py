"""The understanding layer's fast paths give what the plain computations give.

The lexicon looks a sentence up by its own word sequences (an index) and caches the answer;
the intents are scored with a precomputed vocabulary and one sparse product; the normaliser
and the discourse memory cache per text. Each is checked here against the slow way, on the
real knowledge base's names and on sentences from the scripted dialogues.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from narrob_agent.dialogue.discourse import Lexicon, _words

SCRIPTS = Path(__file__).parent / "scripts"


def _scan(lexicon: Lexicon, text: str, kinds=None):
    """Lexicon.mentions the slow way: every alias of every entry searched for in the text."""
    words = _words(text)
    found = []
    for e in lexicon.entries:
        if kinds is not None and e.kind not in kinds:
            continue
        for alias in e.aliases:
            n = len(alias)
            if any(tuple(words[i:i + n]) == alias for i in range(len(words) - n + 1)):
                i = next(i for i in range(len(words) - n + 1) if tuple(words[i:i + n]) == alias)
                found.append((i, n, e))
                break
    found.sort(key=lambda t: (t[0], -t[1]))
    out, covered = [], set()
    for i, n, e in sorted(found, key=lambda t: -t[1]):
        span = set(range(i, i + n))
        if span & covered and e.kind != "Story":
            continue
        covered |= span
        out.append((i, e))
    return sorted(out, key=lambda t: t[0])


@pytest.fixture(scope="module")
def lexicon_rows(tmp_path_factory):
    from narrob_agent.dialogue.queries import KBQueries
    from narrob_agent.ontology import open_kb

    query = KBQueries(open_kb(tmp_path_factory.mktemp("fast") / "kb"))
    rows = [tuple((str(r).split("\t") + ["", "", "", ""])[:4]) for r in query("lexicon", {})]
    assert len(rows) > 20, "the built-in knowledge base names stories, characters and gestures"
    return rows


def _sentences() -> list[str]:
    lines = []
    for path in sorted(SCRIPTS.glob("*")):
        if path.is_file():
            lines += [line.split(":", 1)[-1].strip() for line in path.read_text(encoding="utf-8").splitlines()]
    return [s for s in lines if s][:600]


def test_the_lexicon_index_finds_what_searching_every_alias_finds(lexicon_rows):
    lexicon = Lexicon(lexicon_rows)
    sentences = _sentences() + [e.label for e in lexicon.entries] + [
        "", "the the the", "what did Milo and Princess Rowan do in the storm story",
        "and the owl?", "tell me about the kitten story and the castle",
        " ".join(e.label for e in lexicon.entries[:6])]
    assert len(sentences) > 100
    for text in sentences:
        for kinds in (None, ("Story",), ("Gesture",), ("Character", "Place")):
            assert lexicon.mentions(text, kinds) == _scan(lexicon, text, kinds), (text, kinds)
            # The cached answer again, and a copy the caller may change.
            again = lexicon.mentions(text, kinds)
            assert again == _scan(lexicon, text, kinds)
            again.clear()
            assert lexicon.mentions(text, kinds) == _scan(lexicon, text, kinds)


def test_an_entry_whose_label_has_no_words_is_mentioned_at_the_start_as_before():
    lexicon = Lexicon([("Object", "???", "Some Story", ""), ("Character", "Milo the kitten", "Some Story", "m")])
    for text in ("", "who is milo", "milo"):
        assert lexicon.mentions(text) == _scan(lexicon, text)


def test_intent_scores_are_the_fitted_vectorizers_scores():
    """The precomputed vocabulary and product give the similarities scikit-learn's
    transform gives, so every guess (intent, example, confidence) is the one it gave."""
    from narrob_agent.dialogue.engine import default_aiml_dir
    from narrob_agent.dialogue.intents import IntentMatcher, read_intents

    intents = read_intents(default_aiml_dir() / "intents.txt")
    matcher = IntentMatcher(intents)
    union = matcher._vectorizer
    texts = _sentences() + [e.lower() for i in intents for e in i.examples] + [
        "can u read me sumthing", "zorg blip flib", "qqq", "a", "tell tell tell me me a a story story",
        "what's ur fav0rite  gesture?!", "éclair au chocolat", "x"]
    assert len(texts) > 200
    compared = 0
    for text in texts:
        if not text.strip():
            continue
        expected = (matcher._matrix @ (union.transform([text.lower()]) / 2 ** 0.5).T.toarray()).ravel()
        cols, weights = matcher.vector(text.lower())
        got = matcher._matrix[:, cols] @ weights
        assert abs(got - expected).max() < 1e-12, text
        assert int(got.argmax()) == int(expected.argmax()), text
        compared += 1
    assert compared > 200


def test_events_are_written_as_dataclasses_asdict_writes_them():
    """The session log's lines: every event kind, as ``{"event": kind, **asdict(event)}``."""
    import dataclasses

    from narrob_agent.dialogue import events as ev

    samples = [ev.UserSaid("tell me a story"), ev.OutcomeReported("recording stopped"),
               ev.RuleMatched("social.aiml:3", "global", "HELLO"), ev.PredicateSet("name", "Lily"),
               ev.BotSaid("Hello!"), ev.ActionRequested({"action": "PerformGesture", "gesture": "wave", "n": 2}),
               ev.Failure("KeyError: 'x'")]
    assert {type(e).__name__ for e in samples} == set(ev.EVENTS)
    for event in samples:
        written = event.to_json()
        assert written == {"event": event.kind, **dataclasses.asdict(event)}
        assert ev.event_from_json(written) == event
    action = samples[5]
    action.to_json()["action"]["gesture"] = "changed"  # the caller's copy, not the event's
    assert action.action["gesture"] == "wave"
