"""``generalize``: one primitive rolled out to many starts, goals and durations.

One pipeline, whatever runs it: the runs are cut into parts of consecutive
runs; each part is summarized (and, when asked, rolled out in full) by
:func:`run_part`, in this process (:class:`~dmpctl.parallel.runners.SerialRunner`)
or on Dask workers (:class:`~dmpctl.parallel.runners.DaskRunner`), which get the
primitive as its stored mapping, never a class read from a file. This process
writes every output, in run order, through temporary files that replace the
targets only when the whole job succeeded. A run's numbers do not depend on
which other runs share its batch, so the outputs are the same bytes however
the job is cut and wherever it runs.

Runs are numbered duration by duration, goal by goal. Within a part, runs of
one duration are integrated ``chunk`` at a time (vectorized across runs).
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from dmpctl.core.batch import envelope, max_oversampling
from dmpctl.core.primitive import BatchRequest, BatchRollout, Primitive, RolloutRequest
from dmpctl.errors import DmpctlError, DmpctlWarning, UsageError
from dmpctl.io.parquet import TableSpec
from dmpctl.jobs.arm_rows import fill_arm, judge_arm, tally_arm
from dmpctl.jobs.sinks import STDOUT, Tally  # noqa: F401  (STDOUT: ``Outputs.summary``'s stdout)
from dmpctl.jobs.summary import (
    Runs,
    empty_runs,
    fill_peaks,
    fill_runs,
    fit_to_limits,
    set_peaks,
    summary_header,
)
from dmpctl.jobs.sweep import Sweep


def _couplings(prim: Primitive, sweep: Sweep) -> tuple:
    avoid = _avoidance(sweep)
    return () if avoid is None else avoid.terms(prim)


def _avoidance(sweep: Sweep):
    """The sweep's avoidance: with a robot, of its links (obstacles in its base frame)."""
    if sweep.avoid is not None and sweep.arm is not None:
        return sweep.avoid.for_arm(sweep.arm)
    return sweep.avoid


def summarize(
    prim: Primitive,
    sweep: Sweep,
    progress: Callable[[int], None] | None = None,
    keep: dict[int, tuple[BatchRollout, Any]] | None = None,
) -> Runs:
    """One row per run of ``sweep`` (see :class:`~dmpctl.jobs.summary.Runs`).

    A kind's fast path (:attr:`~dmpctl.core.primitive.Kind.peaks`) gives the same
    numbers without rolling every position out; else each batch is rolled out,
    and kept in ``keep`` (first run -> the batch and the joints executing it, or None)
    when given, for :func:`batches`.
    """
    from dmpctl import kinds

    # position limits and a robot's end effector need every position: no fast path
    rolled_out = sweep.limits.bounded or sweep.arm is not None or sweep.joints is not None
    fast = None if rolled_out else kinds.kind_of(prim).peaks
    R = sweep.n_runs
    runs = empty_runs(R, len(prim.point_names))
    runs.goal[:] = sweep.goals
    couplings = _couplings(prim, sweep)
    done = 0
    durations = sweep.durations
    if durations is None:  # the kind's own timing, the same for every run
        own = RolloutRequest(options=sweep.options)
        durations = np.full(R, prim.movement_duration(own))
    runs.duration[:] = durations
    need = np.ones(R, dtype=int)  # per run: the refinement its peaks still need
    for T in np.unique(durations):
        idx = np.flatnonzero(durations == T)
        # the fast path shares one set of responses over the whole group, chunk by chunk
        got = None if fast is None else fast(prim, sweep.request(idx, couplings), sweep.chunk)
        if got is not None:
            need[idx] = fill_peaks(runs, idx, got)
        for lo in range(0, idx.size if got is None else 0, sweep.chunk):
            sel = idx[lo : lo + sweep.chunk]
            request = sweep.request(sel, couplings)
            b, need[sel], joints = _fill_rolled(prim, sweep, runs, sel, request)
            if keep is not None and sel[-1] - sel[0] + 1 == sel.size:
                keep[int(sel[0])] = (b, joints)
        done += idx.size
        if progress is not None:
            progress(done)
    _refine_peaks(prim, sweep, runs, durations, need, couplings)
    if sweep.starts is not None:  # as asked (the rollouts start there)
        runs.start[:] = sweep.starts
    fit_to_limits(runs, sweep.limits, sweep.fit_limits)
    judge_arm(sweep, runs)
    return runs


