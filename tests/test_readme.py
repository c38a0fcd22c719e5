"""README.md documents every command and every option the command line offers.

The option list is taken from the typer app at test time, so a new option without a line in
the README fails here.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import typer

from auvtune.cli.main import app

README = (Path(__file__).parents[1] / "README.md").read_text(encoding="utf-8")

def _commands(group, prefix=""):
    """Every command by its full name; a group (``simulate``) counts through its subcommands."""
    found = {}
    for name, command in group.commands.items():
        if getattr(command, "commands", None):
            found.update(_commands(command, f"{prefix}{name} "))
        else:
            found[f"{prefix}{name}"] = command
    return found


COMMANDS = _commands(typer.main.get_command(app))


def _mentioned(word: str) -> bool:
    """``word`` appears in README.md on its own (``--wave`` is not found in ``--wave-form``)."""
    return re.search(rf"(?<![\w-]){re.escape(word)}(?![\w-])", README) is not None


def test_the_app_has_the_documented_commands():
    assert len(COMMANDS) >= 11


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_and_its_options_are_in_the_readme(name):
    assert re.search(rf"`auvtune {re.escape(name.split()[0])}\b", README), f"auvtune {name}"
    flags = [flag for param in COMMANDS[name].params
             if param.param_type_name == "option" and not getattr(param, "hidden", False)
             for flag in (*param.opts, *param.secondary_opts)]
    assert flags  # every command has options; none found means the lookup broke
    missing = [flag for flag in flags if not _mentioned(flag)]
    assert not missing, f"auvtune {name}: {missing} not in README.md"
