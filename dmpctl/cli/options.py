"""Shared options and argument parsing for the commands."""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import click

from dmpctl.core.defaults import DEFAULT_BETA, DEFAULT_GAMMA, DEFAULT_LAM, DEFAULT_STEER_BETA
from dmpctl.core.numbers import finite_float
from dmpctl.errors import UsageError


def library_option(f):
    return click.option(
        "--library",
        "library_path",
        type=click.Path(),
        shell_complete=complete_files,
        envvar="DMPCTL_LIBRARY",
        default=None,
        help="Library file, or folder library (a name ending in /) "
        "[default: library/primitives.h5, or $DMPCTL_LIBRARY].",
    )(f)


def json_option(f):
    return click.option("--json", "as_json", is_flag=True, help="Print JSON on stdout.")(f)


def open_library(path: str | None):
    from dmpctl.storage import Library

    return Library(path)


def load_primitive(library_path: str | None, name: str):
    """Primitive ``name`` of the library at ``library_path`` (the default library: None)."""
    from dmpctl.catalog import load_primitive as load

    return load(open_library(library_path), name)


def load_stored(library_path: str | None, name: str):
    """``(primitive, its stored meta)`` of ``name``, from one read of the library."""
    from dmpctl.catalog import load_entry

    return load_entry(open_library(library_path), name)


def echo_json(obj) -> None:
    click.echo(json.dumps(obj, indent=2, sort_keys=False, default=_json_default))