def _fill_rolled(prim: Primitive, sweep: Sweep, runs: Runs, sel, request: BatchRequest):
    """Rows ``sel`` rolled out; the batch, per run the refinement its peaks need, and the
    joints executing the batch (:attr:`Sweep.joints`; else None)."""
    b = prim.rollout_batch(request)
    clearance = None
    if sweep.avoid is not None and sweep.arm is None:  # with a robot: its links' (fill_arm)
        clearance = sweep.avoid.min_clearance(b.path.x, b.path.t)
    need = fill_runs(runs, sel, b, clearance)
    return b, need, fill_arm(prim, sweep, runs, sel, request, b)


def _refine_peaks(prim: Primitive, sweep: Sweep, runs: Runs, durations, need, couplings) -> None:
    """Peaks of the continuous trajectories: runs whose envelope's slack is too large
    for their peak are evaluated again on a grid ``m`` times finer (m a power of two,
    :meth:`~dmpctl.core.batch.Envelope.oversampling`), until it is small enough.

    Each run's refinement depends on that run alone, so its numbers do not depend on
    which runs share its batch; runs of one timing and one refinement share one.
    """
    from dmpctl import kinds

    fast = kinds.kind_of(prim).peaks
    base = prim.dt if sweep.dt is None else sweep.dt
    coupled = bool(couplings)
    cap = np.array([max_oversampling(int(T / base) + 1, coupled) for T in durations])
    level = np.ones(runs.n_runs, dtype=int)  # the refinement the peaks were taken at
    while True:
        todo = (need > 1) & (level < cap)
        if not todo.any():
            return
        level = np.where(todo, np.minimum(level * need, cap), level)
        for T, m in sorted({(float(durations[i]), int(level[i])) for i in np.flatnonzero(todo)}):
            idx = np.flatnonzero(todo & (durations == T) & (level == m))
            dense = replace(sweep, dt=base / m)
            got = None if fast is None else fast(prim, dense.request(idx, couplings), sweep.chunk)
            if got is not None:
                need[idx] = set_peaks(runs, idx, got["vel"], got["acc"])
                continue
            for lo in range(0, idx.size, sweep.chunk):
                sel = idx[lo : lo + sweep.chunk]
                path = prim.rollout_batch(dense.request(sel, couplings)).path
                need[sel] = set_peaks(runs, sel, envelope(path.v, axis=1), envelope(path.a, axis=1))


def batches(
    prim: Primitive, sweep: Sweep, runs: Runs, kept: dict | None = None
) -> Iterator[tuple[int, BatchRollout, Any]]:
    """Every run of ``runs`` rolled out in full, as ``(first run, batch, joints)`` in run
    order (joints: the BatchTrajectory of :attr:`Sweep.joints` executing it, else None).

    Consecutive runs of one timing share a batch of at most ``sweep.chunk`` runs. A
    batch that :func:`summarize` already rolled out (``kept``) is not rolled out
    again (nor are its joints) unless fitting to limits stretched it.
    """
    couplings = _couplings(prim, sweep)
    R = runs.n_runs
    lo = 0
    while lo < R:
        hi = lo + 1
        while (
            hi < R
            and hi - lo < sweep.chunk
            and runs.duration[hi] == runs.duration[lo]
            and runs.time_scale[hi] == runs.time_scale[lo]
        ):
            hi += 1
        done, joints = (None, None) if kept is None else kept.pop(lo, (None, None))
        if done is None or done.n_runs != hi - lo or (runs.time_scale[lo:hi] != 1.0).any():
            done = prim.rollout_batch(sweep.request(slice(lo, hi), couplings, runs))
            joints = None if sweep.joints is None else sweep.joints.joints(done)[0]
        yield lo, done, joints
        lo = hi


# -- parts: what a runner computes -----------------------------------------------------------


