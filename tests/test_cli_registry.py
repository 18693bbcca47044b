"""The command line's registry: every command's module is named, and only it is imported."""

import importlib
import pkgutil
import subprocess
import sys

import click

import narrob_agent.cli as cli


def test_every_command_is_found_in_the_module_that_defines_it():
    defined = {}
    for info in pkgutil.iter_modules(cli.__path__):
        if not info.name.startswith("_"):
            module = importlib.import_module(f"narrob_agent.cli.{info.name}")
            defined.update({command.name: info.name for command in getattr(module, "COMMANDS", ())})
    assert defined == cli.COMMAND_MODULES
    ctx = click.Context(cli.main)
    assert cli.main.list_commands(ctx) == sorted(defined)
    assert all(cli.main.get_command(ctx, name).name == name for name in defined)
    assert cli.main.get_command(ctx, "mapp") is None


def test_a_command_imports_only_its_own_module():
    code = ("import sys; from narrob_agent.cli import main\n"
            "try:\n    main(['map', '--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('narrob_agent.cli.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "['narrob_agent.cli._common', 'narrob_agent.cli.gestures']"


def test_a_mistyped_command_gets_a_suggestion():
    got = subprocess.run([sys.executable, "-m", "narrob_agent", "mapp"], capture_output=True, text=True)
    assert got.returncode == 2 and "No such command 'mapp'. Did you mean 'map'?" in got.stderr
