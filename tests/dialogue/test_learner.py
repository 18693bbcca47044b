"""normalise.learner: a learner's grammar repaired in the shapes requests take, and
ordinary English left alone."""

from __future__ import annotations

import pytest

from narrob_agent.dialogue.normalise import learner


@pytest.mark.parametrize("text, repaired", [
    ("My name be Ana", "my name is Ana"),
    ("mine name are Tom", "my name is Tom"),
    ("i are 9 years old", "i am 9 years old"),
    ("I has 8 years", "i am 8 years old"),
    ("i am have seven year", "i am seven years old"),
    ("which gestures you know", "which gestures do you know"),
    ("what story you can tell", "what stories can you tell"),
    ("you could read me story?", "could you read me a story?"),
    ("how many gesture you have", "how many gestures do you have"),
    ("what is moral of the shoe story", "what is the moral of the shoe story"),
])
def test_learner_grammar_is_repaired(text, repaired):
    assert learner(text).lower() == repaired.lower()


@pytest.mark.parametrize("text", [
    "what do you know", "tell me what you know", "i am Marco", "what gesture do you use when you are sad",
    "i have a dog", "how are you", "tell me a story",
])
def test_english_is_left_as_it_is(text):
    assert learner(text) == text


def test_the_users_capitals_are_kept_on_a_name():
    assert learner("My name are Marco") == "My name is Marco"