@dataclass(frozen=True)
class Wanted:
    """What a part returns besides its counts.

    summary, csv : the summary's and the long format's CSV text
    arrays : the rolled-out batches (HDF5, Rerun)
    summary_table, runs_table : the Parquet tables (:class:`~dmpctl.io.parquet.TableSpec`),
        returned, or written by the task as its part file in ``summary_dir``/``runs_dir``
    fast_csv : format the CSV compiled or with Arrow (the job is large; the same bytes as ``repr``)
    """

    summary: bool = False
    csv: bool = False
    arrays: bool = False
    summary_table: TableSpec | None = None
    runs_table: TableSpec | None = None
    summary_dir: str | None = None
    runs_dir: str | None = None
    fast_csv: bool | None = None

    @property
    def rolling_out(self) -> bool:
        return self.csv or self.arrays or self.runs_table is not None


@dataclass
class Part:
    """What :func:`run_part` returns for runs ``first_run ... first_run + n_runs - 1``.

    ``files``: table (``summary``, ``runs``) -> the manifest entry of the part file
    the task wrote.
    """

    first_run: int
    n_runs: int
    broken: int
    columns: tuple[str, ...] = ()  # the summary's extra columns
    outside: int = 0  # runs flagged outside_range (extrapolated) by their kind
    summary: str | None = None
    csv: str | None = None
    runs: Runs | None = None
    batches: list[tuple[int, BatchRollout, Any]] | None = None  # (first run, batch, joints)
    summary_rows: Any = None  # pyarrow.Table
    runs_rows: Any = None  # pyarrow.Table
    files: dict[str, dict] = field(default_factory=dict)
    first_break: str | None = None  # the first broken run's first broken limit, in words
    maxima: dict[str, tuple[float, int]] = field(default_factory=dict)  # see Tally


def run_part(
    kind: str, mapping, sweep: Sweep, first_run: int, wanted: Wanted, index: int = 0
) -> Part:
    """A task of a generalize job: the rows (and trajectories) of one part of the runs.

    ``kind`` and ``mapping`` are the primitive as stored (rebuilt through the
    registry), so a task is plain values. ``index``: the task's place in the job
    (its part file is :func:`~dmpctl.io.parquet.part_name` of it).
    """
    from dmpctl import kinds

    prim = kinds.get(kind).primitive.from_mapping(mapping, where="primitive")
    sweep = sweep.built()
    rolled: dict | None = {} if wanted.rolling_out else None
    runs = summarize(prim, sweep, keep=rolled)
    outside = int(np.count_nonzero(runs.extra.get(OUTSIDE, np.zeros(0)) > 0))
    out = Part(first_run, runs.n_runs, runs.broken, columns=tuple(runs.extra), outside=outside)
    if runs.broken:
        from dmpctl.jobs.breaks import first_break

        out.first_break = first_break(prim.point_names, sweep.limits, runs, first_run)
    tally_arm(runs, first_run, out)
    if wanted.summary:
        from dmpctl.io.trajcsv import summary_rows

        out.summary = summary_rows(runs, first_run, wanted.fast_csv)
    if wanted.summary_table is not None:
        from dmpctl.io.parquet import summary_table

        table = summary_table(wanted.summary_table, runs, first_run)
        if wanted.summary_dir is None:
            out.summary_rows = table
        else:
            with _part_writer(wanted.summary_dir, index, wanted.summary_table) as writer:
                writer.write(table)
                entry = writer.close()
            out.files["summary"] = {**entry, "first_run": first_run, "runs": runs.n_runs}
    if wanted.rolling_out:
        _roll_out_part(prim, sweep, runs, rolled, wanted, out, index)
    return out


