"""The ``narrob`` command: a thin layer over the library.

Each module in this package (one per area: ``robot``, ``gestures``, ``kb`` ...) defines
``COMMANDS``, a list of click commands that are added to the main group. Modules import
heavy libraries (mujoco, spaCy, owlready2) inside their commands so that ``narrob --help``
stays fast.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys

import click

from narrob_agent import __version__
from narrob_agent.errors import NarrobError


class _Group(click.Group):
    """Turns a :class:`NarrobError` anywhere below into one line on stderr and exit 2."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except NarrobError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(2)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="narrob")
def main() -> None:
    """NarRob, a storytelling robot: gestures, knowledge base, annotation, dialogue."""
    # Offscreen rendering needs a GL backend chosen before mujoco is imported.
    if not os.environ.get("MUJOCO_GL"):
        os.environ["MUJOCO_GL"] = "egl"


def _register() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        for command in getattr(module, "COMMANDS", ()):
            main.add_command(command)


_register()
