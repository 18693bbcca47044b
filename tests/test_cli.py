"""The `narrob` command's frame: version, help, errors as one line, doctor, setup."""

from __future__ import annotations

import subprocess
import sys

from click.testing import CliRunner

from narrob_agent import __version__
from narrob_agent.cli import main


def test_version_and_help_list_the_commands():
    runner = CliRunner()
    out = runner.invoke(main, ["--version"])
    assert out.exit_code == 0 and __version__ in out.output
    helped = runner.invoke(main, ["--help"])
    assert helped.exit_code == 0
    for command in ("doctor", "setup"):
        assert command in helped.output


def test_console_script_runs_as_a_module():
    proc = subprocess.run([sys.executable, "-m", "narrob_agent", "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip().endswith(__version__)


def test_doctor_reports_every_piece_and_passes_here():
    proc = subprocess.run([sys.executable, "-m", "narrob_agent", "doctor"], capture_output=True, text=True)
    for piece in ("WordNet", "parser model", "MuJoCo offscreen", "Java", "espeak-ng", "stanza"):
        assert piece in proc.stdout
    # Required pieces are installed by `make test`'s set-up, so the doctor passes.
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_setup_is_idempotent():
    runner = CliRunner()
    first = runner.invoke(main, ["setup"])
    second = runner.invoke(main, ["setup"])
    assert first.exit_code == 0 and second.exit_code == 0
    assert "present" in second.output
