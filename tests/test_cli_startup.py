"""Start-up: ``dmpctl`` imports only the command it runs, and that command only what it uses.

The command table of :mod:`dmpctl.cli.main` (name -> module:function and short help) is
checked against the commands themselves: every click command defined in dmpctl.cli is in
it, under its own name, with the short help click would derive from its docstring.
"""

from __future__ import annotations

import importlib
import json
import pkgutil
import subprocess
import sys

import click
import pytest
from cli_helpers import REPO

import dmpctl.cli
from dmpctl.cli.main import COMMANDS, cli

#: Imports no command that reads a library and rolls a primitive out needs.
HEAVY = (
    "scipy sklearn pyarrow rerun numba dask distributed pinocchio rosbags pytransform3d "
    "mcap matplotlib pandas yaml certifi".split()
)
SHIPPED = REPO / "library" / "primitives.h5"


def _defined_commands() -> dict[str, click.Command]:
    """Every click command defined at the top of a dmpctl.cli module, by its name."""
    found: dict[str, click.Command] = {}
    for info in pkgutil.iter_modules(dmpctl.cli.__path__):
        module = importlib.import_module(f"dmpctl.cli.{info.name}")
        for value in vars(module).values():
            if isinstance(value, click.Command) and value is not cli:
                if value.callback.__module__ == module.__name__:
                    found[value.name] = value
    return found


def test_the_command_table_lists_every_command_under_its_own_name():
    defined = _defined_commands()
    assert sorted(COMMANDS) == sorted(defined)
    for name, (target, _) in COMMANDS.items():
        module, attribute = target.split(":")
        assert getattr(importlib.import_module(module), attribute) is defined[name], name


@pytest.mark.parametrize("limit", [20, 45, 60, 79, 200])
def test_the_table_gives_the_short_help_of_each_command(limit):
    for name, command in _defined_commands().items():
        listed = click.Command(name, help=COMMANDS[name][1]).get_short_help_str(limit)
        assert listed == command.get_short_help_str(limit), name


def test_help_lists_the_commands_as_an_eager_group_would():
    """``dmpctl --help`` (from the table) is the text click writes from the commands."""
    eager = click.Group("dmpctl", commands=_defined_commands())
    for width in (60, 80, 100):
        lazy_text, eager_text = click.HelpFormatter(width=width), click.HelpFormatter(width=width)
        with click.Context(cli) as ctx:
            cli.format_commands(ctx, lazy_text)
            click.Group.format_commands(eager, ctx, eager_text)
        assert lazy_text.getvalue() == eager_text.getvalue()
        assert "rollout" in lazy_text.getvalue()


def _imported(*argv: str, before: str = "import numpy, h5py, click") -> dict:
    """The modules that ``dmpctl ARGV`` imports beyond ``before`` (which the interpreter's
    site may already have loaded: only what dmpctl adds counts)."""
    code = f"""
import json, sys
{before}
base = set(sys.modules)
from dmpctl.cli.main import cli
code = cli.main(args={list(argv)!r}, standalone_mode=False)
sys.stdout.flush()
new = sorted(set(sys.modules) - base)
print(json.dumps({{"code": code, "new": new}}), file=sys.stderr)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stderr.strip().splitlines()[-1])


def _top(modules) -> set[str]:
    return {m.split(".")[0] for m in modules}


def test_help_imports_no_command_and_nothing_heavy():
    got = _imported("--help", before="pass")
    assert got["code"] == 0
    cli_modules = {m for m in got["new"] if m.startswith("dmpctl.cli.")}
    assert cli_modules == {"dmpctl.cli.main"}
    assert not _top(got["new"]) & {"numpy", "h5py", *HEAVY}


def test_rollout_imports_its_command_only_and_nothing_heavy():
    got = _imported("rollout", "arm_reach", "--library", str(SHIPPED), "-o", "-")
    assert got["code"] is None or got["code"] == 0
    commands = {m for m in got["new"] if m.endswith(("_cmd", "_cmds"))}
    assert commands == {"dmpctl.cli.rollout_cmd"}
    assert not _top(got["new"]) & set(HEAVY)
    assert "dmpctl.robot.arm" not in got["new"]  # arm_reach was learned without a robot
    assert "dmpctl.storage.transaction" not in got["new"]  # a read takes no write path


def test_inspect_of_the_library_imports_nothing_heavy():
    got = _imported("inspect", "--library", str(SHIPPED))
    commands = {m for m in got["new"] if m.endswith(("_cmd", "_cmds"))}
    assert commands == {"dmpctl.cli.inspect_cmd"}
    assert not _top(got["new"]) & set(HEAVY)
