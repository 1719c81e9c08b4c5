"""``dmpctl generalize``: one primitive rolled out to many goals, starts and durations."""

from __future__ import annotations

import click

from dmpctl.cli.options import (
    Progress,
    cluster_options,
    cluster_spec,
    complete_files,
    complete_primitives,
    library_option,
    limit_options,
    load_stored,
    obstacle_options,
    parse_floats,
)
from dmpctl.cli.outputs import STDOUT, guard_outputs
from dmpctl.cli.robot_options import ROBOT_INPUTS, robot_options
from dmpctl.cli.rollout_options import check_positive_options, kind_options, kind_values
from dmpctl.core.defaults import RUNS_PER_TASK
from dmpctl.errors import LimitsExceeded, UsageError

#: Runs computed at once by default (``--chunk``).
DEFAULT_CHUNK = 64


def grid_of_goals(specs, prim):
    """Cartesian product of ``dim=lo:hi:n`` specs; other dimensions keep the learned goal."""
    import numpy as np

    names = prim.point_names
    axes = []
    for spec in specs:
        key, sep, rng = spec.partition("=")
        parts = rng.split(":")
        if not sep or len(parts) != 3:
            raise UsageError(f"--goal-grid {spec!r}: expected dim=lo:hi:n")
        if key not in names:
            raise UsageError(
                f"--goal-grid: unknown dimension {key!r} (dimensions: {', '.join(names)})"
            )
        lo, hi = parse_floats(f"{parts[0]},{parts[1]}", f"--goal-grid {key}")
        try:
            n = int(parts[2])
        except ValueError:
            raise UsageError(f"--goal-grid {key}: n must be an integer, got {parts[2]!r}") from None
        if n < 1:
            raise UsageError(f"--goal-grid {key}: n must be at least 1, got {n}")
        axes.append((names.index(key), (lo, hi, n)))
    from dmpctl.core.caps import check_goal_grid
    from dmpctl.jobs.grid import GoalGrid

    check_goal_grid([n for _, (_, _, n) in axes])  # before anything is allocated
    if len({i for i, _ in axes}) != len(axes):
        raise UsageError("--goal-grid: a dimension is given twice")
    # built by the tasks, each its own rows: the client never holds the grid
    return GoalGrid(np.asarray(prim.goal, dtype=float), tuple((i, *a) for i, a in axes))


def sweep_points(prim, goals_path, goal_grid, starts_path, durations):
    """``(starts, goals, durations)`` of every run: each goal with each duration."""
    import numpy as np

    from dmpctl.io.trajcsv import read_points
    from dmpctl.jobs.grid import GoalGrid

    if bool(goals_path) == bool(goal_grid):
        raise UsageError("give --goals FILE or --goal-grid DIM=LO:HI:N")
    names = prim.point_names
    goals = (
        read_points(goals_path, names, prim.goal, "goals")
        if goals_path
        else grid_of_goals(goal_grid, prim)
    )
    starts = None  # the kind's own start
    if starts_path:
        starts = read_points(starts_path, names, prim.x0, "starts")
        if starts.shape[0] not in (1, goals.shape[0]):
            raise UsageError(
                f"{starts_path}: {starts.shape[0]} starts for {goals.shape[0]} "
                "goals: give one start or one per goal"
            )
    if durations is None:  # every run at the kind's own timing
        return starts, goals, None
    durs = parse_floats(durations, "--durations")
    if any(d <= 0 for d in durs):
        raise UsageError("--durations must be positive")
    n = len(durs)
    if starts is not None and starts.shape[0] > 1:
        starts = np.tile(starts, (n, 1))
    tiled = goals.tiled(n) if isinstance(goals, GoalGrid) else np.tile(goals, (n, 1))
    return starts, tiled, np.repeat(np.asarray(durs, dtype=float), goals.shape[0])


