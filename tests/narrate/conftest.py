"""Shared, expensive objects of the narrate tests: one annotator per session."""

from __future__ import annotations

import pytest

# A label list as plain data, shaped like ``kb.labels()`` (gesture, text, lemma, synset).
PLAIN_LABELS = [
    {"gesture": "CryGesture", "text": "cry", "lemma": "cry", "synset": "cry.v.02"},
    {"gesture": "CryGesture", "text": "weep", "lemma": "weep", "synset": None},
    {"gesture": "ThunderGesture", "text": "thunder", "lemma": "thunder", "synset": "thunder.v.01"},
    {"gesture": "HearGesture", "text": "hear", "lemma": "hear", "synset": "hear.v.01"},
    {"gesture": "HearGesture", "text": "listen", "lemma": "listen", "synset": None},
    {"gesture": "WaveGesture", "text": "hello", "lemma": "hello", "synset": "hello.n.01"},
    {"gesture": "ComeHereGesture", "text": "come here", "lemma": "come", "synset": "come.v.01"},
    {"gesture": "NoGesture", "text": "no", "lemma": "no", "synset": None},
    {"gesture": "SadGesture", "text": "sad", "lemma": "sad", "synset": None},
]


@pytest.fixture(scope="session")
def plain_labels():
    return [dict(label) for label in PLAIN_LABELS]


@pytest.fixture(scope="session")
def annotator(plain_labels):
    from narrob_agent.narrate import Annotator

    return Annotator(plain_labels)


@pytest.fixture(scope="session")
def parser():
    from narrob_agent.narrate.parsing import SpacyParser

    return SpacyParser()


@pytest.fixture(scope="session")
def builtin_kb(tmp_path_factory):
    from narrob_agent.ontology import open_kb

    return open_kb(tmp_path_factory.mktemp("kb") / "kb")
