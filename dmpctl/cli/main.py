"""The ``dmpctl`` command: a click group and the one error boundary.

Exit codes: 0 success; 1 bad data or a runtime error; 2 bad usage;
3 (generalize, rollout) the runs were computed but some broke a limit. A command
that exits non-zero leaves no output file (:mod:`dmpctl.cli.outputs`). Errors are
one ``Error: ...`` line on stderr (``--debug`` adds the traceback). A reader that
closes stdout early (``| head``) ends the command quietly, exit 0.
"""

from __future__ import annotations

import os
import re
import sys
import warnings

import click

from dmpctl.errors import DmpctlError, DmpctlNote, LimitsExceeded
from dmpctl.version import __version__

EPILOG = """\b
Examples:
  dmpctl learn sample_data/strokes/*.csv --each
  dmpctl inspect
  dmpctl rollout arm_reach --goal panda_joint1=0.4 -o out.csv
  dmpctl generalize arm_reach --goal-grid panda_joint1=0:0.5:11 --summary -
"""


#: How the library names a parameter in a message -> what a user of the command types.
#: Library code never names command-line options; its messages are worded for both.
#: A parameter word standing alone: not part of a path, a file or a quoted name.
_WORD = r"(?<![\w./'\"-])(%s)(?![\w./'\"-])"

OPTION_WORDS = (
    (re.compile(r"\(replace=True overwrites (it|them)\)"), r"(use --replace to overwrite \1)"),
    (re.compile(r"\(dedupe=True keeps"), "(--dedupe keeps"),
    (re.compile(r": take (\d)"), r": --take \1"),
    (re.compile(r"^(workers|scheduler|segment) "), r"--\1 "),
    (re.compile(r"\brest_(speed|time)\b"), r"--rest-\1"),
    # reading recordings: joint sets, TF frames
    (re.compile(r"\(select them with joints\)"), "(select them with --joints)"),
    (re.compile(r"\bwith frame and base\b"), "with --frame and --base"),
    (re.compile(r"^base goes with frame\b"), "--base goes with --frame"),
    (re.compile(r"^joint_topic goes with frame\b"), "--joint-topic goes with --frame"),
    (re.compile(_WORD % "joint_topic|start_joints"), lambda m: _flag(m[1])),
    # a request's parameters, as the rollout options name them
    (
        re.compile(r"\bgive (\w+) or (\w+), not both"),
        lambda m: f"give {_flag(m[1])} or {_flag(m[2])}, not both",
    ),
    (re.compile(r"^(\w+)( must| does not apply|:)"), lambda m: _flag(m[1], only_known=True) + m[2]),
    # the CSV reader's parameters (dmpctl.io.csv): "columns=NAME,..." -> "--columns NAME,..."
    (re.compile(r"\b(columns|time_column|time_unit)=(?=\w)"), lambda m: _flag(m[1]) + " "),
    (re.compile(_WORD % "time_column|time_unit"), lambda m: _flag(m[1])),
    (re.compile(r"\bcolumns(?= selects no column)"), "--columns"),
    (
        re.compile(r"\b(columns|time_column|time_unit)(?= and | describe a CSV)"),
        lambda m: _flag(m[1]),
    ),
)

#: Library parameters that are options of the same name (``goal_quat`` -> ``--goal-quat``).
OPTION_PARAMETERS = frozenset(
    "duration cycles anchor goal start v0 amplitude period goal_quat start_quat dt tau "
    "placement formulation regression tolerance overlap alpha kernels topic max_points "
    "query hold".split()
)


def _flag(name: str, only_known: bool = False) -> str:
    if only_known and name not in OPTION_PARAMETERS:
        return name
    return "--" + name.replace("_", "-")


def for_the_command_line(message: str) -> str:
    """``message`` with the library's parameter words as the options a user types."""
    for pattern, option in OPTION_WORDS:
        message = pattern.sub(option, message)
    return message


