"""``dmpctl learn``: demonstrations in, primitives into the library."""

from __future__ import annotations

from pathlib import Path

import click

from dmpctl.cli.options import (
    Progress,
    echo_json,
    json_option,
    library_option,
    open_library,
)
from dmpctl.core.defaults import DEFAULT_OVERLAP
from dmpctl.errors import UsageError
from dmpctl.tasks.defaults import DEFAULT_REST_SPEED, DEFAULT_REST_TIME


def reader_options(f):
    """Options of the demonstration readers (shared with ``inspect`` and ``rollout --demo``)."""
    opts = [
        click.option("--topic", help="MCAP topic to read (default: the only readable one)."),
        click.option("--columns", help="CSV columns to use as dimensions, comma-separated."),
        click.option("--joints", help="Joint names to keep (JointState), comma-separated."),
        click.option("--time-column", help="CSV time column [default: t, time or timestamp]."),
        click.option(
            "--time-unit",
            type=click.Choice(["s", "ms", "us", "ns"]),
            default="s",
            show_default=True,
            help="Unit of the CSV time column.",
        ),
        click.option(
            "--time-source",
            type=click.Choice(["header", "log"]),
            default="header",
            show_default=True,
            help="MCAP time: the header stamp or the log time.",
        ),
        click.option(
            "--split-gap",
            type=float,
            help="Split an MCAP recording at time gaps longer than this (s) [default: 1.0].",
        ),
        click.option("--dedupe", is_flag=True, help="Drop samples with repeated timestamps."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


def read_options(kw: dict) -> dict:
    """The keyword arguments of :func:`dmpctl.io.read_demos` from the CLI options."""
    split = lambda s: [p.strip() for p in s.split(",") if p.strip()] if s else None  # noqa: E731
    return {
        "topic": kw.pop("topic"),
        "columns": split(kw.pop("columns")),
        "joints": split(kw.pop("joints")),
        "time_column": kw.pop("time_column"),
        "time_unit": kw.pop("time_unit"),
        "time_source": kw.pop("time_source"),
        "split_gap": kw.pop("split_gap"),
        "dedupe": kw.pop("dedupe"),
    }


def load_demos(paths, read_kw: dict, *, dt=None, smooth=None, trim=False) -> list:
    """Read and preprocess every demonstration of ``paths`` (a list per path)."""
    from dmpctl.learning import LearnOptions, read_file

    opts = LearnOptions(read=read_kw, dt=dt, smooth=smooth, trim=trim)
    return [read_file(p, opts) for p in paths]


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


def cluster_options(chunk_help: str):
    """``--workers``, ``--scheduler`` and ``--chunk-size`` (shared with ``generalize``)."""

    def decorate(f):
        opts = [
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
        ]
        for opt in reversed(opts):
            f = opt(f)
        return f

    return decorate


def _on_command_line(param: str) -> bool:
    from click.core import ParameterSource

    source = click.get_current_context().get_parameter_source(param)
    return source == ParameterSource.COMMANDLINE


def cluster_spec(workers: int, scheduler: str | None, chunk_size: int | None = None):
    """Where to run, from ``--workers`` and ``--scheduler`` (or ``$DASK_SCHEDULER_ADDRESS``).

    ``--workers N`` on the command line wins over the environment variable.
    """
    from dmpctl.parallel import ClusterSpec

    if chunk_size is not None and chunk_size < 1:
        raise UsageError(f"--chunk-size must be at least 1, got {chunk_size}")
    scheduler = scheduler or None
    if scheduler is not None and workers > 1:
        if _on_command_line("scheduler"):
            raise UsageError("give --workers N or --scheduler ADDRESS, not both")
        scheduler = None
    return ClusterSpec(workers=workers, scheduler=scheduler)


def stored_line(s: dict) -> str:
    """The line ``learn`` prints for a stored primitive (``s``: its report)."""
    return (
        f"stored {s['name']}: {s['kind']}, {len(s['dims'])} dims, {s['kernels']} kernels, "
        f"{s['duration']:.3f} s, fit RMSE {s['rmse']:.3g} ({s['demos']} demo"
        f"{'s' if s['demos'] != 1 else ''})"
    )


def learn_each_files(
    paths, names, opts, tags, cluster, chunk_size, keep_going, replace, as_json, library_path
) -> None:
    """``learn --each``: one primitive per file, here or on Dask; one library write."""
    from dmpctl.catalog import created_timestamp
    from dmpctl.parallel import failure_line, learn_each, open_runner

    created = created_timestamp()
    progress = Progress(len(paths), "learning")
    with open_runner(cluster) as runner:
        result = learn_each(
            paths,
            names,
            opts,
            tags=tags,
            created=created,
            runner=runner,
            chunk_size=chunk_size,
            keep_going=keep_going,
            progress=progress.update,
        )
    progress.close()
    lib = open_library(library_path)
    if result.records:
        lib.put_many(result.records, replace=replace, index=result.index)
    if as_json:
        out = {"library": str(lib.path), "stored": result.reports}
        if keep_going:
            out["failed"] = [{"path": f.path, "error": str(f.error)} for f in result.failures]
        echo_json(out)
    else:
        for s in result.reports:
            click.echo(stored_line(s))
    for f in result.failures:
        click.echo(f"Error: {failure_line(f)}", err=True)
    if result.failures:
        raise SystemExit(1)


@click.command("learn")
@click.argument("demos", nargs=-1, required=True)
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
    help="With --kernels auto: the largest reproduction RMSE, absolute or in %% of the "
    "movement's extent.",
)
@click.option(
    "--kind",
    type=click.Choice(["auto", "discrete", "rhythmic", "cartesian"]),
    default="auto",
    show_default=True,
    help="Primitive kind; auto: cartesian for pose demonstrations (x y z qw qx qy qz), "
    "else discrete.",
)
@click.option(
    "--period",
    type=float,
    help="Rhythmic: the period in seconds [default: estimated from the demonstration].",
)
@click.option(
    "--formulation",
    type=click.Choice(["pastor", "ijspeert"]),
    default="pastor",
    show_default=True,
    help="Transformation system.",
)
@click.option(
    "--placement",
    default="time",
    show_default=True,
    help="Kernel placement: time (equally spaced in time), phase, or optimized (Lauretti 2017).",
)
@click.option(
    "--regression",
    type=click.Choice(["ridge", "lwr"]),
    default="ridge",
    show_default=True,
    help="Global least squares or locally weighted regression.",
)
@click.option(
    "--stiffness",
    "K",
    type=float,
    help="K; D = 2 sqrt(K) (critically damped) [default: 156.25; cartesian 400].",
)
@click.option(
    "--alpha",
    type=float,
    default=15.0,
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
@click.option("--replace", is_flag=True, help="Replace primitives that already exist.")
@cluster_options("--each on Dask: files per task [default: auto, at most 16].")
@click.option(
    "--keep-going",
    is_flag=True,
    help="--each: learn and store the files that can be, list the others (exit code 1).",
)
@json_option
@library_option
def learn(
    demos,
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
    replace,
    workers,
    scheduler,
    chunk_size,
    keep_going,
    as_json,
    library_path,
    **kw,
):
    """Learn primitives from demonstration files (CSV or MCAP) and store them.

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

    \b
    --each with --workers N (a local Dask cluster) or --scheduler ADDRESS
    learns the files in parallel; the library is still written once, by
    this process. --keep-going stores what could be learned, lists the
    files that could not (one line each on stderr) and exits with 1.
    """
    from dmpctl.catalog import created_timestamp
    from dmpctl.learning import LearnOptions, learned, read_file
    from dmpctl.storage import check_name

    if bool(name) == bool(each):
        raise UsageError("give either --name NAME or --each")
    cluster = cluster_spec(workers, scheduler, chunk_size)
    if not each and (keep_going or workers > 1 or _on_command_line("scheduler")):
        raise UsageError("--workers, --scheduler and --keep-going work with --each")
    seg_spec = None
    if segment is not None:
        from dmpctl.tasks.segment import parse_segment_option

        if each:
            raise UsageError("--segment needs --name NAME, not --each")
        seg_spec = parse_segment_option(segment)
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
    if each:
        names = [Path(p).stem for p in demos]
        if "-" in demos:
            raise UsageError("--each needs files, not standard input")
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise UsageError(f"--each: several files would be named {sorted(dup)[0]!r}")
    else:
        names = [name]
    for n in names:
        check_name(n)
    if each:
        each_args = (chunk_size, keep_going, replace, as_json, library_path)
        return learn_each_files(demos, names, opts, tags, cluster, *each_args)
    progress = Progress(len(demos), "reading")
    groups = []
    for i, path in enumerate(demos):
        groups.append(read_file(path, opts))
        progress.update(i + 1)
    progress.close()
    if not each:
        groups = [[d for g in groups for d in g]]
    segmentation = None
    options = opts.record_options()
    if seg_spec is not None:
        from dmpctl.tasks.segment import segment_at, segment_auto

        if len(groups[0]) != 1:
            raise UsageError(
                f"--segment cuts one demonstration, but {', '.join(demos)} hold {len(groups[0])}"
            )
        long_demo = groups[0][0]
        if seg_spec[0] == "auto":
            segmentation = segment_auto(long_demo, rest_speed, rest_time)
        else:
            segmentation = segment_at(long_demo, seg_spec[1])
        groups = [[d] for d in segmentation.segments(long_demo)]
        names = [f"{name}.{k + 1}" for k in range(len(groups))]
        for n in names:
            check_name(n)
        options["segment"] = segment
        if seg_spec[0] == "auto":
            options["rest_speed"] = rest_speed
            options["rest_time"] = rest_time
    created = created_timestamp()
    records, stored, dmps, index = {}, [], {}, {}
    progress = Progress(len(names), "learning")
    for i, (prim_name, group) in enumerate(zip(names, groups, strict=True)):
        extra = None
        if segmentation is not None:
            extra = {"segment": {"task": name, **group[0].meta["segment"]}}
        item = learned(
            prim_name, group, opts, tags=tags, created=created, extra_meta=extra, options=options
        )
        records[prim_name] = item.record
        dmps[prim_name] = item.primitive
        if item.index is not None:
            index[prim_name] = item.index
        stored.append(item.report)
        progress.update(i + 1)
    progress.close()
    task_info = None
    if segmentation is not None:
        from dmpctl.tasks.store import segment_task

        task_info = segment_task(name, dmps, segmentation, long_demo, options, created, tags)
        records[name], index[name] = task_info.pop("record"), task_info.pop("index")
    lib = open_library(library_path)
    lib.put_many(records, replace=replace, index=index)
    if as_json:
        out = {"library": str(lib.path), "stored": stored}
        if task_info is not None:
            out["task"] = task_info
        echo_json(out)
    else:
        for s in stored:
            click.echo(stored_line(s))
        if task_info is not None:
            click.echo(
                f"stored task {name}: {task_info['n_steps']} steps, "
                f"{task_info['duration']:.3f} s, reproduces the demonstration with RMSE "
                f"{task_info['rmse']:.3g} (max error {task_info['max_error']:.3g})"
            )


COMMANDS = [learn]
