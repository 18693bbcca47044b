"""The S-AIML compiler: the shipped categories compile, and every kind of fault in a file is
refused with its file and line (python-aiml alone would print and skip)."""

from __future__ import annotations

import pytest

from narrob_agent.dialogue.engine import default_aiml_dir
from narrob_agent.dialogue.queries import QUERIES, query_names
from narrob_agent.dialogue.saiml import compile_dir, compile_text
from narrob_agent.errors import NarrobError


def _doc(body: str) -> str:
    return f'<?xml version="1.0"?>\n<aiml version="1.0.1">\n{body}\n</aiml>\n'


def test_shipped_kb_compiles_with_states_and_queries():
    kb = compile_dir(default_aiml_dir(), queries=query_names())
    assert len(kb.categories) > 300
    assert {"recording", "confirming", "labelling", "offer_retry", "greeting",
            "choosing_story", "narrating", "after_story"} <= kb.states
    events = {c.pattern for c in kb.categories if c.kind == "event"}
    assert {"RECORDING STOPPED", "PLAYBACK DONE", "GESTURE SAVED"} <= events


@pytest.mark.parametrize("body, line, words", [
    # line 3 is the first line of the body in _doc()
    ("<category><pattern>HI</pattern><template><blink/>x</template></category>", 3, "unknown tag <blink>"),
    ("<category><pattern>HI</pattern><template><system>ls</system></template></category>", 3, "<system> is refused"),
    ("<category><pattern>HI</pattern><template>\n<learn>x.aiml</learn></template></category>", 4, "<learn> is refused"),
    ("<category><pattern>HI</pattern><template><gossip>x</gossip></template></category>", 3, "<gossip> is refused"),
    ("<category><pattern>HI</pattern><template><javascript>1</javascript></template></category>", 3, "refused"),
    ("<category><pattern>HI, THERE</pattern><template>x</template></category>", 3, "malformed <pattern>"),
    ("<category><pattern><set name='x'>A</set></pattern><template>x</template></category>", 3, "not allowed in <pattern>"),
    ("<category><pattern></pattern><template>x</template></category>", 3, "empty <pattern>"),
    ("<category><pattern>HI</pattern><template><star index='0'/></template></category>", 3, "positive integer"),
    ("<category><pattern>HI</pattern><template><get name='x' nam='y'/></template></category>", 3, "unknown attribute 'nam'"),
    ("<category><pattern>HI</pattern><template><get/></template></category>", 3, "needs the attribute 'name'"),
    ("<category><pattern>HI</pattern><template><emotion name='bored'/></template></category>", 3, "unknown emotion"),
    ("<category><pattern>HI</pattern><template><transition to='nowhere'/></template></category>", 3, "unknown state"),
    ("<category><pattern>HI</pattern><template><query name='drop_all'/></template></category>", 3, "unknown query"),
    ("<category><pattern>HI</pattern><template><query name='concept'><param name='sparql'>x</param>"
     "</query></template></category>", 3, "no parameter 'sparql'"),
    ("<category><pattern>HI</pattern><template><random>text</random></template></category>", 3, "not allowed directly"),
    ("<category><pattern>HI</pattern><template><li>x</li></template></category>", 3, "<li> must be inside"),
    ("<category><pattern>HI</pattern><template><srai scope='all'>x</srai></template></category>", 3, "scope"),
    ("<category><pattern>HI</pattern><template><set name='state'>x</set></template></category>", 3, "transition"),
    ("<category><pattern>HI</pattern></category>", 3, "a category holds"),
    ("<state name='Bad State'><category><pattern>HI</pattern><template>x</template></category></state>", 3, "bad state name"),
    ("<category><pattern>HI</pattern><template>x</template></category>\n"
     "<category><pattern>hi</pattern><template>y</template></category>", 4, "duplicate category"),
    ("<category><pattern>HI</pattern><template>x</template>", 4, "malformed XML"),
    ("<category><event>DONE *</event><template>x</template></category>", 3, "cannot hold wildcards"),
    ("<category><pattern>HI * *</pattern><template>\n<star index='3'/></template></category>", 4,
     "refers to wildcard 3, but the pattern has 2 wildcards"),
    ("<category><pattern>HI</pattern><template><sr/></template></category>", 3, "the pattern has no wildcards"),
    ("<category><pattern>HI *</pattern><template><thatstar/></template></category>", 3, "the <that> has no wildcards"),
])
def test_faults_fail_with_file_and_line(body, line, words):
    with pytest.raises(NarrobError) as err:
        compile_text(_doc(body), where="kb/aiml/bad.aiml", queries=QUERIES)
    message = str(err.value)
    assert message.startswith(f"kb/aiml/bad.aiml:{line}:"), message
    assert words in message


def test_a_bad_file_in_a_folder_is_named(tmp_path):
    (tmp_path / "good.aiml").write_text(_doc("<category><pattern>HI</pattern><template>x</template></category>"))
    (tmp_path / "bad.aiml").write_text(_doc("<category><pattern>HO</pattern>\n<template><system>id</system></template></category>"))
    with pytest.raises(NarrobError, match=r"bad\.aiml:4: <system> is refused"):
        compile_dir(tmp_path, queries=QUERIES)


def test_doctype_and_entities_are_refused():
    text = ('<?xml version="1.0"?>\n<!DOCTYPE aiml [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n'
            '<aiml><category><pattern>HI</pattern><template>&x;</template></category></aiml>')
    with pytest.raises(NarrobError, match=r"x\.aiml:2: DOCTYPE"):
        compile_text(text, where="x.aiml")


def test_categories_keep_state_kind_and_source():
    kb = compile_text(_doc(
        "<state name='asking'>\n<category><pattern>yes *</pattern><that>ARE YOU SURE</that>"
        "<template>ok<transition to='global'/></template></category>\n"
        "<category><event>done</event><template>d</template></category></state>"), where="f.aiml")
    first, second = kb.categories
    assert (first.state, first.kind, first.pattern, first.that) == ("asking", "input", "YES *", "ARE YOU SURE")
    assert first.source == "f.aiml:4"
    assert (second.kind, second.pattern) == ("event", "DONE")
