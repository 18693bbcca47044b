"""``narrob dialogue check|run`` and ``narrob say``: the S-AIML chat from the command line."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import click

from narrob_agent.cli._common import robot_option


@click.group()
def dialogue() -> None:
    """The S-AIML dialogue: check the categories, run scripted dialogues."""


@dialogue.command("check")
@click.argument("folder", required=False, type=click.Path(path_type=Path))
def check(folder: Path | None) -> None:
    """Compile every .aiml file in FOLDER (default kb/aiml); fail with file:line on an error."""
    from narrob_agent.dialogue.engine import default_aiml_dir
    from narrob_agent.dialogue.queries import query_names
    from narrob_agent.dialogue.saiml import compile_dir

    compiled = compile_dir(folder or default_aiml_dir(), queries=query_names())
    by_state: dict[str, int] = {}
    for cat in compiled.categories:
        by_state[cat.state] = by_state.get(cat.state, 0) + 1
    click.echo(f"{len(compiled.categories)} categories in {len(compiled.files)} files; states: "
               + ", ".join(f"{s} ({n})" for s, n in sorted(by_state.items())))


def _echo_flush(line: str) -> None:
    click.echo(line)
    sys.stdout.flush()


def _prepare_kb(kind: str, kb: Path | None, scratch: Path) -> Path:
    """The KB folder a script runs on: --kb, else a scratch copy (builtin) or an empty KB."""
    from narrob_agent.ontology import KnowledgeBase

    folder = kb if kb is not None else scratch / "kb"
    if kind == "empty" and not (folder / "narrob.owl").exists():
        KnowledgeBase.create(folder).save()
    return folder


@dialogue.command("run")
@click.argument("scripts", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--kb", type=click.Path(file_okay=False, path_type=Path),
              help="Knowledge base folder (default: a scratch copy per script, never yours).")
@click.option("--source", default=None, help="Skeleton source (default: the script's @source or demo:come-here).")
@click.option("--no-robot", is_flag=True, help="Do not simulate the robot (faster; no playback).")
def run(scripts: tuple[Path, ...], kb: Path | None, source: str | None, no_robot: bool) -> None:
    """Run scripted dialogues; on the first mismatch show a diff and exit 1."""
    from narrob_agent.agent import build_agent
    from narrob_agent.dialogue.script import parse_script, run_script

    parsed = [parse_script(p) for p in scripts]  # every script must parse before any runs
    failed = 0
    for script in parsed:
        with tempfile.TemporaryDirectory(prefix="narrob-script-") as tmp:
            scratch = Path(tmp)
            folder = _prepare_kb(script.kb, kb, scratch)
            sessions = scratch / "sessions"

            def make(folder=folder, spec=source or script.source, sessions=sessions):
                return build_agent(folder, source=spec, sessions_dir=sessions, robot=not no_robot)

            result = run_script(script, make)
        if result.ok:
            click.echo(f"ok    {script.path} ({result.turns_run} turns)")
            continue
        failed += 1
        click.echo(f"FAIL  {script.path}:{result.line} (turn {result.turns_run})")
        click.echo(result.diff)
        break
    if failed:
        sys.exit(1)


@click.command()
@click.argument("text", required=False)
@click.option("--session", default="default", show_default=True, help="Session id (resumed from disk).")
@click.option("--kb", type=click.Path(file_okay=False, path_type=Path),
              help="Knowledge base folder (default: your per-user one).")
@click.option("--source", default="demo:come-here", show_default=True,
              help="Skeleton source gestures are recorded from.")
@click.option("--no-robot", is_flag=True, help="Do not simulate the robot.")
@click.option("--realtime/--fast", default=True, show_default=True,
              help="Move and tell stories on the wall clock, or as fast as the machine can.")
@click.option("--connect", metavar="URL", help="Talk to a running `narrob serve` (the session lives there).")
@robot_option
def say(text: str | None, session: str, kb: Path | None, source: str, no_robot: bool, realtime: bool,
        connect: str | None, robot_spec: str, max_speed: float) -> None:
    """Say TEXT to NarRob; without TEXT, read one turn per line of standard input.

    Each sentence of a story is printed as it is told (an ``R:`` line); the command waits
    for the story to end, and Ctrl-C stops it with the robot at rest.
    """
    from narrob_agent.agent import build_agent
    from narrob_agent.dialogue.events import check_session_id

    check_session_id(session)
    if connect is not None:
        from narrob_agent.service.client import say_remote

        say_remote(connect, session, [text] if text is not None else (line.rstrip("\n") for line in sys.stdin),
                   _echo_flush)
        return
    agent = build_agent(kb, source=source, robot=False if no_robot else robot_spec, realtime=realtime,
                        voice="auto" if realtime else None, robot_options={"max_speed": max_speed})
    printer = _Printer(session)
    agent.subscribe(printer)
    lines = [text] if text is not None else (line.rstrip("\n") for line in sys.stdin)
    try:
        for line in lines:
            if not line.strip():
                continue
            with printer.turn():
                turn = agent.handle(session, line)
                printer.say(turn.replies)
            while not agent.wait_idle(session, 0.2):
                pass
    except KeyboardInterrupt:
        agent.stop(session)
        agent.wait_idle(session, 3.0)
        printer.flush()
        click.echo("(stopped)", err=True)
        raise SystemExit(130) from None
    finally:
        agent.close()


class _Printer:
    """Prints what the robot says as it happens: the turn's replies, then each sentence of a
    story as it is told and what is said after it, one ``R:`` line each, flushed."""

    def __init__(self, session: str):
        import threading

        self.session = session
        self._lock = threading.Lock()
        self._in_turn = False
        self._held: list[str] = []

    def _echo(self, text: str) -> None:
        click.echo(f"R: {' '.join(text.split())}")
        sys.stdout.flush()

    def __call__(self, event) -> None:
        if event.session != self.session:
            return
        if event.kind == "reply":
            text = event.text
        elif event.kind == "story" and event.story.kind == "sentence_started":
            text = event.story.text
        else:
            return
        with self._lock:
            if self._in_turn:  # said while the turn runs: after the turn's own replies
                self._held.append(text)
            else:
                self._echo(text)

    def say(self, replies) -> None:
        with self._lock:
            for reply in replies:
                self._echo(reply)

    def flush(self) -> None:
        with self._lock:
            for text in self._held:
                self._echo(text)
            self._held.clear()

    def turn(self):
        import contextlib

        @contextlib.contextmanager
        def running():
            with self._lock:
                self._in_turn = True
            try:
                yield
            finally:
                with self._lock:
                    self._in_turn = False
                self.flush()
        return running()


COMMANDS = [dialogue, say]
