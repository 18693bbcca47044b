"""describe.Describer: an entity named by a description, on a story that is not one of the
built-in ones (its entries and descriptions written here), with the real WordNet."""

from __future__ import annotations

import pytest

from narrob_agent.dialogue.describe import Describer
from narrob_agent.dialogue.discourse import Lexicon

TITLE = "The Fisherman and the Golden Fish"
ROWS = [
    ("Story", TITLE, "", ""),
    ("Story", "The Baker of Linden", "", ""),
    ("Character", "Old Ivan", TITLE, "m"),
    ("Character", "Marta", TITLE, "f"),
    ("Character", "the golden fish", TITLE, ""),
    ("Character", "Lena", "The Baker of Linden", "f"),
    ("Character", "the baker", "The Baker of Linden", "m"),
    ("Place", "the hut by the sea", TITLE, ""),
    ("Object", "the torn net", TITLE, ""),
]
DESCRIPTIONS = {
    "Old Ivan": "A poor fisherman who lives with his wife in a hut by the sea.",
    "Marta": "The fisherman's wife, never happy with what she has.",
    "the golden fish": "A small magic fish that grants wishes when it is let go.",
    "Lena": "The baker's daughter, who gets up before the sun.",
    "the baker": "A tall, cheerful man who bakes bread for the whole town.",
    "the hut by the sea": "A tiny wooden house on the shore.",
    "the torn net": "Ivan's old net, full of holes.",
}


@pytest.fixture(scope="module")
def describe():
    from narrob_agent.errors import NarrobError
    from narrob_agent.wordnet import wordnet

    try:
        wn = wordnet()
    except NarrobError as exc:
        pytest.skip(f"WordNet is not set up: {exc}")
    lexicon = Lexicon(ROWS)
    describer = Describer(lexicon.entries, DESCRIPTIONS, wn)
    stories = {"fish": TITLE, "fisherman": TITLE, "baker": "The Baker of Linden", "linden": "The Baker of Linden"}

    def story_of(words):
        found = {stories[w] for w in words if w in stories}
        return found.pop() if len(found) == 1 else None

    def run(text, memory=None):
        return describer.rewrite(text, lexicon, memory or {}, story_of)

    return run


@pytest.mark.parametrize("text, label", [
    ("who is the little fish?", "the golden fish"),           # little ~ small, the head its label's
    ("tell me about the fisherman's wife", "Marta"),         # a relation to another entity
    ("who is the wife of the fisherman", "Marta"),
    ("what is the name of the fisherman", "Old Ivan"),        # a name asked for
    ("what is the bakers girl called", "Lena"),               # girl: a sense of daughter
    ("who is the woman in the fish story", "Marta"),          # gender + the story named
    ("where does the angler live", "Old Ivan"),               # a synonym of the kind
    ("what did the man who bakes bread do", "the baker"),
    ("tell me about the little house", "the hut by the sea"),  # house: its description's head
    ("whats the fishermans name", "Old Ivan"),
    # "old" is said only of a man: it does not tell the women apart, the head does (a wife
    # is a woman; a daughter only by her gender).
    ("who is the old woman", "Marta"),
])
def test_a_description_names_the_entity(describe, text, label):
    assert label in describe(text)


def test_a_name_question_becomes_who_is(describe):
    assert describe("what is the name of the fisherman?") == "who is Old Ivan"


@pytest.mark.parametrize("text", [
    "who is the silver fish",    # a modifier not said of it
    "who is the dog",            # nothing of that kind
    "what is a fish",            # indefinite: the general word
    "tell me about the baker",   # a name the lexicon knows: left as said
])
def test_no_entity_or_a_name_already_known_is_left_alone(describe, text):
    assert describe(text) == ""


@pytest.mark.parametrize("text, memory, label", [
    ("who is Marta's husband", {}, "Old Ivan"),              # the inverse of "the fisherman's wife"
    ("what did the husband of Marta do", {}, "Old Ivan"),
    ("who is Lenas dad", {}, "the baker"),                   # a child's possessive, a kin word's synonym
    ("who is her father?", {"last_she": "Lena"}, "the baker"),
    ("who is his wife", {"last_he": "Old Ivan"}, "Marta"),   # said in her own description
    ("who is the wife's husband?", {}, "Old Ivan"),          # the owner named by a description
])
def test_an_entity_named_by_its_relation_to_another(describe, text, memory, label):
    assert label in describe(text, memory)


@pytest.mark.parametrize("text, memory, said", [
    ("who is Lena's mother", {}, "mother"),                # the baker is her father, not her mother
    ("who is her husband", {"last_she": "Lena"}, "husband"),  # nothing says so
])
def test_a_relation_nothing_states_names_nobody(describe, text, memory, said):
    # Nobody is named; the kinship nobody has is said so (kb/aiml/storyqa.aiml answers it).
    assert describe(text, memory) == f"no relative {said} of Lena"


def test_the_story_talked_about_is_preferred_for_a_bare_description(describe):
    # Marta is a wife (a woman by WordNet), Lena a woman only by her gender; while the
    # baker's story is being talked about, "the woman" is its woman.
    assert "Marta" in describe("who is the woman")
    assert "Lena" in describe("who is the woman", {"last_story": "The Baker of Linden"})


def test_a_misspelt_head_is_read_as_the_kind_one_edit_away(describe):
    assert "Old Ivan" in describe("who is the fishermna")


def test_the_story_talked_about_does_not_outweigh_the_word_itself():
    # "king" is only the fifth sense of "queen" in WordNet: while the queen's story is being
    # talked about, "the king" is still the other story's king.
    from narrob_agent.errors import NarrobError
    from narrob_agent.wordnet import wordnet

    try:
        wn = wordnet()
    except NarrobError as exc:
        pytest.skip(f"WordNet is not set up: {exc}")
    rows = [("Story", "The Frog Pond", "", ""), ("Story", "The Snow Palace", "", ""),
            ("Character", "King Oskar", "The Frog Pond", "m"), ("Character", "the queen", "The Snow Palace", "f")]
    lexicon = Lexicon(rows)
    describer = Describer(lexicon.entries, {"King Oskar": "An old king who keeps a frog.",
                                            "the queen": "A cold queen who lives in a palace of ice."}, wn)
    out = describer.rewrite("what did the king do", lexicon, {"last_story": "The Snow Palace"}, lambda _w: None)
    assert "King Oskar" in out
