"""``narrob chat``: the terminal chat with NarRob (the main way people use it)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.option("--kb", type=click.Path(file_okay=False, path_type=Path),
              help="Knowledge base folder (default: your per-user copy).")
@click.option("--source", default="demo:come-here", show_default=True,
              help="Skeleton source new gestures are recorded from.")
@click.option("--session", default="tui", show_default=True, help="Session id (resumed from disk).")
@click.option("--no-robot", is_flag=True, help="Do not simulate or show the robot.")
def chat(kb: Path | None, source: str, session: str, no_robot: bool) -> None:
    """Chat with NarRob in the terminal and watch the simulated Pepper."""
    from narrob_agent.agent import build_agent
    from narrob_agent.tui import NarrobApp

    app = NarrobApp(lambda: build_agent(kb, source=source, robot=not no_robot),
                    session=session, show_robot=not no_robot)
    app.run()


COMMANDS = [chat]
