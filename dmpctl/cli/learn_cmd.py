"""``dmpctl learn``: demonstrations in, primitives into the library."""

from __future__ import annotations

import os
from pathlib import Path

import click

from dmpctl import kinds
from dmpctl.cli.options import (
    Progress,
    choice_option,
    cluster_options,
    cluster_spec,
    complete_files,
    echo_json,
    json_option,
    library_option,
    on_command_line,
    open_library,
    read_options,
    reader_options,
)
from dmpctl.cli.outputs import guard_outputs
from dmpctl.cli.robot_options import learn_robot, learn_robot_option
from dmpctl.core.defaults import (
    DEFAULT_ALPHA,
    DEFAULT_CARTESIAN_K,
    DEFAULT_K,
    DEFAULT_OVERLAP,
    FILES_PER_TASK,
)
from dmpctl.errors import UsageError
from dmpctl.tasks.defaults import DEFAULT_REST_SPEED, DEFAULT_REST_TIME


def parse_kernels(text: str, tolerance: str | None) -> int | str:
    """``--kernels``: a positive integer, or ``auto`` (which needs ``--tolerance``)."""
    if text == "auto":
        if tolerance is None:
            raise UsageError("--kernels auto needs --tolerance E (absolute, or E% of the extent)")
        return "auto"
    if tolerance is not None:
        raise UsageError("--tolerance goes with --kernels auto")
    try:
        return int(text)
    except ValueError:
        raise UsageError(f"--kernels: expected a number or auto, got {text!r}") from None


def parse_take(text: str | None) -> tuple[int, ...] | None:
    """``--take 1,3`` -> (1, 3)."""
    if text is None:
        return None
    out = []
    for part in text.split(","):
        try:
            k = int(part)
        except ValueError:
            raise UsageError(f"--take: {part.strip()!r} is not a demonstration number") from None
        if k < 1:
            raise UsageError(f"--take: demonstrations are numbered from 1, got {k}")
        out.append(k)
    return tuple(out)


def stored_line(s: dict) -> str:
    """The line ``learn`` prints for a stored primitive (``s``: its report)."""
    return (
        f"stored {s['name']}: {s['kind']}, {len(s['dims'])} dims, {s['kernels']} kernels, "
        f"{s['duration']:.3f} s, fit RMSE {s['rmse']:.3g} ({s['demos']} demo"
        f"{'s' if s['demos'] != 1 else ''})"
    )


def learn_each_files(
    paths, names, opts, tags, cluster, chunk_size, keep_going, replace, as_json, library_path, robot
) -> None:
    """``learn --each``: one primitive per file, here or on Dask; one library write (on
    Dask into a folder library, the workers write segments that this write adopts)."""
    from dmpctl.catalog import created_timestamp
    from dmpctl.parallel import failure_line, learn_each, open_runner

    created = created_timestamp()
    progress = Progress(len(paths), "learning")
    lib = open_library(library_path)
    if robot is not None and Path(robot).exists():
        robot = str(Path(robot).resolve())  # workers elsewhere read it as the client does
    each = dict(tags=tags, created=created, chunk_size=chunk_size, keep_going=keep_going)
    with open_runner(cluster) as runner, lib.writing_job(runner.distributed) as job:
        result = learn_each(
            paths,
            names,
            opts,
            runner=runner,
            progress=progress.update,
            robot=robot,
            job=job,
            **each,
        )
        progress.close()
        if job is not None:
            lib.adopt(result.segments, [s["name"] for s in result.reports], replace=replace)
    if result.records:
        lib.put_many(result.records, replace=replace, index=result.index)
    if as_json:
        out = {"library": str(lib.path), "stored": result.reports}
        if keep_going:
            out["failed"] = [{"path": f.path, "error": str(f.error)} for f in result.failures]
        echo_json(out)
    else:
        for s in result.reports:
            click.echo(stored_line(s), err=True)
    for f in result.failures:
        click.echo(f"Error: {failure_line(f)}", err=True)
    if result.failures:
        raise SystemExit(1)


