"""Output formats: the paper's tag lines, NAOqi animated speech, JSON lines (and reading them back)."""

from __future__ import annotations

import json
import re

import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.formats import read_jsonl, render, to_jsonl, to_naoqi, to_paper

TEXT = ("When they were gone, Cinderella, whose heart was very sad, cried bitterly.\n\n"
        "The man walked to the market.")


@pytest.fixture(scope="module")
def annotations(annotator):
    return annotator.annotate_text(TEXT)


def test_paper_layout(annotations):
    lines = to_paper(annotations).splitlines()
    assert lines[0] == f'mood("SADNESS", {annotations[0].mood.weight:.2f}) gesture(CryGesture)'
    assert lines[1] == annotations[0].text
    assert lines[2] == 'mood("NEUTRAL")'


def test_naoqi_starts_the_gesture_at_its_trigger_and_waits_at_the_end(annotations):
    first, second = to_naoqi(annotations).splitlines()
    assert "^start(narrob/CryGesture) cried bitterly. ^wait(narrob/CryGesture)" in first
    rate, pitch = map(int, re.match(r"\\rspd=(\d+)\\ \\vct=(\d+)\\ ", first).groups())
    assert rate < 100 and pitch < 100  # sadness: slower and lower
    assert second.startswith("\\rspd=100\\ \\vct=100\\ ") and "^" not in second


def test_naoqi_never_lets_story_text_inject_instructions(annotator):
    anns = annotator.annotate_text("He wrote ^run(animations/x) and \\vol=0\\ on the wall.")
    line = to_naoqi(anns)
    assert "^run" not in line and "\\vol" not in line


def test_jsonl_has_everything_the_narration_reads(annotations, tmp_path):
    rows = [json.loads(line) for line in to_jsonl(annotations, source="cin.txt").splitlines()]
    assert len(rows) == 2
    row = rows[0]
    assert TEXT[row["start"]:row["end"]] == row["text"]
    assert row["mood"] == "sadness" and set(row["emotions"]) == {"anger", "disgust", "fear", "joy",
                                                                  "sadness", "surprise"}
    root = [t for t in row["tokens"] if t["dep"] == "root"]
    assert root[0]["text"] == "cried" and root[0]["head"] == -1
    g = row["gestures"][0]
    assert (g["gesture"], row["tokens"][g["trigger_index"]]["text"], g["score"]) == ("CryGesture", "cried", 1.0)
    assert g["reason"] and row["source"] == "cin.txt"
    path = tmp_path / "a.jsonl"
    path.write_text(to_jsonl(annotations))
    assert read_jsonl(path) == annotations


def test_bad_jsonl_and_unknown_format_are_clear_errors(tmp_path, annotations):
    path = tmp_path / "bad.jsonl"
    path.write_text('{"text": 1}\n')
    with pytest.raises(NarrobError, match="bad.jsonl:1"):
        read_jsonl(path)
    with pytest.raises(NarrobError, match="unknown format"):
        render(annotations, "xml")
