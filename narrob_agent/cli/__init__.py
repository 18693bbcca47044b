"""The ``narrob`` command: a thin layer over the library.

Each module in this package (one per area: ``robot``, ``gestures``, ``kb`` ...) defines
``COMMANDS``, a list of click commands that are added to the main group when one of them is
run (:data:`COMMAND_MODULES` says which module has which). Modules import heavy libraries
(mujoco, spaCy, owlready2) inside their commands so that ``narrob --help`` stays fast.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import sys
from typing import NoReturn

import click

from narrob_agent import __version__
from narrob_agent.errors import NarrobError


class _ClosedStdout(io.TextIOBase):
    """Standard output when the shell closed it (``narrob map >&-``): writing is an error,
    so output is never lost silently (Python would otherwise drop it)."""

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        raise NarrobError("standard output is closed; nowhere to write the output")

    @property
    def buffer(self):  # binary writes fail the same way
        return self


class _ClosedStdin(io.TextIOBase):
    """Standard input when the shell closed it (``narrob say <&-``): reading is an error."""

    def readable(self) -> bool:
        return True

    def _closed(self, *_args):
        raise NarrobError("standard input is closed; nothing to read")

    read = readline = readlines = _closed

    def __iter__(self):
        self._closed()
        return self

    @property
    def buffer(self):
        self._closed()


#: Control characters a terminal would obey (ESC starts ANSI and OSC sequences that recolour,
#: retitle or even rewrite the screen): shown as ``^[``-style text instead. Tab, newline and
#: carriage return pass.
_CONTROLS = {c: f"^{chr(c + 64)}" for c in range(32) if chr(c) not in "\t\n\r"}
_CONTROLS.update({0x7F: "^?"}, **{chr(c): f"\\x{c:02x}" for c in range(0x80, 0xA0)})


class _SafeText:
    """A text stream that writes control characters visibly: a story, a label or a file
    name with escape sequences in it is shown, never obeyed by the terminal. Everything
    else (``buffer``, ``fileno``, ``isatty`` ...) is the wrapped stream's."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        self._stream.write(text.translate(_CONTROLS) if isinstance(text, str) else text)
        return len(text)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def _safe_streams() -> None:
    if sys.stdout is not None and not isinstance(sys.stdout, (_SafeText, _ClosedStdout)):
        sys.stdout = _SafeText(sys.stdout)
    if sys.stderr is not None and not isinstance(sys.stderr, _SafeText):
        sys.stderr = _SafeText(sys.stderr)


def _fail(message: str, code: int = 2) -> NoReturn:
    with contextlib.suppress(Exception):
        click.echo(f"error: {message}", err=True)
    sys.exit(code)


class _Group(click.Group):
    """Turns a :class:`NarrobError` anywhere below into one line on stderr and exit 2.

    Failures that no command should show as a traceback are one line too: input nested too
    deeply (RecursionError), too little memory, a file system that refuses a write.
    """

    def invoke(self, ctx: click.Context):
        if sys.stdout is None:
            sys.stdout = _ClosedStdout()
        if sys.stdin is None:
            sys.stdin = _ClosedStdin()
        try:
            result = super().invoke(ctx)
            _flush_stdout()
            return result
        except NarrobError as exc:
            _fail(str(exc))
        except KeyboardInterrupt:
            with contextlib.suppress(Exception):
                click.echo("interrupted", err=True)
            sys.exit(130)
        except RecursionError:
            _fail("input nested too deeply to read")
        except MemoryError:
            _fail("out of memory (an input too large?)")
        except BrokenPipeError:  # the reader went away (``narrob ... | head``): stop quietly
            with contextlib.suppress(OSError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(1)
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            _fail(f"{where}{exc.strerror or exc}")


    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(COMMAND_MODULES) | set(self.commands))

    def _add_module(self, module: str) -> None:
        for command in importlib.import_module(f"{__name__}.{module}").COMMANDS:
            self.add_command(command)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        # A command's module is imported when it is asked for (see COMMAND_MODULES).
        if name not in self.commands and name in COMMAND_MODULES:
            self._add_module(COMMAND_MODULES[name])
        return self.commands.get(name)

    def resolve_command(self, ctx: click.Context, args):
        if args and args[0] not in COMMAND_MODULES and not args[0].startswith("-"):
            # Not a command: with every command loaded, click's "Did you mean" looks among all.
            for module in sorted(set(COMMAND_MODULES.values())):
                self._add_module(module)
        name, command, rest = super().resolve_command(ctx, args)
        if name != "chat":  # the chat app draws with escapes on purpose
            _safe_streams()
        return name, command, rest


def _flush_stdout() -> None:
    """Output still buffered must reach its reader: a full disk or closed pipe is an error."""
    out = sys.stdout
    if out is None or isinstance(out, _ClosedStdout):
        return
    try:
        out.flush()
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise NarrobError(f"standard output: cannot write ({exc.strerror or exc})") from None


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="narrob")
def main() -> None:
    """NarRob, a storytelling robot: gestures, knowledge base, annotation, dialogue."""
    # Offscreen rendering needs a GL backend chosen before mujoco is imported.
    if not os.environ.get("MUJOCO_GL"):
        os.environ["MUJOCO_GL"] = "egl"


#: The module of this package that defines each command: a command's module is imported
#: when the command is run (``narrob map`` loads only ``gestures``), all of them for
#: ``narrob --help``. ``tests/test_cli_registry.py`` checks it against every module's ``COMMANDS``.
COMMAND_MODULES = {
    "annotate": "annotate", "models": "annotate", "chat": "chat", "dialogue": "dialogue", "say": "dialogue",
    "follow": "follow", "hand": "follow", "map": "gestures", "mimic": "gestures", "pose": "gestures",
    "playback": "gestures", "compare": "gestures", "kb": "kb", "naoqi-sim": "naoqi", "robot": "robot",
    "demo": "robot", "serve": "serve", "setup": "system", "doctor": "system", "tell": "tell",
}