@click.command("generalize")
@click.argument("name", shell_complete=complete_primitives)
@click.option(
    "--goals",
    "goals_path",
    shell_complete=complete_files,
    help="CSV of goals: a header of dimension names "
    "(missing ones keep the learned goal), or one value per dimension per row.",
)
@click.option(
    "--goal-grid",
    multiple=True,
    metavar="DIM=LO:HI:N",
    help="A grid of goals over DIM (repeatable: the product of the grids).",
)
@click.option(
    "--starts",
    "starts_path",
    shell_complete=complete_files,
    help="CSV of starts: one row, or one per goal.",
)
@click.option(
    "--durations",
    help="Durations in seconds, comma-separated; every goal is run with each [default: learned].",
)
@click.option("--dt", type=float, help="Time step in seconds [default: learned].")
# a point-valued kind option (a rhythmic anchor) is what --goals gives per run
@kind_options(skip_types=("vector",))
@click.option(
    "-o",
    "--output",
    shell_complete=complete_files,
    help="All trajectories: long-format .csv (- for stdout) or .parquet with a run column, "
    ".h5 arrays, or DIR/ (a folder of Parquet parts, written by the tasks).",
)
@click.option(
    "--summary",
    "summary_path",
    shell_complete=complete_files,
    help="Per-run summary: CSV (- for stdout), .parquet, or DIR/ (Parquet parts); "
    "the default output when -o is not given.",
)
@click.option(
    "--rrd", shell_complete=complete_files, help="Log the runs to a Rerun file (- for stdout)."
)
@click.option(
    "--chunk", type=int, default=DEFAULT_CHUNK, show_default=True, help="Runs computed at once."
)
@cluster_options(
    f"Runs per Dask task with --workers/--scheduler [default: auto, at most {RUNS_PER_TASK}; fewer "
    "with -o/--rrd]; each task still computes --chunk runs at once."
)
@obstacle_options
@limit_options
@robot_options
@library_option
@guard_outputs(
    {"output": "-o", "summary_path": "--summary", "rrd": "--rrd"},
    inputs={
        "goals_path": "the --goals file",
        "starts_path": "the --starts file",
        "obstacle_args.path": "the --obstacles file",
        **ROBOT_INPUTS,
    },
    folders=("output", "summary_path"),
)
def generalize(
    name,
    goals_path,
    goal_grid,
    starts_path,
    durations,
    dt,
    output,
    summary_path,
    rrd,
    chunk,
    workers,
    scheduler,
    chunk_size,
    obstacle_args,
    limit_args,
    robot_args,
    library_path,
    **kind_options,
):
    """Roll a primitive out to many goals (and starts, durations) in one batch.

    Runs are numbered duration by duration, goal by goal. Every kind: a
    rhythmic primitive's goals are the centres of its oscillation (its
    anchors), a pose's goals its positions. Exit code 3: some runs broke a
    --max-vel/--max-acc limit or one of the robot's (their within_limits is false).

    \b
    Examples:
      dmpctl generalize arm_reach --goal-grid panda_joint1=-0.5:0.5:101 --summary -
      dmpctl generalize stroke_a --goals goals.csv -o runs.csv --max-acc 20
      dmpctl generalize arm_reach --goals goals.csv --max-vel 1 --fit-limits -o runs.h5
      dmpctl generalize wiping --goal-grid x=0.3:0.5:5 --cycles 4 --summary -
      dmpctl generalize arm_reach --goal-grid panda_joint1=-1:1:1000000 --workers 8 --summary s.csv
      dmpctl generalize arm_reach --goal-grid panda_joint1=-1:1:10000 --workers 8 -o runs/
      dmpctl generalize reach --robot panda --goal-grid panda_joint1=-1:1:21 --rrd reach.rrd

    \b
    With a robot (--robot, or the one learn --robot stored) every joint is
    checked against its URDF position and velocity limits too, and every
    summary row gives the end effector's final pose (ee_x ... ee_qz, base
    frame) and path length. With a robot, --obstacle is in its base frame and
    the links avoid it (summary columns link_clearance, link_clearance_link,
    link_clearance_obstacle, ee_deviation, collision; a run whose links enter
    an obstacle breaks a limit). A Cartesian primitive with --robot is executed
    by the robot's joints (inverse kinematics from --start-joints, every run):
    -o and --rrd hold the joints, each row its tracking error
    (ik_max_position_error m, ik_max_rotation_error rad; the largest is noted
    on stderr) and joints_within_limits.

    \b
    With --workers N (a local Dask cluster) or --scheduler ADDRESS the runs
    are computed in chunks of --chunk-size on the workers; the outputs are
    the same bytes as without. A folder output (-o DIR/, --summary DIR/) is
    written by the tasks, one Parquet part each (the folder must be shared
    with the workers), and its manifest last (docs/runs-parquet.md).
    """
    from dmpctl.cli.outputs import runs_output_kind
    from dmpctl.jobs.generalize import Outputs, Sweep, Tally
    from dmpctl.jobs.generalize import generalize as run

    kind = runs_output_kind(output, ("csv", "h5", "parquet"))
    summary_kind = runs_output_kind(summary_path, ("parquet",), other="csv")
    if chunk < 1:
        raise UsageError(f"--chunk must be at least 1, got {chunk}")
    check_positive_options(("--dt", dt))
    cluster = cluster_spec(workers, scheduler, chunk_size)
    avoid = obstacle_args.avoidance()
    if avoid is not None and limit_args.fit_limits:
        raise UsageError("--fit-limits is not available with obstacles")
    prim, meta = load_stored(library_path, name)  # one read: the primitive and its robot
    starts, goals, durs = sweep_points(prim, goals_path, goal_grid, starts_path, durations)
    joints = _in_joints(robot_args, prim, avoid, library_path, name, meta)
    arm = None if joints is not None else robot_args.arm(library_path, name, prim.names, meta=meta)
    limits = limit_args.limits(prim)
    sweep = Sweep(
        starts=starts,
        goals=goals,
        durations=durs,
        limits=limits if arm is None else arm.limits(limits),
        dt=dt,
        options=kind_values(prim, kind_options),
        fit_limits=limit_args.fit_limits,
        avoid=avoid if joints is None else None,  # with joints: the links', not the tool's
        chunk=chunk,
        arm=arm,
        joints=joints,
    )
    outputs = Outputs(
        summary=summary_path or (None if output or rrd == STDOUT else STDOUT),
        trajectories=output,
        format=kind,
        rrd=rrd,
        summary_format=summary_kind or "csv",
    )
    tally = Tally()
    broken = _run(run, prim, name, sweep, outputs, cluster, chunk_size, tally)
    for key, (value, i) in tally.maxima.items():  # the inverse kinematics' tracking errors
        click.echo(f"Note: largest {key}: {value:.3g} (run {i})", err=True)
    if broken:
        detail = f" (first: {tally.first_break})" if tally.first_break else ""
        raise LimitsExceeded(f"{broken} of {sweep.n_runs} runs break a limit{detail}")


def _in_joints(robot_args, prim, avoid, library_path, name, meta):
    """A Cartesian primitive with ``--robot``: its runs executed by the robot's joints
    (:class:`~dmpctl.robot.ik.InJoints`, from ``--start-joints`` or the start recorded
    with primitive ``name``, the links clear of the obstacles); else None."""
    arm = robot_args.pose_arm(prim.names, library_path, name, prim.point_names, meta)
    robot_args.check_start_used(arm is not None)
    if arm is None:
        return None
    from dmpctl.robot.ik import InJoints

    return InJoints(arm, robot_args.start(arm, library_path, name, meta), avoid)


def _run(run, prim, name, sweep, outputs, cluster, chunk_size, tally) -> int:
    from dmpctl.parallel.runners import open_runner

    bar = Progress(sweep.n_runs, "rollouts", min_total=1000)
    with open_runner(cluster) as runner:
        broken = run(
            prim,
            name,
            sweep,
            outputs,
            runner=runner,
            part_size=chunk_size,
            progress=bar.update,
            tally=tally,
        )
    bar.close()
    return broken
