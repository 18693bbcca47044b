"""The understanding layer's parts, each on its own: normalisation, names, discourse memory,
intents, answers from a story's profile; and how the engine uses them (readings tried on a
snapshot, the clarifying question, the discourse memory in the session log, the kernel lock
not held while a session's log is written)."""

from __future__ import annotations

import json
import threading
import time

import pytest

from narrob_agent.dialogue.discourse import Discourse, Lexicon
from narrob_agent.dialogue.engine import DialogueEngine
from narrob_agent.dialogue.events import PredicateSet, SessionStore
from narrob_agent.dialogue.intents import IntentMatcher, read_intents
from narrob_agent.dialogue.names import extract
from narrob_agent.dialogue.normalise import Normaliser
from narrob_agent.dialogue.saiml import compile_text
from narrob_agent.dialogue.storyqa import StoryProfile, builtin_profile_dir
from narrob_agent.dialogue.understanding import Understanding
from narrob_agent.errors import NarrobError

VOCAB = ["tell", "me", "a", "story", "what", "gestures", "do", "you", "know", "who", "is", "hello", "help", "the", "one", "show", "gesture"]
NAMES = ["The Kitten Who Got Lost", "Milo the kitten", "Grandma Nell", "thunder", "cry"]


@pytest.fixture(scope="module")
def normaliser():
    return Normaliser(VOCAB, NAMES)


# -- normalisation ----------------------------------------------------------------------------
@pytest.mark.parametrize("text, light", [
    ("thx", "thanks"), ("ya", "yes"), ("nah", "no"), ("im Zack", "i am Zack"),
    ("whats ur name", "what is your name"), ("yesssss", "yes"), ("hellooooo", "hello"), ("wy", "why"),
    ("do u no any stories", "do you know any stories"), ("plz", "please"), ("v29", "v29"),
])
def test_light_normalisation_rewrites_chat_speak_and_repeated_letters(normaliser, text, light):
    assert normaliser.light(text) == light


@pytest.mark.parametrize("text, corrected", [
    ("tel me a stroy", "tell me a story"),          # a letter left out, two swapped
    ("wat jestures do you kno", "what gestures do you know"),
    ("who is mlio", "who is milo"),                  # a name of the robot's own
    ("show me the thundr gesture", "show me the thunder gesture"),
    ("helo", "hello"),                               # not "help": a letter left out first
])
def test_spelling_is_corrected_towards_the_robots_vocabulary(normaliser, text, corrected):
    assert normaliser.correct(normaliser.light(text)) == corrected


@pytest.mark.parametrize("word, sounded", [
    ("agen", "again"),     # two edits from "again", one from "age": it sounds like the first
    ("wif", "with"),       # "th" said as "f"
    ("brovver", "brother"),  # ... and as "v"
    ("fotos", "photos"),   # "ph" written as it sounds
])
def test_a_word_spelt_as_it_sounds_is_the_word_it_sounds_like(word, sounded):
    normaliser = Normaliser(["again", "age", "with", "if", "wit", "brother", "bother", "photos", "foot"])
    assert normaliser.correct_word(word) == sounded


def test_a_word_no_dictionary_has_is_read_by_its_sound_before_titles_are_looked_for():
    # The light reading (the one the rephraser looks for titles in) already has "with".
    normaliser = Normaliser(["tell", "me", "the", "one", "with", "kitten", "again", "key"])
    assert normaliser.light("im kai") == "i am kai"  # a name given is not read by its sound
    assert normaliser.light("tel me the one wif the kitten") == "tell me the one with the kitten"
    assert normaliser.light("do it agen") == "do it again"
    assert normaliser.light("Wif") == "Wif"  # capitalised: maybe a name


@pytest.mark.parametrize("word", ["jake", "Jake", "lily", "blorp", "xyzzy", "the"])
def test_names_real_words_and_nonsense_are_left_alone(normaliser, word):
    assert normaliser.correct_word(word) == word


def test_variants_are_light_then_corrected_without_repeats(normaliser):
    assert normaliser.variants("tel me a stroy") == ["tell me a stroy", "tell me a story"]
    assert normaliser.variants("tell me a story") == ["tell me a story"]


