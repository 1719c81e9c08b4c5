"""``dmpctl rollout`` and ``dmpctl generalize``: primitives out as trajectories."""

from __future__ import annotations

import os

import click

from dmpctl.cli.main import EXIT_LIMITS
from dmpctl.cli.options import (
    Progress,
    echo_json,
    json_option,
    library_option,
    open_library,
    parse_floats,
    parse_limit,
    parse_vector,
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


def resolve_duration(prim, duration, tau):
    if duration is not None and tau is not None:
        raise UsageError("give --duration or --tau, not both")
    if tau is not None:
        if tau <= 0:
            raise UsageError(f"--tau must be positive, got {tau!r}")
        return prim.tau * tau
    if duration is not None and duration <= 0:
        raise UsageError(f"--duration must be positive, got {duration!r}")
    return prim.tau if duration is None else duration


def check_dt(dt, duration):
    if dt is None:
        return None
    if dt <= 0:
        raise UsageError(f"--dt must be positive, got {dt!r}")
    if dt > duration:
        raise UsageError(f"--dt ({dt:g} s) is longer than the duration ({duration:g} s)")
    return dt


def run_summary(prim, traj, goal, limits) -> dict:
    import numpy as np

    from dmpctl.core.batch import peak

    pv, pa = peak(np.abs(traj.v)), peak(np.abs(traj.a))
    err = np.abs(traj.x[-1] - goal)
    return {
        "duration": float(traj.t[-1]),
        "dt": float(traj.t[1] - traj.t[0]),
        "n_steps": int(traj.n_steps),
        "start": dict(zip(prim.names, traj.x[0].tolist(), strict=True)),
        "goal": dict(zip(prim.names, np.asarray(goal).tolist(), strict=True)),
        "final_error": float(err.max()),
        "final_error_per_dim": dict(zip(prim.names, err.tolist(), strict=True)),
        "peak_vel": dict(zip(prim.names, pv.tolist(), strict=True)),
        "peak_acc": dict(zip(prim.names, pa.tolist(), strict=True)),
        "within_limits": bool(limits.held(pv[None], pa[None])[0]),
    }


@click.command("rollout")
@click.argument("name")
@click.option("--start", multiple=True, help="Start: values in dimension order, or dim=value.")
@click.option("--goal", multiple=True, help="Goal: values in dimension order, or dim=value.")
@click.option("--v0", multiple=True, help="Initial velocity (per s), like --start.")
@click.option("--duration", type=float, help="Duration in seconds [default: learned].")
@click.option("--tau", type=float, help="Temporal scaling factor: 2 is twice as slow.")
@click.option("--dt", type=float, help="Time step in seconds [default: learned].")
@click.option("-o", "--output", help="Write the trajectory: .csv (- for stdout) or .mcap.")
@click.option("--rrd", type=click.Path(dir_okay=False), help="Log the rollout to a Rerun file.")
@click.option("--demo", "demo_path", help="Demonstration to log beside it (--rrd).")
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
    output,
    rrd,
    demo_path,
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
    Examples:
      dmpctl rollout arm_reach --goal panda_joint1=0.4 -o reach.csv
      dmpctl rollout stroke_a --goal 0.3,0.2 --duration 2 --json
      dmpctl rollout arm_reach --tau 2 -o slow.mcap --rrd slow.rrd
    """
    from dmpctl.core.batch import Limits, summarize_batch
    from dmpctl.core.integrate import rollout as integrate

    kind = output_kind(output, ("csv", "mcap"))
    check_output_folder(output, rrd)
    prim = load(library_path, name)
    names = prim.names
    x0 = parse_vector(start, names, prim.x0, "--start")
    g = parse_vector(goal, names, prim.goal, "--goal")
    v = parse_vector(v0, names, prim.v0 * 0.0, "--v0")
    T = resolve_duration(prim, duration, tau)
    dt = check_dt(dt, T)
    limits = Limits.from_values(
        prim.n_dims, parse_limit(max_vel, "--max-vel"), parse_limit(max_acc, "--max-acc")
    )
    goal_vec = prim.goal if g is None else g
    if fit_limits and limits.active:
        if v is not None:
            raise UsageError("--fit-limits cannot stretch a given --v0")
        s = summarize_batch(
            prim, starts=x0, goals=goal_vec, durations=T, dt=dt, limits=limits, fit_limits=True
        )
        T = float(s.duration[0])
    traj = integrate(prim, x0=x0, goal=g, duration=T, dt=dt, v0=v)
    summary = run_summary(prim, traj, goal_vec, limits)
    if kind is None and not rrd and not as_json:
        kind, output = "csv", "-"
    if kind == "csv":
        from dmpctl.io.trajcsv import write_trajectory_csv
        from dmpctl.io.writers import atomic_output

        with atomic_output(output) as fh:
            write_trajectory_csv(fh, traj)
    elif kind == "mcap":
        from dmpctl.io.writers import write_joint_state_mcap

        write_joint_state_mcap(output, traj.t, traj.x, traj.v, names)
    if rrd:
        from dmpctl.viz.rerun_log import write_rrd

        demo = None
        if demo_path:
            from dmpctl.cli.learn_cmd import load_demos

            demo = load_demos([demo_path], {})[0][0]
        write_rrd(rrd, [traj], demo=demo, labels=[name])
    if as_json:
        echo_json({"name": name, **summary})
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


def summary_header(names) -> list[str]:
    return (
        ["run"]
        + [f"start_{n}" for n in names]
        + [f"goal_{n}" for n in names]
        + ["duration", "final_error"]
        + [f"peak_vel_{n}" for n in names]
        + [f"peak_acc_{n}" for n in names]
        + ["within_limits"]
    )


def write_summary(fh, s, names) -> None:
    import numpy as np

    fh.write(",".join(summary_header(names)) + "\n")
    cols = np.column_stack([s.start, s.goal, s.duration, s.final_error, s.peak_vel, s.peak_acc])
    r = repr
    held = s.within_limits.tolist()
    fh.write(
        "".join(
            f"{i}," + ",".join(map(r, row)) + ("," + ("true" if h else "false")) + "\n"
            for i, (row, h) in enumerate(zip(cols.tolist(), held, strict=True))
        )
    )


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
    prim = load(library_path, name)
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
        write_runs(prim, name, kind, output, rrd, s, dt, chunk, bar)
    bar.close()
    if summary_path or not output:
        from dmpctl.io.writers import atomic_output

        with atomic_output(summary_path or "-") as fh:
            write_summary(fh, s, prim.names)
    broken = int((~s.within_limits).sum())
    if broken:
        click.echo(f"Warning: {broken} of {R} runs break a limit", err=True)
        raise SystemExit(EXIT_LIMITS)


def write_runs(prim, name, kind, output, rrd, s, dt, chunk, bar) -> None:
    """Roll out every run of summary ``s`` and stream it to the outputs, in run order."""
    import contextlib

    from dmpctl.core.integrate import rollout_batch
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
            b = rollout_batch(
                prim, x0=s.start[lo:hi], goals=s.goal[lo:hi], duration=float(s.duration[lo]), dt=dt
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

        write_rrd(rrd, paths)


COMMANDS = [rollout, generalize]
