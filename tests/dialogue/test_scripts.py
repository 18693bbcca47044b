"""Scripted dialogues: the format, the runner's diff, every script in scripts/, the CLI
(``narrob dialogue run``, ``narrob dialogue check``, ``narrob say``) and the paper's 4.2
dialogue end to end, found again by a new process."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from narrob_agent.agent import build_agent
from narrob_agent.cli import main
from narrob_agent.cli.dialogue import _prepare_kb
from narrob_agent.dialogue.script import parse_script, run_script
from narrob_agent.errors import NarrobError

SCRIPTS = Path(__file__).parent / "scripts"
REPO = Path(__file__).resolve().parents[2]


def _run(path: Path, tmp_path: Path, kb: Path | None = None):
    script = parse_script(path)
    folder = _prepare_kb(script.kb, kb, tmp_path)
    return run_script(script, lambda: build_agent(folder, source=script.source,
                                                  sessions_dir=tmp_path / "sessions"))


def test_there_are_enough_scripts():
    assert len(list(SCRIPTS.glob("*.txt"))) >= 21


@pytest.mark.parametrize("path", sorted(SCRIPTS.glob("*.txt")), ids=lambda p: p.stem)
def test_script_passes(path, tmp_path):
    result = _run(path, tmp_path)
    assert result.ok, f"\n{result.diff}"


def test_paper_dialogue_saves_the_gesture_for_a_new_process(tmp_path):
    kb = tmp_path / "kb"
    result = _run(SCRIPTS / "paper_4_2.txt", tmp_path, kb=kb)
    assert result.ok, result.diff
    from narrob_agent.ontology import open_kb

    found = open_kb(kb).find(label="come here")
    assert [(g.labels, g.lemmas, g.frame_count) for g in found] == [(("come here",), ("come",), 120)]
    env = dict(os.environ, NARROB_DATA_DIR=str(tmp_path / "data"))
    out = subprocess.run([sys.executable, "-m", "narrob_agent", "say", "--kb", str(kb), "--no-robot",
                          "what gestures do you know"], capture_output=True, text=True, env=env,
                         cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "R: I know one gesture: come here."


def test_a_mismatch_shows_a_diff_and_stops(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("U: what stories do you know\nR: I know no stories at all.\n"
                   "U: hello\nR~ never reached\n")
    result = _run(bad, tmp_path)
    assert not result.ok and result.turns_run == 1 and result.line == 1
    assert "-R: I know no stories at all." in result.diff
    assert "+R: I know these stories: The Kitten Who Got Lost" in result.diff


def test_missing_and_extra_replies_and_actions_are_mismatches(tmp_path):
    for text in ("U: hello\n",                                     # a reply nobody expected
                 "U: what stories do you know\nR~ .*\nR: more\n",  # one reply expected too many
                 "U: show me the wave gesture\nR~ .*\nA: none\n",   # an action not listed
                 "U: what stories do you know\nR~ .*\nS: labelling\n"):
        path = tmp_path / "s.txt"
        path.write_text(text)
        assert not _run(path, tmp_path).ok, text


@pytest.mark.parametrize("text, message", [
    ("R: before anything\n", r"s\.txt:1: R before the first U: line"),
    ("U: hi\nX: what\n", r"s\.txt:2: expected U:"),
    ("U: hi\nA: Explode()\n", r"s\.txt:2: not an action"),
    ("U: hi\nR~ (unclosed\n", r"s\.txt:2: bad regular expression"),
    ("@robot pepper\nU: hi\n", r"s\.txt:1: unknown directive"),
    ("U: hi\nP: novalue\n", r"s\.txt:2: expected P: name = value"),
    ("# only a comment\n", r"s\.txt: no U: lines"),
])
def test_malformed_scripts_fail_with_file_and_line(tmp_path, text, message):
    path = tmp_path / "s.txt"
    path.write_text(text)
    with pytest.raises(NarrobError, match=message):
        parse_script(path)


def test_cli_run_exits_1_with_a_diff(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("U: who are you\nR: I am a toaster.\n")
    result = CliRunner().invoke(main, ["dialogue", "run", "--no-robot", "--kb", str(tmp_path / "kb"),
                                       str(SCRIPTS / "stories_list.txt"), str(bad)])
    assert result.exit_code == 1
    assert "ok    " in result.output and "FAIL  " in result.output
    assert "-R: I am a toaster." in result.output
    assert "+R: My name is NarRob. I am a storytelling robot." in result.output


def test_cli_check_reports_and_fails_on_a_bad_file(tmp_path):
    ok = CliRunner().invoke(main, ["dialogue", "check"])
    assert ok.exit_code == 0 and "categories in" in ok.output and "labelling" in ok.output
    (tmp_path / "x.aiml").write_text('<aiml>\n<category><pattern>HI</pattern>\n'
                                     '<template><system>ls</system></template></category></aiml>')
    bad = CliRunner().invoke(main, ["dialogue", "check", str(tmp_path)])
    assert bad.exit_code == 2
    assert f"error: {tmp_path / 'x.aiml'}:3: <system> is refused" in bad.output


def test_say_reads_one_turn_per_line_in_one_session(tmp_path):
    lines = "hello\nmy name is Zoe\n\nwhat is my name\n"
    result = CliRunner().invoke(main, ["say", "--kb", str(tmp_path / "kb"), "--no-robot",
                                       "--session", "zoe"], input=lines)
    assert result.exit_code == 0, result.output
    replies = result.output.strip().splitlines()
    assert len(replies) == 3 and all(r.startswith("R: ") for r in replies)
    assert replies[2] == "R: Your name is Zoe."
    # The session was saved and resumes in the next command.
    again = CliRunner().invoke(main, ["say", "--kb", str(tmp_path / "kb"), "--no-robot",
                                      "--session", "zoe", "what is my name"])
    assert again.output.strip() == "R: Your name is Zoe."


def test_say_refuses_a_bad_session_id(tmp_path):
    result = CliRunner().invoke(main, ["say", "--kb", str(tmp_path / "kb"), "--session", "../x", "hi"])
    assert result.exit_code == 2 and "bad session id" in result.output
