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


def test_the_names_one_thing_of_the_stories(queries):
    """With "the", the character, place or thing wins over a story or event that holds the
    same words; a bare word held by several labels stays ambiguous (the gloss answers it)."""
    assert queries("concept_label", {"text": "the castle"}) == ["Greywater Castle"]
    assert queries("concept_label", {"text": "castle"}) == []
    assert queries("concept_label", {"text": "the shoe"}) == ["the magic silver shoe"]
    assert queries("concept_label", {"text": "the magic shoe"}) == ["the magic silver shoe"]
    assert queries("concept_label", {"text": "cobbler shop"}) == ["the cobbler's shop"]  # 's dropped
    assert queries("concept_label", {"text": "the silver bell"}) == ["the red ribbon"]  # a description
    assert queries("concept_label", {"text": "a silver bell"}) == []  # the general word: a gloss
    assert queries("concept_label", {"text": "milo ribbon"}) == ["the red ribbon"]  # "Milo's ribbon"
    assert queries("concept_label", {"text": "the kitten story"}) == ["The Kitten Who Got Lost"]
    assert queries("concept_label", {"text": "the dragon"}) == []


def test_events_and_characters_of_a_story_named_loosely(queries):
    milo = queries("events", {"text": "milo"})
    assert len(milo) == 1 and milo[0].startswith("Milo chases a butterfly") and "Sam calls" in milo[0]
    assert queries("events", {"text": "the storm"}) == ["Thunder and wind in the night, and the lake rising up the hill."]
    assert queries("events", {"text": "LostKitten"}) == milo
    assert queries("events", {"text": "the dragon"}) == []
    assert queries("characters", {"story": "the kitten story"}) == ["Grandma Nell", "Milo the kitten", "Sam", "the old owl"]
    assert queries("places", {"story": "the storm one"})[0] in {"the forest road", "the great hall", "Greywater Castle"}


def test_the_concept_a_question_mentions(queries):
    assert queries("about", {"text": "who rings the bell?"})[0].startswith("The golden bell: ")
    assert "Tomas rings the golden bell" in queries("about", {"text": "who rings the bell?"})[0]
    assert queries("about", {"text": "where did Milo go"})[0].startswith("Milo the kitten: ")
    assert queries("about", {"text": "what is milo's ribbon"})[0].startswith("The red ribbon: ")
    assert queries("about", {"text": "why was the queen sad"})[0].startswith("The Queen: The Queen, sad")
    assert queries("about", {"text": "who lives in the castle"})[0].startswith("Greywater Castle: ")
    for nothing in ("blorp", "what is the weather", "I liked the story", "who is the main character"):
        assert queries("about", {"text": nothing}) == [], nothing