def listed_files(demos: tuple[str, ...], files_from: str | None) -> tuple[str, ...]:
    """DEMOS, then the paths of ``--files-from`` (one per line, ``-``: standard input;
    blank lines skipped): a fleet's 10^5 files do not fit on a command line."""
    if files_from is not None:
        from dmpctl.io.common import read_text

        if files_from == "-" and "-" in demos:
            raise UsageError("standard input cannot be both a demonstration and --files-from")
        text, _ = read_text(files_from, "list of files")
        demos = (*demos, *(line for line in text.splitlines() if line.strip()))
    if not demos:
        raise UsageError("give the demonstrations: DEMOS... or --files-from FILE")
    return demos


@click.command("learn")
@click.argument("demos", nargs=-1, shell_complete=complete_files)
@click.option(
    "--files-from",
    metavar="FILE",
    help="Also the demonstration files listed in FILE, one path per line (- for stdin).",
)
@click.option("--name", help="Name of the primitive learned from all DEMOS.")
@click.option("--each", is_flag=True, help="One primitive per file, named after the file.")
@click.option(
    "--kernels",
    "n_kernels",
    default="50",
    show_default=True,
    help="Number of kernels per dimension, or auto: the fewest within --tolerance.",
)
@click.option(
    "--tolerance",
    metavar="E[%]",
    help="With --kernels auto: the largest reproduction RMSE, absolute or in % of the "
    "movement's extent.",
)
@choice_option(
    "--kind",
    choices=["auto", *kinds.NAMES],
    help="Primitive kind; auto: cartesian for pose demonstrations (x y z qw qx qy qz), "
    "else discrete.",
)
@click.option(
    "--period",
    type=float,
    help="Rhythmic: the period in seconds [default: estimated from the demonstration].",
)
@choice_option("--formulation", choices=["pastor", "ijspeert"], help="Transformation system.")
@click.option(
    "--placement",
    default="time",
    show_default=True,
    help="Kernel placement: time (equally spaced in time), phase, or optimized (Lauretti 2017).",
)
@choice_option(
    "--regression", choices=["ridge", "lwr"], help="Global least squares or local regression (LWR)."
)
@click.option(
    "--stiffness",
    "K",
    type=float,
    help=f"K; D = 2 sqrt(K) (critically damped) [default: {DEFAULT_K:g}; "
    f"cartesian {DEFAULT_CARTESIAN_K:g}].",
)
@click.option(
    "--alpha",
    type=float,
    default=DEFAULT_ALPHA,
    show_default=True,
    help="Phase constant: s(T) = exp(-alpha).",
)
@click.option(
    "--overlap",
    type=float,
    help=f"Height at which neighbouring kernels cross [default: {DEFAULT_OVERLAP}].",
)
@reader_options
@click.option(
    "--take",
    metavar="N[,N...]",
    help="Use only these demonstrations of each file (numbered from 1, as inspect lists them).",
)
@click.option("--dt", type=float, help="Resample the demonstrations to this step (s).")
@click.option(
    "--smooth",
    type=int,
    metavar="WINDOW",
    help="Savitzky-Golay smoothing over WINDOW samples before differentiating.",
)
@click.option("--trim", is_flag=True, help="Trim rest at the start and the end.")
@click.option("--tag", "tags", multiple=True, help="Tag to store with the primitive (repeatable).")
@click.option(
    "--segment",
    metavar="auto|at=T1,T2,...",
    help="Cut one long demonstration into NAME.1, NAME.2, ... at its rests (auto) or at "
    "times in seconds from its start, and store a task NAME that sequences them.",
)
@click.option(
    "--rest-speed",
    type=float,
    default=DEFAULT_REST_SPEED,
    show_default=True,
    help="--segment auto: a rest is where the speed stays below this fraction of the peak speed...",
)
@click.option(
    "--rest-time",
    type=float,
    default=DEFAULT_REST_TIME,
    show_default=True,
    help="...for at least this many seconds (--segment auto).",
)
@click.option(
    "--parameterized",
    is_flag=True,
    help="With --name: one DMP per demonstration, kept as one primitive parameterized by "
    "each demonstration's query (Ude et al. 2010); rollouts to a new query regress weights, "
    "duration, start and goal from them.",
)
@click.option(
    "--query",
    "query_dims",
    metavar="DIM[,DIM...]",
    help="--parameterized: the goal's dimensions that are the query [default: all].",
)
@click.option(
    "--query-file",
    type=click.Path(dir_okay=False),
    help="--parameterized: a CSV of task parameters, a header of names and one row per "
    "demonstration (in the order they are read), as the query instead of the goal.",
)
@click.option(
    "--query-regression",
    type=click.Choice(["gp", "lwr"]),
    default="gp",
    show_default=True,
    help="--parameterized: Gaussian process regression or locally weighted regression.",
)
@click.option("--replace", is_flag=True, help="Replace primitives that already exist.")
@learn_robot_option
@cluster_options(f"--each on Dask: files per task [default: auto, at most {FILES_PER_TASK}].")
@click.option(
    "--keep-going",
    is_flag=True,
    help="--each: learn and store the files that can be, list the others (exit code 1).",
)
@json_option
@library_option
@guard_outputs({}, flags={"as_json": "--json"})
def learn(
    demos,
    files_from,
    name,
    each,
    n_kernels,
    tolerance,
    kind,
    period,
    formulation,
    placement,
    regression,
    K,
    alpha,
    overlap,
    take,
    dt,
    smooth,
    trim,
    tags,
    segment,
    rest_speed,
    rest_time,
    parameterized,
    query_dims,
    query_file,
    query_regression,
    replace,
    robot,
    workers,
    scheduler,
    chunk_size,
    keep_going,
    as_json,
    library_path,
    **kw,
):
    """Learn primitives from demonstration files (CSV, MCAP, ROS bags) and store them.

    \b
    With --name, one primitive is learned from all DEMOS together; with
    --each, one primitive per file, named after the file's stem.

    \b
    With --segment (and --name NAME), one long demonstration is cut into
    movements, at its rests (auto: slower than --rest-speed times the peak
    speed for at least --rest-time seconds) or at the given times; they are
    learned as NAME.1, NAME.2, ... and a task NAME sequences them, with the
    rests as holds (run it with dmpctl compose NAME). One library write.

    \b
    Examples:
      dmpctl learn sample_data/arm_reach_place.csv --name arm_reach
      dmpctl learn --each sample_data/strokes/*.csv --tag strokes
      dmpctl learn sample_data/pour.csv --segment auto --name pour
      dmpctl learn sample_data/pour.csv --segment at=2.3,4.7 --name pour3
      dmpctl learn --each demos/*.mcap --workers 8 --keep-going
      find fleet -name '*.mcap' | dmpctl learn --each --files-from - --library fleet.lib/
      dmpctl learn sample_data/shelf/*.csv --name shelf_reach --parameterized --query z
      dmpctl learn sample_data/arm_reach_place.mcap --take 1 --name reach --robot panda
      dmpctl learn sample_data/panda_bag --name arm_bag          # a rosbag2 folder
      dmpctl learn sample_data/panda_bag --frame panda_hand --base panda_link0 --name hand

    \b
    --each with --workers N (a local Dask cluster) or --scheduler ADDRESS
    learns the files in parallel; the library is still written once, by
    this process. --keep-going stores what could be learned, lists the
    files that could not (one line each on stderr) and exits with 1.
    """
    from dmpctl.catalog import created_timestamp
    from dmpctl.learning import LearnOptions, learn_segmented, learned, read_files
    from dmpctl.storage import check_name

    demos = listed_files(demos, files_from)
    if bool(name) == bool(each):
        raise UsageError("give either --name NAME or --each")
    cluster = cluster_spec(workers, scheduler, chunk_size)
    if not each and (keep_going or workers > 1 or on_command_line("scheduler")):
        raise UsageError("--workers, --scheduler and --keep-going work with --each")
    seg_spec = None
    if segment is not None:
        if each:
            raise UsageError("--segment needs --name NAME, not --each")
        from dmpctl.tasks.segment import parse_segment

        seg_spec = parse_segment(segment)  # refuse a bad spec before reading any file
    opts = LearnOptions(
        n_kernels=parse_kernels(n_kernels, tolerance),
        tolerance=tolerance,
        kind=kind,
        period=period,
        formulation=formulation,
        placement=placement,
        regression=regression,
        K=K,
        alpha=alpha,
        overlap=overlap,
        dt=dt,
        smooth=smooth,
        trim=trim,
        take=parse_take(take),
        read=read_options(kw),
    )
    model = learn_robot(robot)  # a bad URDF is refused before any file is read
    spec = _query_spec(parameterized, query_dims, query_file, query_regression, each, segment)
    if each:
        # Path(p).stem, 5 times faster (a fleet's 10^5 files are named on the client)
        names = [os.path.splitext(os.path.basename(os.path.normpath(p)))[0] for p in demos]
        if "-" in demos:
            raise UsageError("--each needs files, not standard input")
        from collections import Counter

        dup = {n for n, k in Counter(names).items() if k > 1}  # not names.count: n^2
        if dup:
            raise UsageError(f"--each: several files would be named {sorted(dup)[0]!r}")
    else:
        names = [name]
    for n in names:
        check_name(n)
    if not replace:  # a name clash is found before the work, not after it
        lib = open_library(library_path)
        lib.check_new(names)
        if segment is not None:
            lib.check_new(names, namespace="tasks")
    if each:
        each_args = (chunk_size, keep_going, replace, as_json, library_path, robot)
        return learn_each_files(demos, names, opts, tags, cluster, *each_args)
    progress = Progress(len(demos), "reading")
    pooled = read_files(demos, opts, progress.update)
    progress.close()
    created = created_timestamp()
    if spec is not None:
        from dmpctl.learn_parameterized import learned_parameterized

        items = [learned_parameterized(name, pooled, opts, spec, tags=tags, created=created)]
        segmented = None
    elif seg_spec is None:
        items = [learned(name, pooled, opts, tags=tags, created=created)]
        segmented = None
    else:
        if len(pooled) != 1:
            raise UsageError(
                f"--segment cuts one demonstration, but {', '.join(demos)} hold {len(pooled)}"
            )
        segmented = learn_segmented(
            pooled[0],
            name,
            opts,
            segment,
            rest_speed=rest_speed,
            rest_time=rest_time,
            tags=tags,
            created=created,
        )
        items = segmented.items
    _store(items, segmented, name, replace, as_json, library_path, model)


