"""``dmpctl rollout`` and ``dmpctl generalize``: primitives out as trajectories."""

from __future__ import annotations

import os

import click

from dmpctl.cli.learn_cmd import cluster_options, cluster_spec
from dmpctl.cli.main import EXIT_LIMITS
from dmpctl.cli.options import (
    Progress,
    echo_json,
    json_option,
    library_option,
    obstacle_options,
    open_library,
    parse_floats,
    parse_limit,
)
from dmpctl.errors import UsageError


def limit_options(f):
    opts = [
        click.option("--max-vel", help="Velocity limit: one value or one per dimension."),
        click.option("--max-acc", help="Acceleration limit: one value or one per dimension."),
        click.option(
            "--fit-limits",
            is_flag=True,
            help="Stretch each run to the shortest duration within the limits.",
        ),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


def output_kind(path: str | None, allowed: tuple[str, ...]) -> str | None:
    if path is None:
        return None
    if path == "-":
        return "csv"
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    ext = {"hdf5": "h5"}.get(ext, ext)
    if ext not in allowed:
        raise UsageError(f"{path}: output must be {' or '.join('.' + a for a in allowed)}")
    return ext


def check_output_folder(*paths) -> None:
    from dmpctl.errors import DataError

    for p in paths:
        if p and p != "-" and not os.path.isdir(os.path.dirname(os.path.abspath(p))):
            raise DataError(f"{p}: folder does not exist")


def load(library_path, name):
    from dmpctl.catalog import load_primitive

    return load_primitive(open_library(library_path), name)


@click.command("rollout")
@click.argument("name")
@click.option("--start", multiple=True, help="Start: values in dimension order, or dim=value.")
@click.option("--goal", multiple=True, help="Goal: values in dimension order, or dim=value.")
@click.option("--v0", multiple=True, help="Initial velocity (per s), like --start.")
@click.option("--duration", type=float, help="Duration in seconds [default: learned].")
@click.option("--tau", type=float, help="Temporal scaling factor: 2 is twice as slow.")
@click.option("--dt", type=float, help="Time step in seconds [default: learned].")
@click.option("--cycles", type=float, help="Rhythmic: number of cycles to roll out.")
@click.option("--amplitude", help="Rhythmic: amplitude factor, one value or one per dimension.")
@click.option("--anchor", multiple=True, help="Rhythmic: centre of the oscillation, like --goal.")
@click.option("--period", type=float, help="Rhythmic: period in seconds [default: learned].")
@click.option("--start-quat", metavar="W,X,Y,Z", help="Cartesian: start orientation.")
@click.option("--goal-quat", metavar="W,X,Y,Z", help="Cartesian: goal orientation.")
@click.option("-o", "--output", help="Write the trajectory: .csv (- for stdout) or .mcap.")
@click.option("--rrd", type=click.Path(dir_okay=False), help="Log the rollout to a Rerun file.")
@click.option("--demo", "demo_path", help="Demonstration to log beside it (--rrd).")
@obstacle_options
@limit_options
@json_option
@library_option
def rollout(
    name,
    start,
    goal,
    v0,
    duration,
    tau,
    dt,
    cycles,
    amplitude,
    anchor,
    period,
    start_quat,
    goal_quat,
    output,
    rrd,
    demo_path,
    obstacle_specs,
    obstacles_path,
    avoidance,
    lam,
    beta,
    gamma,
    max_vel,
    max_acc,
    fit_limits,
    as_json,
    library_path,
):
    """Roll a primitive out to a new start, goal and duration.

    Without -o, --rrd or --json the trajectory goes to stdout as CSV (columns
    t, then <dim>, <dim>_vel, <dim>_acc per dimension). Exit code 3: the
    rollout broke a --max-vel/--max-acc limit.

    \b
    Rhythmic primitives take --cycles or --duration, --amplitude, --anchor,
    --period (or --tau); Cartesian ones a position --goal x,y,z and
    --goal-quat w,x,y,z, and write PoseStamped to .mcap. Limits apply to the
    position of a pose.

    \b
    Examples:
      dmpctl rollout arm_reach --goal panda_joint1=0.4 -o reach.csv
      dmpctl rollout s_1 --goal 0.03,0.02 --duration 2 --json
      dmpctl rollout arm_reach --tau 2 -o slow.mcap --rrd slow.rrd
      dmpctl rollout wiping --cycles 10 --amplitude 1.5 -o wipe.csv
      dmpctl rollout ee_pose --goal z=0.3 --goal-quat 0,1,0,0 -o pose.mcap
      dmpctl rollout s_1 --obstacle 0.01,0.01,r=0.004 --json
    """
    from dmpctl.cli.kinds import RolloutRequest, limit_dims, load_obstacles, roll
    from dmpctl.core.batch import Limits

    kind = output_kind(output, ("csv", "mcap"))
    check_output_folder(output, rrd)
    prim = load(library_path, name)
    limits = Limits.from_values(
        limit_dims(prim), parse_limit(max_vel, "--max-vel"), parse_limit(max_acc, "--max-acc")
    )
    obstacles = load_obstacles(obstacle_specs, obstacles_path)
    req = RolloutRequest(
        obstacles=obstacles,
        avoidance=avoidance,
        lam=lam,
        beta=beta,
        gamma=gamma,
        start=start,
        goal=goal,
        v0=v0,
        duration=duration,
        tau=tau,
        dt=dt,
        cycles=cycles,
        amplitude=amplitude,
        anchor=anchor,
        period=period,
        start_quat=start_quat,
        goal_quat=goal_quat,
        limits=limits,
        fit_limits=fit_limits,
    )
    done = roll(prim, req)
    traj, summary = done.traj, done.summary
    if kind is None and not rrd and not as_json:
        kind, output = "csv", "-"
    if kind == "csv":
        from dmpctl.io.trajcsv import write_trajectory_csv
        from dmpctl.io.writers import atomic_output

        with atomic_output(output) as fh:
            write_trajectory_csv(fh, traj)
    elif kind == "mcap" and done.pose is not None:
        from dmpctl.io.writers import write_pose_mcap

        write_pose_mcap(output, *done.pose)
    elif kind == "mcap":
        from dmpctl.io.writers import write_joint_state_mcap

        write_joint_state_mcap(output, traj.t, traj.x, traj.v, traj.names)
    if rrd:
        from dmpctl.viz.rerun_log import write_rrd

        demo = None
        if demo_path:
            from dmpctl.cli.learn_cmd import load_demos

            demo = load_demos([demo_path], {})[0][0]
        poses = None if done.pose is None else [done.pose[1:]]
        write_rrd(
            rrd,
            [done.path],
            demo=demo,
            labels=[name],
            poses=poses,
            obstacles=None if obstacles is None else obstacles.centers,
            obstacle_radii=None if obstacles is None else obstacles.radii,
        )
    if as_json:
        echo_json({"name": name, "kind": prim.kind, **summary})
    if limits.active and not summary["within_limits"]:
        click.echo(f"Warning: {name}: the rollout breaks a limit", err=True)
        raise SystemExit(EXIT_LIMITS)


def grid_of_goals(specs, prim):
    """Cartesian product of ``dim=lo:hi:n`` specs; other dimensions keep the learned goal."""
    import numpy as np

    axes = []
    for spec in specs:
        key, sep, rng = spec.partition("=")
        parts = rng.split(":")
        if not sep or len(parts) != 3:
            raise UsageError(f"--goal-grid {spec!r}: expected dim=lo:hi:n")
        if key not in prim.names:
            raise UsageError(
                f"--goal-grid: unknown dimension {key!r} (dimensions: {', '.join(prim.names)})"
            )
        lo, hi = parse_floats(f"{parts[0]},{parts[1]}", f"--goal-grid {key}")
        try:
            n = int(parts[2])
        except ValueError:
            raise UsageError(f"--goal-grid {key}: n must be an integer, got {parts[2]!r}") from None
        if n < 1:
            raise UsageError(f"--goal-grid {key}: n must be at least 1, got {n}")
        axes.append((prim.names.index(key), np.linspace(lo, hi, n)))
    if len({i for i, _ in axes}) != len(axes):
        raise UsageError("--goal-grid: a dimension is given twice")
    mesh = np.meshgrid(*[a for _, a in axes], indexing="ij")
    goals = np.tile(prim.goal, (mesh[0].size, 1))
    for (i, _), m in zip(axes, mesh, strict=True):
        goals[:, i] = m.ravel()
    return goals


def summary_header(names, clearance: bool = False) -> list[str]:
    return (
        ["run"]
        + [f"start_{n}" for n in names]
        + [f"goal_{n}" for n in names]
        + ["duration", "final_error"]
        + [f"peak_vel_{n}" for n in names]
        + [f"peak_acc_{n}" for n in names]
        + (["min_clearance"] if clearance else [])
        + ["within_limits"]
    )


def write_summary(fh, s, names, clearance=None) -> None:
    from dmpctl.io.trajcsv import summary_rows

    fh.write(",".join(summary_header(names, clearance is not None)) + "\n")
    fh.write(summary_rows(s, 0, clearance))


@click.command("generalize")
@click.argument("name")
@click.option(
    "--goals",
    "goals_path",
    help="CSV of goals: a header of dimension names "
    "(missing ones keep the learned goal), or one value per dimension per row.",
)
@click.option(
    "--goal-grid",
    multiple=True,
    metavar="DIM=LO:HI:N",
    help="A grid of goals over DIM (repeatable: the product of the grids).",
)
@click.option("--starts", "starts_path", help="CSV of starts: one row, or one per goal.")
@click.option(
    "--durations",
    help="Durations in seconds, comma-separated; every goal is run with each [default: learned].",
)
@click.option("--dt", type=float, help="Time step in seconds [default: learned].")
@click.option(
    "-o",
    "--output",
    help="All trajectories: long-format .csv (- for stdout) with a run column, or .h5 arrays.",
)
@click.option(
    "--summary",
    "summary_path",
    help="Per-run summary CSV (- for stdout); the default output when -o is not given.",
)
@click.option("--rrd", type=click.Path(dir_okay=False), help="Log every run's path to Rerun.")
@click.option("--chunk", type=int, default=64, show_default=True, help="Runs computed at once.")
@cluster_options(
    "Runs per Dask task with --workers/--scheduler [default: auto, at most 16384; fewer "
    "with -o/--rrd]; each task still computes --chunk runs at once."
)
@obstacle_options
@limit_options
@library_option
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
    obstacle_specs,
    obstacles_path,
    avoidance,
    lam,
    beta,
    gamma,
    max_vel,
    max_acc,
    fit_limits,
    library_path,
):
    """Roll a primitive out to many goals (and starts, durations) in one batch.

    Runs are numbered duration by duration, goal by goal. Exit code 3: some
    runs broke a --max-vel/--max-acc limit (their within_limits is false).

    \b
    Examples:
      dmpctl generalize arm_reach --goal-grid panda_joint1=-0.5:0.5:101 --summary -
      dmpctl generalize stroke_a --goals goals.csv -o runs.csv --max-acc 20
      dmpctl generalize arm_reach --goals goals.csv --max-vel 1 --fit-limits -o runs.h5
      dmpctl generalize arm_reach --goal-grid panda_joint1=-1:1:1000000 --workers 8 --summary s.csv

    \b
    With --workers N (a local Dask cluster) or --scheduler ADDRESS the runs
    are computed in chunks of --chunk-size on the workers; the outputs are
    the same bytes as without.
    """
    import numpy as np

    from dmpctl.core.batch import Limits, summarize_batch
    from dmpctl.io.trajcsv import read_points

    kind = output_kind(output, ("csv", "h5"))
    check_output_folder(output, summary_path, rrd)
    if output == "-" and summary_path == "-":
        raise UsageError("-o and --summary cannot both be stdout")
    if bool(goals_path) == bool(goal_grid):
        raise UsageError("give --goals FILE or --goal-grid DIM=LO:HI:N")
    if chunk < 1:
        raise UsageError(f"--chunk must be at least 1, got {chunk}")
    cluster = cluster_spec(workers, scheduler, chunk_size)
    from dmpctl.cli.kinds import load_obstacles

    obstacles = load_obstacles(obstacle_specs, obstacles_path)
    prim = load(library_path, name)
    if prim.kind != "discrete":
        raise UsageError(
            f"generalize rolls out discrete primitives; {name!r} is {prim.kind}: use rollout"
        )
    avoid = None
    if obstacles is not None:
        if fit_limits:
            raise UsageError("--fit-limits is not available with obstacles")
        if cluster.distributed:
            raise UsageError("obstacles run in-process: drop --workers/--scheduler")
        obstacles.check_dims(prim.n_dims)
        avoid = {
            "obstacles": obstacles,
            "method": avoidance,
            "lam": lam,
            "beta": beta,
            "gamma": gamma,
        }
    goals = (
        read_points(goals_path, prim.names, prim.goal, "goals")
        if goals_path
        else grid_of_goals(goal_grid, prim)
    )
    starts = prim.x0[None]
    if starts_path:
        starts = read_points(starts_path, prim.names, prim.x0, "starts")
        if starts.shape[0] not in (1, goals.shape[0]):
            raise UsageError(
                f"{starts_path}: {starts.shape[0]} starts for {goals.shape[0]} "
                "goals: give one start or one per goal"
            )
    starts = np.broadcast_to(starts, goals.shape)
    durs = [prim.tau] if durations is None else parse_floats(durations, "--durations")
    if any(d <= 0 for d in durs):
        raise UsageError("--durations must be positive")
    if dt is not None:
        from dmpctl.cli.kinds import check_dt

        check_dt(dt, min(durs))
    n_g = goals.shape[0]
    all_goals = np.tile(goals, (len(durs), 1))
    all_starts = np.tile(starts, (len(durs), 1))
    all_durs = np.repeat(durs, n_g)
    limits = Limits.from_values(
        prim.n_dims, parse_limit(max_vel, "--max-vel"), parse_limit(max_acc, "--max-acc")
    )
    R = all_goals.shape[0]
    bar = Progress(R, "rollouts", min_total=1000)
    if cluster.distributed:
        from dmpctl.parallel import generalize_job, open_runner

        with open_runner(cluster) as runner:
            broken = generalize_job(
                runner,
                prim,
                name,
                starts=all_starts,
                goals=all_goals,
                durations=all_durs,
                dt=dt,
                limits=limits,
                fit_limits=fit_limits,
                chunk=chunk,
                chunk_size=chunk_size,
                summary_path=summary_path or (None if output else "-"),
                summary_header=",".join(summary_header(prim.names)),
                output=output,
                kind=kind,
                rrd=rrd,
                progress=bar.update,
            )
        bar.close()
        if broken:
            click.echo(f"Warning: {broken} of {R} runs break a limit", err=True)
            raise SystemExit(EXIT_LIMITS)
        return
    clearance = None
    if avoid is not None:
        from dmpctl.cli.kinds import summarize_avoiding

        s, clearance = summarize_avoiding(
            prim, avoid, all_starts, all_goals, all_durs, dt, limits, chunk
        )
    else:
        s = summarize_batch(
            prim,
            starts=all_starts,
            goals=all_goals,
            durations=all_durs,
            dt=dt,
            limits=limits,
            fit_limits=fit_limits,
            chunk=chunk,
            progress=None if output or rrd else bar.update,
        )
    if output or rrd:
        write_runs(prim, name, kind, output, rrd, s, dt, chunk, bar, avoid)
    bar.close()
    if summary_path or not output:
        from dmpctl.io.writers import atomic_output

        with atomic_output(summary_path or "-") as fh:
            write_summary(fh, s, prim.names, clearance)
    broken = int((~s.within_limits).sum())
    if broken:
        click.echo(f"Warning: {broken} of {R} runs break a limit", err=True)
        raise SystemExit(EXIT_LIMITS)