# -- names ------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, name, age", [
    ("my name is lily and im 6", "Lily", "6"),
    ("I am Mrs. Patel, I teach year 1.", "Mrs. Patel", ""),
    ("i'm Dr. Sarah Jones from the university", "Dr. Sarah Jones", ""),
    ("hi i am noah and i like dinosaurs", "Noah", ""),
    ("people call me jojo", "Jojo", ""),
    ("my name is Anna-Lena", "Anna-Lena", ""),
])
def test_a_name_keeps_its_title_and_drops_what_follows(text, name, age):
    found = extract(text)
    assert found is not None and (found.name, found.age) == (name, age)


@pytest.mark.parametrize("text", ["i am sad", "i am a teacher", "i am bored", "i am reading", "i am 7"])
def test_a_state_a_role_or_an_age_is_no_name(text):
    found = extract(text)
    assert found is None or found.name == ""


# -- discourse memory -------------------------------------------------------------------------
ROWS = [("Story", "The Storm at Greywater Castle", "", ""), ("Story", "The Kitten Who Got Lost", "", ""),
        ("Character", "Princess Rowan", "The Storm at Greywater Castle", "f"),
        ("Character", "Milo the kitten", "The Kitten Who Got Lost", "m"),
        ("Character", "the old owl", "The Kitten Who Got Lost", "f"),
        ("Place", "Greywater Castle", "The Storm at Greywater Castle", ""),
        ("Gesture", "cry", "CryGesture", "")]


@pytest.fixture(scope="module")
def discourse():
    return Discourse(Lexicon(ROWS))


def test_mentions_prefer_the_story_over_a_name_inside_its_alias(discourse):
    found = [e.label for _i, e in discourse.lexicon.mentions("what is the kitten story about")]
    assert found == ["The Kitten Who Got Lost"]
    assert [e.label for _i, e in discourse.lexicon.mentions("is Rowan in the castle")] == \
        ["Princess Rowan", "Greywater Castle"]


def test_memory_follows_mentions_and_actions(discourse):
    memory = discourse.remember("who is princess rowan", "")
    assert memory["last_she"] == "Princess Rowan" and memory["last_story"] == "The Storm at Greywater Castle"
    assert memory["last_kind"] == "character"

    class PerformGesture:
        gesture = "CryGesture"

    assert discourse.remember("do it", "", [PerformGesture()])["last_gesture"] == "cry"


@pytest.mark.parametrize("text, resolved", [
    ("what did she do then?", "what did Princess Rowan do then?"),
    ("who is in it?", "who is in The Storm at Greywater Castle?"),
    ("and the owl?", "tell me about the owl"),
    ("what about him", "tell me about Milo the kitten"),
    ("it is emma", "it is emma"),              # not a reference
    ("i liked it", "i liked it"),
])
def test_pronouns_and_ellipsis_resolve_against_the_memory(discourse, text, resolved):
    memory = {"last_story": "The Storm at Greywater Castle", "last_she": "Princess Rowan",
              "last_he": "Milo the kitten", "last_kind": "story"}
    assert discourse.resolve(text, memory) == resolved


def test_nothing_remembered_changes_nothing(discourse):
    assert discourse.resolve("what did she do", {}) == "what did she do"


# -- intents ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def intents():
    from narrob_agent.dialogue.engine import default_aiml_dir

    return IntentMatcher(read_intents(default_aiml_dir() / "intents.txt"))


@pytest.mark.parametrize("text, canonical", [
    ("can you read me something", "TELL ME A STORY"),
    ("what moves have you got", "WHAT GESTURES DO YOU KNOW"),
    ("make me giggle", "TELL ME A JOKE"),
    ("is it snowing", "WHAT IS THE WEATHER"),
])
def test_paraphrases_land_on_their_intent(intents, text, canonical):
    guess = intents.match(text)
    assert guess.canonical == canonical and guess.score >= intents.ask


@pytest.mark.parametrize("text", ["blorp", "asdf qwerty", "remove the label hello from the hello gesture"])
def test_nonsense_and_one_shared_word_are_not_confident(intents, text):
    assert intents.match(text).score < intents.accept


def test_a_malformed_intents_file_names_its_line(tmp_path):
    path = tmp_path / "intents.txt"
    path.write_text("# ok\nHELLO :: hi\nno separator here\n")
    with pytest.raises(NarrobError, match=r"intents\.txt:3:"):
        read_intents(path)


