"""The <query> tag's named queries against the real built-in knowledge base."""

from __future__ import annotations

import pytest

from narrob_agent.dialogue.engine import DialogueEngine
from narrob_agent.dialogue.queries import KBQueries, query_names
from narrob_agent.dialogue.saiml import compile_text
from narrob_agent.ontology import open_kb


@pytest.fixture(scope="module")
def queries(tmp_path_factory):
    return KBQueries(open_kb(tmp_path_factory.mktemp("q") / "kb"))


def test_named_queries_answer_from_the_ontology(queries):
    assert queries("story", {"title": "the kitten who got lost"}) == ["LostKitten"]
    assert queries("story", {"title": "magic shoe"}) == ["MagicShoe"]
    assert queries("gesture", {"label": "the come here gesture"}) == ["ComeHereGesture"]
    assert queries("gesture", {"label": "weep"}) == ["CryGesture"]          # a label
    assert queries("concept_label", {"text": "owl"}) == ["the old owl"]  # a word of one label
    assert queries("concept_label", {"text": "kitten"}) == []  # two labels hold it: ambiguous
    assert queries("concept_story", {"text": "Pip"}) == ["The Storm at Greywater Castle"]
    assert queries("gestures_for", {"text": "the storm"}) == ["thunder"]
    assert "cry" in queries("gestures_for_emotion", {"emotion": "sadness"})
    assert queries("kb:gestures_by_lemma", {"lemma": "come"}) == ["ComeHereGesture"]


@pytest.mark.parametrize("text", ['x" } ; DROP ALL ; #', "?g a narrob:Gesture", "' OR 1=1 --",
                                  "<urn:x>", "\\u0000", "a" * 5000])
def test_hostile_parameters_are_values_that_match_nothing(queries, text):
    for name in ("story", "gesture", "concept", "concept_story", "characters", "gestures_for",
                 "gestures_for_emotion"):
        params = {p: text for p in query_names()[name]}
        assert queries(name, params) == [] or name == "characters"


def test_limit_and_as_set_predicates(queries):
    e = DialogueEngine(compile_text(
        '<aiml><category><pattern>SAD</pattern><template><query name="gestures_for_emotion" as="g" limit="1">'
        '<param name="emotion">sadness</param></query>|<get name="g_count"/></template></category></aiml>',
        queries=query_names()), query=queries)
    assert e.turn("s", "sad").reply == "cry|1"