#: Every command: name -> (``module:attribute`` of its click command, its short help: the
#: first sentence of its help, as ``dmpctl --help`` lists it). A command's module is
#: imported only when that command runs (or its own help is asked for), so start-up
#: costs what the command uses; tests/test_cli_startup.py checks this table against
#: the commands themselves.
COMMANDS: dict[str, tuple[str, str]] = {
    "compose": (
        "dmpctl.cli.compose_cmd:compose",
        "Roll a task out into one continuous trajectory.",
    ),
    "cp": (
        "dmpctl.cli.library_cmds:cp",
        "Copy primitives to another library (or, with --all, convert a whole library).",
    ),
    "export": (
        "dmpctl.cli.library_cmds:export",
        "Export one primitive as JSON (bit for bit: floats as exact values).",
    ),
    "generalize": (
        "dmpctl.cli.generalize_cmd:generalize",
        "Roll a primitive out to many goals (and starts, durations) in one batch.",
    ),
    "import": (
        "dmpctl.cli.library_cmds:import_",
        "Import a primitive exported with ``dmpctl export``.",
    ),
    "inspect": (
        "dmpctl.cli.inspect_cmd:inspect",
        "Show the library, one primitive or task, a demonstration file or ROS bag, or a run "
        "output (Parquet, -o DIR/, runs.h5, .rrd: from their metadata).",
    ),
    "learn": (
        "dmpctl.cli.learn_cmd:learn",
        "Learn primitives from demonstration files (CSV, MCAP, ROS bags) and store them.",
    ),
    "mv": ("dmpctl.cli.library_cmds:mv", "Rename a primitive."),
    "rm": (
        "dmpctl.cli.library_cmds:rm",
        "Remove primitives (or tasks) from the library, in one write.",
    ),
    "rollout": (
        "dmpctl.cli.rollout_cmd:rollout",
        "Roll a primitive out to a new start, goal and duration.",
    ),
    "select": (
        "dmpctl.cli.select_cmd:select",
        "Rank the library's primitives by how well they fit a new goal (and start).",
    ),
}


class DmpctlGroup(click.Group):
    """A click group whose ``main`` is the one error boundary of dmpctl.

    Both the console script and click's CliRunner go through it, so tests see
    exactly what users see.
    """

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        warnings.showwarning = _show_warning
        args = list(sys.argv[1:] if args is None else args)
        debug = "--debug" in args
        try:
            code = super().main(
                args=args,
                prog_name=prog_name or "dmpctl",
                complete_var=complete_var,
                standalone_mode=False,
                **extra,
            )
        except click.exceptions.Exit as e:
            code = e.exit_code
        except click.Abort:
            click.echo("Error: aborted", err=True)
            code = 1
        except click.ClickException as e:
            if debug:
                raise
            click.echo(f"Error: {e.format_message()}", err=True)
            code = e.exit_code
        except LimitsExceeded as e:
            # Data on stdout is out; output files are not (cli.outputs).
            click.echo(f"Error: {e}", err=True)
            code = e.exit_code
        except DmpctlError as e:
            if debug:
                raise
            click.echo(f"Error: {for_the_command_line(str(e))}", err=True)
            code = e.exit_code
        except BrokenPipeError:
            _quiet_stdout()
            code = 0
        except KeyboardInterrupt:
            click.echo("Error: interrupted", err=True)
            code = 130
        if not isinstance(code, int):
            code = 0
        if standalone_mode:
            sys.exit(code)
        return code

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        """The command ``cmd_name``, its module imported now (None: no such command)."""
        if cmd_name not in self.commands and cmd_name in COMMANDS:
            import importlib

            module, attribute = COMMANDS[cmd_name][0].split(":")
            self.add_command(getattr(importlib.import_module(module), attribute), cmd_name)
        return self.commands.get(cmd_name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The commands and their short help, from :data:`COMMANDS`: no command imported.
        Each help is shortened as click shortens a command's own."""
        limit = formatter.width - 6 - max(map(len, COMMANDS))
        rows = [
            (name, click.Command(name, help=COMMANDS[name][1]).get_short_help_str(limit))
            for name in self.list_commands(ctx)
        ]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def invoke(self, ctx: click.Context):
        # click turns a closed stdout into exit 1; the shell's convention is quiet success
        try:
            return super().invoke(ctx)
        except BrokenPipeError:
            _quiet_stdout()
            raise click.exceptions.Exit(0) from None


def _quiet_stdout() -> None:
    """`dmpctl ... | head`: the reader left, not an error of ours; later flushes go nowhere."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


@click.group(
    cls=DmpctlGroup,
    context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
    epilog=EPILOG,
)
@click.version_option(__version__, prog_name="dmpctl")
@click.option("--debug", is_flag=True, help="Show the traceback of an error.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """Learn Dynamic Movement Primitives from demonstrations and manage them in an
    HDF5 movement library.

    The library is library/primitives.h5 (relative to the working directory)
    unless --library or DMPCTL_LIBRARY says otherwise.
    """
    ctx.obj = {"debug": debug}


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    word = "Note" if issubclass(category, DmpctlNote) else "Warning"
    click.echo(f"{word}: {for_the_command_line(str(message))}", err=True)


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    cli.main(args=argv, prog_name="dmpctl")


if __name__ == "__main__":
    main()
