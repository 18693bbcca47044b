"""The pipeline registry: every component keeps the contract; assembly is checked at build time."""

from __future__ import annotations

import dataclasses

import pytest

import narrob_agent.narrate as narrate
from narrob_agent.errors import NarrobError
from narrob_agent.narrate import COMPONENTS, Annotator, AnnotatorConfig, StoryDoc

TEXT = "It thundered all night.\n\nThe girl was very sad and cried."


@pytest.mark.parametrize("name", sorted(COMPONENTS))
def test_every_component_returns_the_doc_and_assigns_what_it_declares(annotator, name):
    info = COMPONENTS[name]
    doc = StoryDoc(TEXT)
    for before, component in annotator.components:  # run what it requires first
        if before == name:
            break
        doc = component(doc)
    out = annotator.component(name)(doc)
    assert out is doc
    for field in info.assigns:
        value = getattr(out, field)
        assert len(value) == len(out.sentences) == 2


def test_pipe_equals_one_by_one(annotator):
    docs = [StoryDoc(TEXT), StoryDoc("Hello! Come here."), StoryDoc("")]
    batch = [d.annotations() for d in annotator.pipe(docs)]
    single = [annotator.annotate_text(d.text) for d in docs]
    assert batch == single and single[2] == []


def test_assembly_errors_are_caught_at_build_time(plain_labels):
    with pytest.raises(NarrobError, match="unknown pipeline component 'ner'"):
        Annotator(plain_labels, AnnotatorConfig(pipeline=("parse", "ner")))
    with pytest.raises(NarrobError, match="'gestures' needs sentences"):
        Annotator(plain_labels, AnnotatorConfig(pipeline=("gestures", "parse")))


def test_a_pipeline_without_emotion_leaves_moods_neutral(plain_labels):
    config = dataclasses.replace(AnnotatorConfig(), pipeline=("parse", "gestures"))
    anns = Annotator(plain_labels, config).annotate_text("The girl cried.")
    assert anns[0].gesture.gesture == "CryGesture" and anns[0].mood.emotion == "neutral"


def test_public_names_are_exported():
    assert sorted(narrate.__all__) == sorted(set(narrate.__all__))
    for name in narrate.__all__:
        assert hasattr(narrate, name), name