# -- answers from the story's profile ---------------------------------------------------------
@pytest.fixture(scope="module")
def kitten():
    return StoryProfile.from_json(json.loads((builtin_profile_dir() / "LostKitten.json").read_text()))


def test_a_why_question_is_answered_with_the_story_sentence(kitten):
    said = " ".join(kitten.answer("why did Milo jump in the basket", ["Milo"]))
    assert "Milo jumped into the basket" in said


def test_a_what_did_question_about_someone_not_in_the_ontology(kitten):
    assert any("fisherman pointed" in s for s in kitten.answer("what did the fisherman do"))


def test_a_question_the_story_does_not_answer_gets_nothing(kitten):
    assert kitten.answer("why is the sky blue") == []


def test_profile_properties(kitten):
    assert kitten.n_sentences > 30 and 1 < kitten.minutes < 10
    assert kitten.mood in kitten.mood_means() and "CryGesture" in kitten.gesture_names()
    assert kitten.gender(["Milo"]) == "m" and kitten.gender(["Grandma", "Nell"]) == "f"


def test_the_shipped_profiles_match_the_story_texts():
    """A story edited without rebuilding its profile would answer from the old text."""
    from narrob_agent.dialogue.storyqa import text_hash
    from narrob_agent.paths import builtin_kb_dir

    files = {"LostKitten": "lost-kitten.txt", "MagicShoe": "magic-shoe.txt", "StormAtGreywater": "storm-castle.txt"}
    for name, file in files.items():
        data = json.loads((builtin_profile_dir() / f"{name}.json").read_text())
        text = (builtin_kb_dir() / "stories" / file).read_text()
        assert data["text_hash"] == text_hash(text), f"rebuild with storyqa.write_builtin_profiles(): {name}"


# -- the engine with the layer ----------------------------------------------------------------
AIML = """<aiml version="1.0.1">
  <category><pattern>TELL ME A STORY</pattern><template>Which story?</template></category>
  <category><pattern>WHAT GESTURES DO YOU KNOW</pattern><template>I know cry.</template></category>
  <category><pattern>REMEMBER *</pattern><template><think><set name="thing"><star/></set></think>Noted.</template></category>
  <category><pattern>*</pattern><template><think><set name="understood">no</set><set name="junk">yes</set></think>Sorry.</template></category>
  <category><pattern>CLARIFY</pattern><template><think><set name="understood">no</set></think>Story or gesture? <get name="guess"/></template></category>
</aiml>"""


def _engine(store=None):
    compiled = compile_text(AIML)
    understanding = Understanding.build({"tell", "me", "a", "story", "what", "gestures", "do", "you", "know"},
                                        intents_file=None)
    return DialogueEngine(compiled, store=store, understanding=understanding)


def test_a_misspelt_turn_is_answered_and_the_tried_reading_leaves_nothing_behind():
    e = _engine()
    result = e.turn("s", "tel me a stroy")
    assert result.reply == "Which story?" and result.understood
    # The first reading ("tel me a stroy") hit the catch-all and was undone.
    assert "junk" not in e.predicates("s")
    assert not any(isinstance(ev, PredicateSet) and ev.name == "junk" for ev in e.events("s"))


def test_nothing_understood_asks_a_clarifying_question():
    result = _engine().turn("s", "zorg blip")
    assert result.reply.startswith("Story or gesture?") and not result.understood


def test_the_kernel_lock_is_free_while_a_session_log_is_written(tmp_path):
    """Contracts section 4: a slow disk for one session does not stop the others."""
    release = threading.Event()

    class SlowStore(SessionStore):
        def save(self, session_id, events):
            if session_id == "slow":
                release.wait(5)
            super().save(session_id, events)

    e = _engine(SlowStore(tmp_path))
    slow = threading.Thread(target=e.turn, args=("slow", "tell me a story"))
    slow.start()
    time.sleep(0.2)
    started = time.monotonic()
    assert e.turn("fast", "what gestures do you know").reply == "I know cry."
    waited = time.monotonic() - started
    release.set()
    slow.join(5)
    assert waited < 2.0