def _roll_out_part(prim, sweep, runs, rolled, wanted: Wanted, out: Part, index: int) -> None:
    import io

    from dmpctl.io.parquet import runs_table
    from dmpctl.io.trajcsv import write_runs_csv

    text = io.StringIO() if wanted.csv else None
    kept = [] if wanted.arrays else None
    spec = wanted.runs_table
    tables: list = []
    with contextlib.ExitStack() as stack:
        writer = None
        if spec is not None and wanted.runs_dir is not None:
            writer = stack.enter_context(_part_writer(wanted.runs_dir, index, spec))
        for lo, b, joints in batches(prim, sweep, runs, rolled):
            run0 = out.first_run + lo
            traj = b.traj if joints is None else joints  # the joints' when a robot executes it
            if text is not None:
                write_runs_csv(text, traj, run0, wanted.fast_csv)
            if kept is not None:
                kept.append((run0, b, joints))
            if spec is not None:
                table = runs_table(spec, traj, run0)
                writer.write(table) if writer is not None else tables.append(table)
        if writer is not None:
            out.files["runs"] = {**writer.close(), "first_run": out.first_run, "runs": out.n_runs}
    out.csv = None if text is None else text.getvalue()
    out.batches = kept
    out.runs = runs if wanted.arrays else None
    if spec is not None and writer is None:
        import pyarrow as pa

        out.runs_rows = pa.concat_tables(tables)


def _part_writer(folder: str, index: int, spec: TableSpec):
    from dmpctl.io.parquet import open_table, part_name

    return open_table(os.path.join(folder, part_name(index)), spec)


#: The summary column in which a kind flags runs outside what it was demonstrated for (1.0).
OUTSIDE = "outside_range"


# -- the job ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Outputs:
    """Where a job writes.

    summary : the per-run summary's path (``-``: standard output, CSV), as ``summary_format``
    trajectories : every run's samples, as ``format``
    format, summary_format : ``csv`` (long format), ``h5`` (arrays, trajectories only),
        ``parquet`` (one file), ``parts`` (a folder of Parquet parts the tasks write)
    rrd : every run's path, as a Rerun recording
    """

    summary: str | None = None
    trajectories: str | None = None
    format: str | None = None
    rrd: str | None = None
    summary_format: str = "csv"

    @property
    def writing_runs(self) -> bool:
        return bool(self.trajectories or self.rrd)

    def wanted(self, prim: Primitive, name: str, columns: tuple[str, ...], names=None) -> Wanted:
        """What each task computes, returns or writes (``columns``: the summary's extra ones;
        ``names``: the trajectories' dimensions, default the primitive's)."""
        from dmpctl.io.parquet import primitive_metadata
        from dmpctl.io.trajcsv import trajectory_header

        summary_pq = self.summary is not None and self.summary_format in ("parquet", "parts")
        runs_pq = self.format in ("parquet", "parts")
        meta = primitive_metadata(name, prim, names) if summary_pq or runs_pq else {}
        tables = {}
        if summary_pq:
            tables["summary_table"] = TableSpec.of("summary", summary_header(prim, columns), meta)
        if runs_pq:
            header = ["run", *trajectory_header(prim.names if names is None else names)]
            tables["runs_table"] = TableSpec.of("runs", header, meta)
        return Wanted(
            summary=self.summary is not None and self.summary_format == "csv",
            csv=self.format == "csv",
            arrays=self.format == "h5" or bool(self.rrd),
            summary_dir=self.summary if self.summary_format == "parts" else None,
            runs_dir=self.trajectories if self.format == "parts" else None,
            **tables,
        )


def generalize(
    prim: Primitive,
    name: str,
    sweep: Sweep,
    outputs: Outputs,
    *,
    runner=None,
    part_size: int | None = None,
    progress: Callable[[int], None] | None = None,
    tally: Tally | None = None,
) -> int:
    """Run ``sweep`` and write ``outputs``; the number of runs that broke a limit.

    ``runner`` (default: in this process) runs parts of ``part_size`` runs
    (default: :func:`dmpctl.parallel.runners.runs_per_task`); ``tally`` is filled in
    with the first broken run's first broken limit and the job's largest tracking
    errors (:class:`Tally`). A folder output's parts are written by the tasks, its
    manifest here once every part is done.
    """
    from dmpctl.parallel.runners import SerialRunner, chunks, counting_progress

    runner = runner or SerialRunner()
    if part_size is None:
        part_size = _part_size(prim, sweep, outputs, runner.nthreads)
    elif part_size < 1:
        raise UsageError(f"part size must be at least 1, got {part_size}")
    bounds = chunks(sweep.n_runs, part_size)
    columns = summary_columns(prim, sweep) if outputs.summary is not None else ()
    wanted = replace(
        outputs.wanted(prim, name, columns, sweep.run_names(prim)),
        fast_csv=_fast_csv(prim, sweep, outputs),
    )
    mapping = prim.to_mapping()
    tasks = (
        (prim.kind, mapping, sweep.part(lo, hi), lo, wanted, k) for k, (lo, hi) in enumerate(bounds)
    )

    def describe(k: int) -> str:
        return f"runs {bounds[k][0]}-{bounds[k][1] - 1}"

    on_done = counting_progress(bounds, progress)
    parts = (
        p for _, p in runner.map(run_part, tasks, ordered=True, on_done=on_done, describe=describe)
    )
    return _write(prim, name, sweep, outputs, (columns, wanted), parts, tally or Tally())