def _query_spec(parameterized, dims, path, method, each, segment):
    """The query of ``--parameterized`` (None without it); its options without it are refused."""
    if not parameterized:
        if dims is not None or path is not None or on_command_line("query_regression"):
            raise UsageError("--query, --query-file and --query-regression go with --parameterized")
        return None
    if each or segment is not None:
        raise UsageError("--parameterized needs --name NAME, not --each or --segment")
    if dims is not None and path is not None:
        raise UsageError("give --query or --query-file, not both")
    from dmpctl.learn_parameterized import QuerySpec

    names = None if dims is None else tuple(d.strip() for d in dims.split(",") if d.strip())
    return QuerySpec(dims=names, file=path, method=method)


def _with_robot(records: dict, model) -> dict:
    """Each record with the robot ``model`` stored in its meta (None: as they are)."""
    if model is None:
        return records
    from dmpctl.robot.store import with_robot

    return {n: with_robot(r, model, n) for n, r in records.items()}


def _store(items, segmented, name, replace, as_json, library_path, model) -> None:
    """One library write of everything learned; report it."""
    records = _with_robot({it.name: it.record for it in items}, model)
    index = {it.name: it.index for it in items if it.index is not None}
    if segmented is not None:
        records[name], index[name] = segmented.task_record, segmented.task_index
    lib = open_library(library_path)
    lib.put_many(records, replace=replace, index=index)
    stored = [it.report for it in items]
    if as_json:
        out = {"library": str(lib.path), "stored": stored}
        if segmented is not None:
            out["task"] = segmented.task_info
        echo_json(out)
        return
    for s in stored:
        click.echo(stored_line(s), err=True)
    if segmented is not None:
        info = segmented.task_info
        click.echo(
            f"stored task {name}: {info['n_steps']} steps, "
            f"{info['duration']:.3f} s, reproduces the demonstration with RMSE "
            f"{info['rmse']:.3g} (max error {info['max_error']:.3g})",
            err=True,
        )
