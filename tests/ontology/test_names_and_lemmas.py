"""Safe names from labels, and labels' lemmas and WordNet senses."""

from __future__ import annotations

from pathlib import Path

import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.ontology import names
from narrob_agent.ontology.lemmas import check_synset, lemma_and_sense


@pytest.mark.parametrize("label, stem", [
    ("come here", "come-here"), ("../../x", "x"), ("Hello, World!", "hello-world"),
    ("crème brûlée", "creme-brulee"), ('"}{"', "gesture"), ("/etc/passwd", "etc-passwd"),
    ("..", "gesture"), ("a" * 500, "a" * names.SLUG_MAX),
])
def test_slug_is_plain_and_bounded(label, stem):
    assert names.slug(label) == stem
    assert names.FILE_RE.match(names.slug(label) + ".json")


def test_unique_adds_a_counter():
    taken = {"cry.json", "cry-2.json"}
    assert names.unique("cry", taken.__contains__, ".json") == "cry-3.json"


def test_recording_path_stays_inside(tmp_path: Path):
    assert names.recording_path(tmp_path, "come-here.json") == (tmp_path / "come-here.json").resolve()
    for bad in ("../x.json", "a/b.json", "..", "/etc/passwd", "x.json/../../y.json", "X.json", ".json"):
        with pytest.raises(NarrobError, match="not a safe name"):
            names.recording_path(tmp_path, bad)


def test_gesture_names_from_labels():
    assert names.gesture_name_from("come here") == "ComeHereGesture"
    assert names.gesture_name_from("../../x") == "XGesture"
    assert names.gesture_name_from("{}") == "GGesture"
    assert names.gesture_name_from("3 bears") == "G3BearsGesture"
    for bad in ("../x", "a b", "", "x" * 65, "Ünïcode", "1abc"):
        with pytest.raises(NarrobError, match="not valid"):
            names.check_name(bad)


def test_labels_are_cleaned_or_refused():
    assert names.clean_label("  Come   HERE ") == "come here"
    with pytest.raises(NarrobError, match="empty"):
        names.clean_label("   ")
    with pytest.raises(NarrobError, match="at most 120"):
        names.clean_label("x" * 121)
    with pytest.raises(NarrobError, match="control character"):
        names.clean_label("a\x00b")


@pytest.mark.parametrize("label, lemma, sense", [
    ("come here", "come", "come.v.01"),
    ("cry", "cry", "shout.v.02"),        # WordNet's first verb sense of cry is shout, kept as it is
    ("cried", "cry", "shout.v.02"),
    ("thunder", "thunder", "thunder.v.01"),
    ("listen", "listen", "listen.v.01"),
    ("let me think", "think", "think.v.01"),
    ("hello", "hello", "hello.n.01"),
    ("big", "big", "large.a.01"),
    ("small", "small", "small.a.01"),
    ("xyzzy", "xyzzy", None),
    ('"{} ?? ;', '"{} ?? ;', None),
])
def test_lemma_and_most_frequent_sense(label, lemma, sense):
    assert lemma_and_sense(label) == (lemma, sense)


def test_pinned_senses_are_checked():
    assert check_synset("weep.v.01") == "weep.v.01"
    with pytest.raises(NarrobError, match="no sense"):
        check_synset("weep.v.99")
    with pytest.raises(NarrobError, match="not a WordNet sense id"):
        check_synset("weep } DROP")