def _samples_per_run(prim: Primitive, sweep: Sweep) -> int:
    """The samples of the longest run of ``sweep``."""
    step = prim.dt if sweep.dt is None else sweep.dt
    if sweep.durations is None:  # the kind's own timing (a rhythmic one's cycles too)
        longest = prim.movement_duration(RolloutRequest(options=sweep.options))
    else:
        longest = float(np.max(sweep.durations))
    return int(round(longest / step)) + 1


def _fast_csv(prim: Primitive, sweep: Sweep, outputs: Outputs) -> bool:
    """Whether the job's CSV is large enough for the fast formatters (decided once per job)."""
    from dmpctl.io.trajcsv import use_fast

    values = sweep.n_runs * (4 * len(prim.point_names) + 3)  # the summary's, about
    if outputs.format == "csv":
        values += sweep.n_runs * _samples_per_run(prim, sweep) * (1 + 3 * prim.n_dims)
    return use_fast(values)


def _part_size(prim: Primitive, sweep: Sweep, outputs: Outputs, nthreads: int) -> int:
    """Runs per task by default: bounded by the samples a task returns (or writes)."""
    from dmpctl.parallel.runners import PART_SAMPLES_PER_TASK, SAMPLES_PER_TASK, runs_per_task

    samples = _samples_per_run(prim, sweep)
    if outputs.format == "h5" or outputs.rrd:  # these keep every run until the end
        from dmpctl.core.caps import check_job

        check_job(sweep.n_runs, samples, prim.n_dims)
    # a task that writes its own part returns nothing big: only its memory bounds it
    own = outputs.format == "parts" and not outputs.rrd
    return runs_per_task(
        sweep.n_runs,
        nthreads,
        samples_per_run=samples,
        writing=outputs.writing_runs,
        samples_per_task=PART_SAMPLES_PER_TASK if own else SAMPLES_PER_TASK,
    )


def summary_columns(prim: Primitive, sweep: Sweep) -> tuple[str, ...]:
    """The kind's extra summary columns of ``sweep``'s parts, from its first run alone."""
    return tuple(summarize(prim, sweep.part(0, 1).built()).extra)


def _write(
    prim: Primitive, name: str, sweep: Sweep, outputs: Outputs, plan, parts, tally: Tally
) -> int:
    """Write the parts, in run order, to ``outputs``; the number of runs that broke a limit.

    ``plan``: the summary's extra columns and the tasks' :class:`Wanted`. The
    summary's header goes out before the first part is computed, and on stdout
    each part's rows as soon as it is done (``| head -1`` does not wait for the job).
    """
    from dmpctl.jobs.sinks import Sinks

    columns, wanted = plan
    broken = outside = 0
    with contextlib.ExitStack() as stack:
        sinks = Sinks.open(stack, prim, name, sweep, outputs, plan)
        for part in parts:
            if outputs.summary is not None and part.columns != columns:
                raise DmpctlError(f"runs {part.first_run}-: summary columns {part.columns}")
            sinks.add(part)
            tally.add(part, broken)
            broken += part.broken
            outside += part.outside
        sinks.finish(outputs, wanted, sweep)
    if outside:
        warnings.warn(
            f"{outside} of {sweep.n_runs} runs lie outside the range the primitive was "
            f"demonstrated for: extrapolated (summary column {OUTSIDE})",
            DmpctlWarning,
            stacklevel=2,
        )
    return broken
