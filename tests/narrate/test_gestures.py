"""Gesture tags: direct label matches, WordNet verb similarity, priority from the root."""

from __future__ import annotations

import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.doc import Sentence, Token
from narrob_agent.narrate.gestures import GestureConfig, GestureLexicon, GestureMatcher, WordNetScorer, bfs_order

CINDERELLA = "When they were gone, Cinderella, whose heart was very sad, cried bitterly."


@pytest.fixture(scope="module")
def lexicon(plain_labels, parser):
    return GestureLexicon.from_labels(
        plain_labels, lemmatize=lambda t: [tok.lemma for s in parser.parse(t) for tok in s.tokens])


def _tags(matcher, parser, text):
    return [tag for s in parser.parse(text) for tag in matcher.match(s)]


def test_cinderella_cries_at_the_root_first(lexicon, parser):
    # Two words match ("sad" and "cried"); the root verb wins, as in the paper's Figure 5.
    tags = _tags(GestureMatcher(lexicon), parser, CINDERELLA)
    assert [t.gesture for t in tags] == ["CryGesture", "SadGesture"]
    cry = tags[0]
    assert cry.trigger_text == "cried" and cry.priority == 0 and cry.score == 1.0
    assert cry.method == "label" and "cry" in cry.reason


def test_multi_word_label_matches_on_lemmas_not_the_head_alone(lexicon, parser):
    matcher = GestureMatcher(lexicon)
    tags = _tags(matcher, parser, "Come here, my child.")
    assert [(t.gesture, t.trigger_text, t.span_end - t.trigger_index) for t in tags] == [
        ("ComeHereGesture", "Come here", 2)]
    # "came" alone is no direct match of "come here" (it may still be similar as a verb).
    assert all(t.method != "label" for t in _tags(matcher, parser, "The old woman came to the well."))


def test_verb_similarity_uses_wordnet_and_the_threshold(lexicon, parser):
    # "sob" is a direct is-a child of weep (cry.v.02): path similarity 0.5.
    loose = _tags(GestureMatcher(lexicon, GestureConfig(t_sim=0.5)), parser, "The girl sobbed.")
    assert [(t.gesture, t.method, t.score) for t in loose] == [("CryGesture", "similarity", 0.5)]
    assert "T_sim 0.50" in loose[0].reason and "sob" in loose[0].reason
    strict = _tags(GestureMatcher(lexicon, GestureConfig(t_sim=0.9)), parser, "The girl sobbed.")
    assert strict == []


def test_similarity_only_where_no_direct_match(lexicon, parser):
    text = "The girl sobbed and cried."
    paper = _tags(GestureMatcher(lexicon), parser, text)
    assert [t.method for t in paper] == ["label"]
    both = _tags(GestureMatcher(lexicon, GestureConfig(t_sim=0.5, similarity_only_without_direct=False)), parser,
                 text)
    assert sorted(t.method for t in both) == ["label", "similarity"]


def test_function_words_do_not_trigger_one_word_labels(lexicon, parser):
    matcher = GestureMatcher(lexicon)
    assert _tags(matcher, parser, "There was no bread in the house.") == []
    assert [t.gesture for t in _tags(matcher, parser, "No, said the king.")] == ["NoGesture"]


def test_fast_scorer_equals_nltk_path_similarity():
    from narrob_agent.wordnet import wordnet

    wn = wordnet()
    scorer = WordNetScorer()
    pairs = [("sob.v.01", "cry.v.02"), ("travel.v.01", "come.v.01"), ("hear.v.01", "listen.v.01"),
             ("thunder.v.01", "rain.v.01"), ("bow.v.01", "think.v.01")]
    for a, b in pairs:
        assert scorer.similarity(a, b) == pytest.approx(wn.synset(a).path_similarity(wn.synset(b)))


def test_breadth_first_rank_from_the_root():
    toks = tuple(Token(i, w, w, "X", h, "dep", 0, 0) for i, (w, h) in enumerate(
        [("a", 1), ("b", -1), ("c", 3), ("d", 1), ("e", 2)]))
    assert bfs_order(Sentence("", 0, 0, toks)) == [1, 0, 3, 2, 4]


def test_labels_come_from_any_kb_shape():
    class Label:  # an object with attributes, like the ontology's LabelInfo
        def __init__(self, gesture, text):
            self.gesture, self.text, self.lemma, self.synset = gesture, text, text, None

    lex = GestureLexicon.from_labels([Label("BowGesture", "bow")])
    assert lex.gestures() == ["BowGesture"] and lex.senses  # bow has verb senses
    with pytest.raises(NarrobError, match="without a gesture"):
        GestureLexicon.from_labels([{"gesture": "", "text": "x"}])
    with pytest.raises(NarrobError, match="t_sim"):
        GestureConfig(t_sim=1.5)


def test_phrase_labels_join_the_similarity_stage_only_when_asked(lexicon, parser):
    text = "The old woman came to the well."
    assert _tags(GestureMatcher(lexicon), parser, text) == []
    tags = _tags(GestureMatcher(lexicon, GestureConfig(phrase_senses=True)), parser, text)
    assert [(t.gesture, t.trigger_text, t.method) for t in tags] == [("ComeHereGesture", "came", "similarity")]


def test_a_more_general_verb_does_not_trigger_a_specific_label(parser):
    lexicon = GestureLexicon.from_labels([{"gesture": "FollowGesture", "text": "follow", "lemma": "follow",
                                           "synset": "follow.v.01"}])
    text = "They went into the forest."  # go (travel.v.01) is the is-a parent of follow.v.01
    assert _tags(GestureMatcher(lexicon), parser, text) == []
    tags = _tags(GestureMatcher(lexicon, GestureConfig(t_sim=0.5, general_verbs=True)), parser, text)
    assert [(t.gesture, t.score) for t in tags] == [("FollowGesture", 0.5)]


def test_a_label_word_that_only_grades_another_does_not_fire(annotator):
    # "no" in "no longer" grades "longer"; "No, wife" is said for itself.
    (graded,) = annotator.annotate_text("How are we to feed them, when we no longer have anything?")
    assert "NoGesture" not in [g.gesture for g in graded.gestures]
    (said,) = annotator.annotate_text("No, wife, said the man.")
    assert said.gesture is not None and said.gesture.gesture == "NoGesture"