def write_runs(prim, name, kind, output, rrd, s, dt, chunk, bar, avoid=None) -> None:
    """Roll out every run of summary ``s`` and stream it to the outputs, in run order."""
    import contextlib

    from dmpctl.core.discrete.rollout import rollout_batch
    from dmpctl.io.trajcsv import trajectory_columns, trajectory_header, write_rows

    R = s.n_runs
    paths = [] if rrd else None
    with contextlib.ExitStack() as stack:
        fh = h5 = None
        if kind == "csv":
            from dmpctl.io.writers import atomic_output

            fh = stack.enter_context(atomic_output(output))
            fh.write(",".join(["run"] + trajectory_header(prim.names)) + "\n")
        elif kind == "h5":
            from dmpctl.io.batch_h5 import BatchH5Writer

            h5 = BatchH5Writer(output, R, prim.names, name)
        lo = 0
        while lo < R:
            # Consecutive runs with the same duration share one batch.
            hi = lo + 1
            while hi < R and hi - lo < chunk and s.duration[hi] == s.duration[lo]:
                hi += 1
            if avoid is None:
                b = rollout_batch(
                    prim,
                    x0=s.start[lo:hi],
                    goals=s.goal[lo:hi],
                    duration=float(s.duration[lo]),
                    dt=dt,
                )
            else:
                from dmpctl.cli.kinds import avoid_batch

                b = avoid_batch(
                    prim,
                    avoid["obstacles"],
                    avoid["method"],
                    avoid["lam"],
                    avoid["beta"],
                    avoid["gamma"],
                    s.start[lo:hi],
                    s.goal[lo:hi],
                    float(s.duration[lo]),
                    dt,
                )
            for k in range(hi - lo):
                run = lo + k
                if fh is not None:
                    rows = trajectory_columns(b.t, b.x[k], b.v[k], b.a[k])
                    write_rows(fh, rows, prefix=[str(run)] * rows.shape[0])
                if h5 is not None:
                    h5.add(
                        run,
                        b.t,
                        b.x[k],
                        b.v[k],
                        b.a[k],
                        s.start[run],
                        s.goal[run],
                        float(s.duration[run]),
                    )
                if paths is not None:
                    paths.append(b.run(k))
            lo = hi
            bar.update(lo)
        if h5 is not None:
            h5.close()
    if rrd:
        from dmpctl.viz.rerun_log import write_rrd

        obs = None if avoid is None else avoid["obstacles"]
        write_rrd(
            rrd,
            paths,
            obstacles=None if obs is None else obs.centers,
            obstacle_radii=None if obs is None else obs.radii,
        )


COMMANDS = [rollout, generalize]