def _json_default(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def parse_floats(text: str, what: str) -> list[float]:
    """``"1,2.5,-3"`` -> [1.0, 2.5, -3.0] (UsageError naming ``what``)."""
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            out.append(finite_float(part))
        except ValueError as e:
            raise UsageError(f"{what}: {part!r} is {e}") from None
    return out


def parse_vector(texts: Sequence[str], names: Sequence[str], base, what: str):
    """A per-dimension vector from ``--goal`` style values.

    Either comma-separated values for every dimension in order, or
    ``name=value`` pairs (comma-separated or repeated) for some dimensions,
    the others keeping ``base``.
    """
    import numpy as np

    if not texts:
        return None
    parts = [p.strip() for t in texts for p in t.split(",") if p.strip()]
    pairs = [p for p in parts if "=" in p]
    if pairs and len(pairs) != len(parts):
        raise UsageError(f"{what}: mix of name=value pairs and plain values")
    if not pairs:
        values = parse_floats(",".join(parts), what)
        if len(values) != len(names):
            raise UsageError(
                f"{what}: expected {len(names)} values ({', '.join(names)}), got {len(values)}"
            )
        return np.array(values)
    out = np.array(base, dtype=float, copy=True)
    for p in pairs:
        key, _, val = p.partition("=")
        key = key.strip()
        if key not in names:
            raise UsageError(f"{what}: unknown dimension {key!r} (dimensions: {', '.join(names)})")
        out[list(names).index(key)] = parse_floats(val, f"{what} {key}")[0]
    return out


def parse_limit(text: str | None, what: str):
    return None if text is None else parse_floats(text, what)


class Progress:
    """A progress line on stderr, shown only when stderr is a terminal."""

    def __init__(self, total: int, label: str, min_total: int = 2) -> None:
        self.total = total
        self.label = label
        self.enabled = sys.stderr.isatty() and total >= min_total
        self._last = -1

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        pct = int(100 * done / max(self.total, 1))
        if pct != self._last:
            self._last = pct
            width = 30
            filled = width * done // max(self.total, 1)
            bar = "#" * filled + "-" * (width - filled)
            sys.stderr.write(f"\r{self.label} [{bar}] {done}/{self.total}")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _apply(f, opts):
    for opt in reversed(opts):
        f = opt(f)
    return f


def choice_option(*decls: str, choices: Sequence[str], help: str):
    """An option taking one of ``choices``, the first by default."""
    return click.option(
        *decls, type=click.Choice(list(choices)), default=choices[0], show_default=True, help=help
    )


def output_option(what: str):
    return click.option("-o", "--output", help=what, shell_complete=complete_files)


@dataclass(frozen=True)
class LimitArgs:
    """The values of ``--max-vel``, ``--max-acc`` and ``--fit-limits``, as typed."""

    max_vel: str | None
    max_acc: str | None
    fit_limits: bool

    def limits(self, prim):
        """The Limits over ``prim``'s point coordinates (None: no limit given)."""
        from dmpctl.jobs.rollout import limits_for

        vel = parse_limit(self.max_vel, "--max-vel")
        acc = parse_limit(self.max_acc, "--max-acc")
        try:
            return limits_for(prim, vel, acc)
        except UsageError as e:
            # the library names the parameter; the user typed the option
            msg = str(e).replace("max_vel", "--max-vel").replace("max_acc", "--max-acc")
            raise UsageError(msg) from None


def grouped(dest: str, build: Callable[..., Any], opts: list) -> Callable:
    """Apply ``opts`` to a command that receives their values as one argument,
    ``dest = build(**values)``, so that its signature stays short."""
    keys = [p.name for p in _apply(lambda: None, opts).__click_params__]

    def decorate(f):
        @functools.wraps(f)
        def callback(*args, **kwargs):
            kwargs[dest] = build(**{k: kwargs.pop(k) for k in keys})
            return f(*args, **kwargs)

        return _apply(callback, opts)

    return decorate


#: ``--max-vel``, ``--max-acc``, ``--fit-limits``: the command gets ``limit_args`` (LimitArgs).
limit_options = grouped(
    "limit_args",
    LimitArgs,
    [
        click.option("--max-vel", help="Velocity limit: one value or one per dimension."),
        click.option("--max-acc", help="Acceleration limit: one value or one per dimension."),
        click.option(
            "--fit-limits",
            is_flag=True,
            help="Stretch each run to the shortest duration within the limits.",
        ),
    ],
)


#: How a CSV file is laid out (``learn``, ``inspect``): its columns, time column and unit.
_CSV_LAYOUT = [
    click.option(
        "--columns",
        help="CSV columns to use as dimensions, comma-separated (a file without a "
        "header row: the names of its columns, in order).",
    ),
    click.option(
        "--time-column",
        help="CSV time column [default: t, time or timestamp; %time; sec + nanosec].",
    ),
    click.option(  # no default: the reader detects ms, us, ns (and says so)
        "--time-unit",
        type=click.Choice(["s", "ms", "us", "ns"]),
        help="Unit of the CSV time column [default: s, or ms, us, ns when the values "
        "are epochs in that unit or make no sense in seconds; a note says so].",
    ),
]


def reader_options(f):
    """Options of the demonstration readers (``learn``, ``inspect``, ``--demo``)."""
    return _apply(
        f,
        [
            click.option("--topic", help="MCAP topic to read (default: the only readable one)."),
            *_CSV_LAYOUT,
            click.option(
                "--joints",
                help="Joint names to keep (JointState), comma-separated, from whichever "
                "publisher of the topic carries them.",
            ),
            click.option(
                "--frame",
                help="Read the pose of this TF frame (from /tf, /tf_static or "
                "foxglove FrameTransforms): a Cartesian demonstration.",
            ),
            click.option(
                "--base",
                help="With --frame: the frame the pose is in [default: the root of the tree].",
            ),
            click.option(
                "--joint-topic",
                metavar="TOPIC",
                help="With --frame: the JointState topic whose joints at the demonstration's "
                "start are stored as the primitive's start joints (the IK starts there) "
                "[default: /joint_states, when recorded].",
            ),
            choice_option(
                "--time-source",
                choices=["header", "log"],
                help="MCAP time: the header stamp or the log time.",
            ),
            click.option(
                "--split-gap",
                type=float,
                help="Split an MCAP recording at time gaps longer than this (s) [default: 1.0].",
            ),
            click.option("--dedupe", is_flag=True, help="Drop samples with repeated timestamps."),
        ],
    )


def csv_layout_options(f):
    """``--columns``, ``--time-column``, ``--time-unit`` alone (``inspect`` of a CSV file)."""
    return _apply(f, _CSV_LAYOUT)


def _names(text: str | None) -> list[str] | None:
    """A comma-separated list of names, or None."""
    return [p.strip() for p in text.split(",") if p.strip()] if text else None


def csv_layout(kw: dict) -> dict:
    """The keyword arguments of :func:`dmpctl.io.csv.read_csv` from the layout options."""
    return {
        "columns": _names(kw.pop("columns")),
        "time_column": kw.pop("time_column"),
        "time_unit": kw.pop("time_unit"),
    }


def read_options(kw: dict) -> dict:
    """The keyword arguments of :func:`dmpctl.io.read_demos` from the reader options."""
    return {
        "topic": kw.pop("topic"),
        **csv_layout(kw),
        "joints": _names(kw.pop("joints")),
        "frame": kw.pop("frame"),
        "base": kw.pop("base"),
        "joint_topic": kw.pop("joint_topic"),
        "time_source": kw.pop("time_source"),
        "split_gap": kw.pop("split_gap"),
        "dedupe": kw.pop("dedupe"),
    }


def cluster_options(chunk_help: str):
    """``--workers``, ``--scheduler`` and ``--chunk-size`` (``learn --each``, ``generalize``)."""

    def decorate(f):
        return _apply(
            f,
            [
                click.option(
                    "--workers",
                    type=int,
                    metavar="N",
                    default=1,
                    show_default=True,
                    help="Run on a local Dask cluster of N worker processes (1: in this process).",
                ),
                click.option(
                    "--scheduler",
                    metavar="ADDRESS",
                    envvar="DASK_SCHEDULER_ADDRESS",
                    help="Run on the existing Dask cluster at ADDRESS (tcp://host:port) "
                    "[env: DASK_SCHEDULER_ADDRESS].",
                ),
                click.option("--chunk-size", type=int, metavar="N", help=chunk_help),
            ],
        )

    return decorate


def on_command_line(param: str) -> bool:
    """Whether the option ``param`` was typed (not taken from a default or the environment)."""
    from click.core import ParameterSource

    source = click.get_current_context().get_parameter_source(param)
    return source == ParameterSource.COMMANDLINE


def cluster_spec(workers: int, scheduler: str | None, chunk_size: int | None = None):
    """Where to run, from ``--workers`` and ``--scheduler`` (or ``$DASK_SCHEDULER_ADDRESS``).

    ``--workers N`` on the command line wins over the environment variable.
    """
    from dmpctl.parallel.runners import ClusterSpec

    if chunk_size is not None and chunk_size < 1:
        raise UsageError(f"--chunk-size must be at least 1, got {chunk_size}")
    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    scheduler = scheduler or None
    if scheduler is not None and workers > 1:
        if on_command_line("scheduler"):
            raise UsageError("give --workers N or --scheduler ADDRESS, not both")
        scheduler = None
    return ClusterSpec(workers=workers, scheduler=scheduler)


# -- shell completion: files as the shell completes them, names from the library's index ------


def complete_files(ctx, param, incomplete: str) -> list:
    """The shell's own file completion (click's ``file`` completion item)."""
    from click.shell_completion import CompletionItem

    return [CompletionItem(incomplete, type="file")]


def library_names(ctx, namespace: str) -> list[str]:
    """Entry names of the library in effect (``--library`` typed so far, or the default).

    Reads the index only; any trouble (no library, a damaged one) completes nothing.
    """
    try:
        from dmpctl.storage import Library

        lib = Library((ctx.params.get("library_path") if ctx else None) or None)
        return lib.names(namespace=namespace) if lib.path.is_file() else []
    except Exception:  # completion never prints a traceback
        return []


def name_completer(*namespaces: str, files: bool = False):
    """A ``shell_complete`` for names of ``namespaces`` starting with what was typed."""

    def complete(ctx, param, incomplete: str) -> list:
        from click.shell_completion import CompletionItem

        names = [n for ns in namespaces for n in library_names(ctx, ns)]
        items = [CompletionItem(n) for n in names if n.startswith(incomplete)]
        return items + (complete_files(ctx, param, incomplete) if files else [])

    return complete


complete_primitives = name_completer("primitives")


def trajectory_output_options(f):
    """``-o`` (CSV or MCAP), ``--rrd`` and ``--demo``: where one trajectory goes."""
    return _apply(
        f,
        [
            click.option(
                "-o",
                "--output",
                shell_complete=complete_files,
                help="Write the trajectory: .csv (- for stdout) or .mcap.",
            ),
            click.option(
                "--rrd",
                shell_complete=complete_files,
                help="Log the trajectory to a Rerun file (- for stdout).",
            ),
            click.option(
                "--demo",
                "demo_path",
                shell_complete=complete_files,
                help="Demonstration to log beside it (--rrd).",
            ),
        ],
    )


@dataclass(frozen=True)
class ObstacleArgs:
    """The values of ``--obstacle``, ``--obstacles``, ``--avoidance`` and the field's
    parameters, as typed."""

    specs: tuple[str, ...]
    path: str | None
    method: str
    lam: float | None
    beta: float | None
    gamma: float | None
    margin: float | None = None

    def avoidance(self):
        """The :class:`~dmpctl.jobs.avoid.Avoidance` they ask for, or None."""
        if not self.specs and not self.path:
            words = {"lam": "--lambda", "beta": "--beta", "gamma": "--gamma", "margin": "--margin"}
            asked = [w for k, w in words.items() if getattr(self, k) is not None]
            if asked:  # a field's parameter without a field: refused, not ignored
                raise UsageError(f"{asked[0]} needs --obstacle or --obstacles")
            return None
        from dmpctl.io.obstacles import parse_obstacles, read_obstacles_csv
        from dmpctl.jobs.avoid import Avoidance

        parts = []
        if self.specs:
            parts.append(parse_obstacles(self.specs))
        if self.path:
            parts.append(read_obstacles_csv(self.path))
        obstacles = parts[0] if len(parts) == 1 else type(parts[0]).stack(parts)
        given = ("lam", "beta", "gamma", "margin")
        return Avoidance(obstacles, self.method, **{k: getattr(self, k) for k in given})


#: ``--obstacle``, ``--obstacles``, ``--avoidance`` and the field's parameters: the command
#: gets ``obstacle_args`` (ObstacleArgs); its obstacles file is ``obstacle_args.path``.
obstacle_options = grouped(
    "obstacle_args",
    ObstacleArgs,
    [
        click.option(
            "--obstacle",
            "specs",
            multiple=True,
            metavar="X,Y[,Z][,r=R]",
            help="An obstacle (repeatable): its center, and a radius (distance is to the surface).",
        ),
        click.option(
            "--obstacles",
            "path",
            metavar="FILE.csv",
            shell_complete=complete_files,
            help="Obstacles from a CSV file (columns x,y[,z][,r][,vx,vy[,vz]]).",
        ),
        choice_option(
            "--avoidance",
            "method",
            choices=["park", "steering"],
            help="Dynamic potential field (Park 2008) or steering angle (Hoffmann 2009).",
        ),
        click.option(
            "--lambda",
            "lam",
            type=float,
            help="Park: field strength lambda, relative to the movement's size L (the field "
            f"uses lambda L^2) [default: {DEFAULT_LAM:g}].",
        ),
        click.option(
            "--beta",
            type=float,
            help=f"Park: exponent beta [default: {DEFAULT_BETA:g}]; steering: beta "
            f"[default: {DEFAULT_STEER_BETA:.4g} = 20/pi].",
        ),
        click.option(
            "--gamma", type=float, help=f"Steering: gain gamma [default: {DEFAULT_GAMMA:g}]."
        ),
        click.option(
            "--margin",
            type=click.FloatRange(min=0, min_open=True),
            help="With a robot (joint-space primitive): the links' obstacle margin in metres; "
            "obstacles are in the robot's base frame [default: 0.1 of the robot's size].",
        ),
    ],
)
