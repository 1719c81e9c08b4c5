"""Scale-out on Dask: ``learn --each`` and ``generalize`` across cores and machines.

The client (the ``dmpctl`` process) cuts a job into units of work — files for
``learn --each``, chunks of consecutive runs for ``generalize`` — and sends them
to Dask workers as plain values only (paths, :class:`~dmpctl.learning.LearnOptions`,
primitive mappings, numpy arrays; never a class read from a file). Workers
return library records and formatted output; the client writes everything
itself, in run order: the library once, atomically, under its usual lock
(:meth:`dmpctl.storage.Library.put_many`), and each output file through a
temporary file that replaces it only when the whole job has succeeded.
Workers never write the library or an output.

Results are bit for bit those of the serial run: a file is learned by the same
:func:`dmpctl.learning.learn_file` in either case, and a run's numbers do not
depend on which other runs share its batch (:mod:`dmpctl.core.discrete.rollout`), so
cutting the runs into chunks changes nothing. This holds on workers with the
same dmpctl, numpy and BLAS as the client; the runner refuses workers whose
dmpctl version differs.

Failures. A file that cannot be read or learned fails the job with its own
one-line error (:class:`~dmpctl.errors.DmpctlError`), unless ``keep_going``,
which learns the rest and reports the failures. A worker that dies while it
runs a task (killed, out of memory) is replaced by its nanny and the task runs
again elsewhere (``distributed.scheduler.allowed-failures``, 3 on the clusters
started here); a task that raises is retried ``TASK_RETRIES`` times. A task
Dask gives up on fails the job with one line, before anything is written.

Dask (``dask[distributed]``, the ``cluster`` extra) is imported only when a job
runs on it: :class:`SerialRunner` runs the same tasks in this process.

On a cluster of your own, start the workers with one thread each
(``dask worker ADDRESS --nthreads 1 --nworkers N``) and, for full speed, without
the workers' profiler (``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False``),
as :data:`LOCAL_CLUSTER_CONFIG` does for the clusters started here.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import uuid
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from dmpctl.errors import DmpctlError, UsageError

#: What to install for ``--workers``/``--scheduler``.
INSTALL_HINT = "pip install 'dmpctl[cluster]'"
#: Largest number of files in one learn task (bench/results.md, "Scale-out").
FILES_PER_TASK = 16
#: Largest number of runs in one generalize task, summary only (bench/results.md).
RUNS_PER_TASK = 16384
#: Largest number of trajectory samples (runs x steps) in one generalize task that
#: writes the trajectories (``-o``, ``--rrd``): bounds the memory of a result.
SAMPLES_PER_TASK = 1 << 16
#: Tasks per worker thread at least, so that the load balances at the end of a job.
TASKS_PER_THREAD = 4
#: Reruns of a task that raised an unexpected exception (not a data error).
TASK_RETRIES = 2
#: Worker deaths a task survives on a cluster started by dmpctl.
ALLOWED_FAILURES = 3
#: Seconds to wait for a first worker on an existing cluster.
WORKER_TIMEOUT = 30.0
#: Seconds to wait for the scheduler of an existing cluster to answer.
CONNECT_TIMEOUT = 10.0


# -- where a job runs ---------------------------------------------------------------------


@dataclass(frozen=True)
class ClusterSpec:
    """Where to run: ``workers`` local processes, or the cluster at ``scheduler``.

    ``workers=1`` and no scheduler runs in this process, without Dask.
    """

    workers: int = 1
    scheduler: str | None = None

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise UsageError(f"--workers must be at least 1, got {self.workers}")

    @property
    def distributed(self) -> bool:
        """Whether the job runs on Dask."""
        return self.scheduler is not None or self.workers > 1

    @property
    def option(self) -> str:
        """The command-line option that asked for Dask (for messages)."""
        return "--scheduler" if self.scheduler is not None else "--workers"


def import_distributed(option: str = "--workers"):
    """The ``distributed`` module, or UsageError saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise UsageError(f"{option} needs Dask: {INSTALL_HINT}") from None
    return distributed


class Runner:
    """Runs tasks ``fn(*args)`` and yields ``(index, result)`` pairs.

    Subclasses: :class:`SerialRunner` (in this process) and :class:`DaskRunner`.
    """

    #: Threads that run tasks at once.
    nthreads: int = 1
    #: Whether tasks run outside this process.
    distributed: bool = False

    def map(
        self,
        fn: Callable[..., Any],
        args: Iterable[tuple],
        *,
        ordered: bool = False,
        on_done: Callable[[int], None] | None = None,
        describe: Callable[[int], str] | None = None,
    ) -> Iterator[tuple[int, Any]]:
        """Run ``fn(*a)`` for each ``a`` in ``args``.

        Parameters
        ----------
        fn : callable
            A module-level function (it is sent to the workers by reference).
        args : iterable of tuple
            Consumed lazily: only a window of tasks is in flight at a time.
        ordered : bool
            Yield in the order of ``args`` (else as tasks finish).
        on_done : callable(index), optional
            Called as each task finishes, in any order (progress).
        describe : callable(index) -> str, optional
            Names task ``index`` in errors.

        Yields
        ------
        (int, object)
            The task's index in ``args`` and what ``fn`` returned.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers (a no-op for :class:`SerialRunner`)."""


class SerialRunner(Runner):
    """Runs every task in this process, in order (the default: no Dask)."""

    def map(self, fn, args, *, ordered=False, on_done=None, describe=None):
        for i, a in enumerate(args):
            result = fn(*a)
            if on_done is not None:
                on_done(i)
            yield i, result


class DaskRunner(Runner):
    """Runs tasks on a Dask cluster through ``client``, a window of them at a time.

    Use :func:`open_runner`; ``cluster`` (a LocalCluster started for the job)
    is closed with the runner.
    """

    distributed = True

    def __init__(self, client, cluster=None, where: str = "") -> None:
        self.client = client
        self.cluster = cluster
        self.where = where
        self.nthreads = max(1, sum(client.nthreads().values()))

    def map(self, fn, args, *, ordered=False, on_done=None, describe=None):
        from asyncio import CancelledError

        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        describe = describe or (lambda i: f"task {i + 1}")
        # In flight at most `window` tasks (running, queued, or finished and
        # waiting for an earlier one when ordered), submitted in batches.
        window = max(8, TASKS_PER_THREAD * self.nthreads)
        job = uuid.uuid4().hex[:12]
        name = getattr(fn, "__name__", "task").strip("_")
        todo = enumerate(args)
        index: dict[str, int] = {}
        live: dict[str, Any] = {}  # key -> future, to cancel on the way out
        finished = as_completed(loop=self.client.loop, with_results=True, raise_errors=False)
        ready: dict[int, Any] = {}
        next_out = 0
        open_tasks = 0  # submitted and not yet yielded
        exhausted = False

        def fill() -> None:
            nonlocal open_tasks, exhausted
            if exhausted or open_tasks > window // 2:
                return
            batch = []
            while open_tasks + len(batch) < window:
                item = next(todo, None)
                if item is None:
                    exhausted = True
                    break
                batch.append(item)
            if not batch:
                return
            futures = self.client.map(
                fn,
                *zip(*(a for _, a in batch), strict=True),
                key=[f"dmpctl-{name}-{job}-{i}" for i, _ in batch],
                pure=False,
                retries=TASK_RETRIES,
            )
            for (i, _), fut in zip(batch, futures, strict=True):
                index[fut.key] = i
                live[fut.key] = fut
            finished.update(futures)
            open_tasks += len(batch)

        try:
            fill()
            for fut, result in finished:
                i = index.pop(fut.key)
                live.pop(fut.key)
                if fut.status == "error":
                    _, exc, tb = result  # what Future._result(raiseit=False) gives
                    if isinstance(exc, KilledWorker):
                        raise DmpctlError(
                            f"{describe(i)}: every Dask worker that ran it died "
                            "(the cluster gave up on it); nothing was written"
                        )
                    raise exc.with_traceback(tb)  # a bug: the task's own traceback
                if fut.status != "finished" or isinstance(result, CancelledError):
                    raise DmpctlError(
                        f"{describe(i)}: the Dask cluster{self.where} dropped the task "
                        f"({result}); nothing was written"
                    )
                del fut
                if on_done is not None:
                    on_done(i)
                if ordered:
                    ready[i] = result
                    while next_out in ready:
                        open_tasks -= 1
                        yield next_out, ready.pop(next_out)
                        next_out += 1
                else:
                    open_tasks -= 1
                    yield i, result
                fill()
        finally:
            if live:
                with contextlib.suppress(Exception):
                    self.client.cancel(list(live.values()))

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


def _dmpctl_version() -> str:
    from dmpctl import __version__

    return __version__


#: Dask settings of the clusters dmpctl starts. Without the worker's statistical
#: profiler and glibc's aggressive memory trimming (``MALLOC_TRIM_THRESHOLD_``),
#: a worker learns as fast as the serial command (they cost ~15% here); BLAS
#: and OpenMP keep one thread per worker.
LOCAL_CLUSTER_CONFIG = {
    "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ": {
        "OMP_NUM_THREADS": 1,
        "MKL_NUM_THREADS": 1,
        "OPENBLAS_NUM_THREADS": 1,
    },
}


def _start_local(distributed, n_workers: int):
    import dask

    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        cluster = distributed.LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            # Dask logs what it retries and what it gives up on; the command
            # reports the outcome in one line.
            silence_logs=logging.CRITICAL,
        )
    try:
        client = distributed.Client(cluster, set_as_default=False)
    except BaseException:
        cluster.close()
        raise
    return client, cluster


def _connect(distributed, address: str):
    try:
        client = distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError) as e:
        why = " ".join(str(e).split())
        raise DmpctlError(
            f"--scheduler {address}: cannot reach the Dask scheduler ({why})"
        ) from None
    try:
        client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
    except (OSError, TimeoutError):
        client.close()
        raise DmpctlError(
            f"--scheduler {address}: no Dask worker joined within {WORKER_TIMEOUT:g} s"
        ) from None
    return client


def _check_workers(client, where: str) -> None:
    from dmpctl import __version__

    try:
        versions = client.run(_dmpctl_version)
    except Exception as e:  # the workers cannot even import dmpctl
        raise DmpctlError(
            f"the Dask workers{where} cannot run dmpctl ({type(e).__name__}: {e}): "
            "install the same dmpctl on every worker"
        ) from None
    other = {w: v for w, v in versions.items() if v != __version__}
    if other:
        w, v = sorted(other.items())[0]
        raise DmpctlError(
            f"Dask worker {w} runs dmpctl {v}, this command {__version__}: "
            "install the same dmpctl on every worker"
        )


@contextlib.contextmanager
def open_runner(spec: ClusterSpec) -> Iterator[Runner]:
    """A runner for ``spec``: in this process, a LocalCluster, or an existing cluster.

    A LocalCluster has ``spec.workers`` processes of one thread each (BLAS
    threads 1) and is closed on exit; an existing cluster is only disconnected
    from. Raises UsageError when Dask is missing, DmpctlError when the cluster
    cannot be reached or its workers run another dmpctl.

    The local workers are started with multiprocessing's ``spawn``: a script
    that opens a local cluster needs the usual ``if __name__ == "__main__":``
    guard.
    """
    if not spec.distributed:
        yield SerialRunner()
        return
    distributed = import_distributed(spec.option)
    if spec.scheduler is not None:
        client, cluster = _connect(distributed, spec.scheduler), None
        where = f" at {spec.scheduler}"
    else:
        client, cluster = _start_local(distributed, spec.workers)
        where = ""
    runner = DaskRunner(client, cluster, where)
    try:
        _check_workers(client, where)
        yield runner
    finally:
        runner.close()


def _with_warnings(fn: Callable[..., Any], *args) -> tuple[Any, list[tuple[str, type]]]:
    """``fn(*args)`` and the warnings it raised (message, category), to re-raise on the client.

    ``warnings.catch_warnings`` is process-wide: on workers with several threads
    a warning may be reported with another task's file (dmpctl's own clusters
    have one thread per worker).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = fn(*args)
    return result, [(str(w.message), w.category) for w in caught]


def _rewarn(caught: Sequence[tuple[str, type]]) -> None:
    for message, category in caught:
        warnings.warn(message, category, stacklevel=2)


def _chunks(n: int, size: int) -> list[tuple[int, int]]:
    return [(lo, min(n, lo + size)) for lo in range(0, n, size)]


def _per_task(n: int, nthreads: int, largest: int) -> int:
    """Units per task: at most ``largest``, and at least TASKS_PER_THREAD tasks per thread."""
    return max(1, min(largest, math.ceil(n / (TASKS_PER_THREAD * nthreads))))


# -- learn --each ---------------------------------------------------------------------------


@dataclass(frozen=True)
class FileOutcome:
    """What learning one file gave: a record and its report, or the error."""

    index: int
    path: str
    name: str
    record: Any = None
    report: dict | None = None
    listing: dict | None = None
    error: DmpctlError | None = None
    warnings: list[tuple[str, type]] = field(default_factory=list)


@dataclass(frozen=True)
class EachResult:
    """The outcome of :func:`learn_each`, in file order.

    ``records`` maps name -> :class:`~dmpctl.storage.Record`, ``index`` name ->
    listing fields for the records that need them (``Library.put_many``),
    ``reports`` lists the learned primitives (as ``learn --json`` reports
    them) and ``failures`` the files that failed (with ``keep_going``).
    """

    records: dict[str, Any]
    index: dict[str, dict]
    reports: list[dict]
    failures: list[FileOutcome]


def _local_path(path: str, cwd: str) -> str:
    # Workers started in another folder read a relative path against the client's folder.
    if os.path.isabs(path) or os.getcwd() == cwd:
        return path
    return os.path.join(cwd, path)


def _learn_one(index: int, path: str, name: str, opts, tags, created, cwd) -> FileOutcome:
    from dmpctl.learning import learn_file

    try:
        item, caught = _with_warnings(
            learn_file, _local_path(path, cwd), name, opts, tuple(tags), created
        )
    except DmpctlError as e:
        return FileOutcome(index, path, name, error=e)
    return FileOutcome(index, path, name, item.record, item.report, item.index, warnings=caught)


def _learn_files(items: Sequence[tuple[int, str, str]], opts, tags, created, cwd):
    """A learn task: one :class:`FileOutcome` per ``(index, path, name)``."""
    return [_learn_one(i, p, n, opts, tags, created, cwd) for i, p, n in items]


def learn_each(
    paths: Sequence[str],
    names: Sequence[str],
    opts,
    *,
    tags: Sequence[str] = (),
    created: str = "",
    runner: Runner | None = None,
    chunk_size: int | None = None,
    keep_going: bool = False,
    progress: Callable[[int], None] | None = None,
) -> EachResult:
    """Learn one primitive per file (``learn --each``), on ``runner``.

    Parameters
    ----------
    paths, names : sequence of str
        The files and the names of their primitives.
    opts : LearnOptions
    tags, created
        Stored with every primitive.
    runner : Runner, optional
        Default: :class:`SerialRunner`.
    chunk_size : int, optional
        Files per task on a Dask runner [default: enough for TASKS_PER_THREAD
        tasks per worker thread, at most FILES_PER_TASK]. One file per task
        in this process.
    keep_going : bool
        Learn the other files when one fails and list the failures; else the
        first failure is raised (and nothing is returned).
    progress : callable(n_files_done), optional

    Returns
    -------
    EachResult

    Raises
    ------
    DmpctlError
        The first file that failed (without ``keep_going``), or a task the
        cluster gave up on.
    """
    runner = runner or SerialRunner()
    n = len(paths)
    if chunk_size is not None and chunk_size < 1:
        raise UsageError(f"--chunk-size must be at least 1, got {chunk_size}")
    size = 1
    if runner.distributed:
        size = chunk_size or _per_task(n, runner.nthreads, FILES_PER_TASK)
    bounds = _chunks(n, size)
    cwd = os.getcwd()
    tags = tuple(tags)
    tasks = (
        ([(i, paths[i], names[i]) for i in range(lo, hi)], opts, tags, created, cwd)
        for lo, hi in bounds
    )
    done = 0

    def on_done(k: int) -> None:
        nonlocal done
        done += bounds[k][1] - bounds[k][0]
        if progress is not None:
            progress(done)

    def describe(k: int) -> str:
        lo, hi = bounds[k]
        return paths[lo] if hi - lo == 1 else f"{paths[lo]} (and {hi - lo - 1} more files)"

    outcomes: list[FileOutcome | None] = [None] * n
    for _, chunk in runner.map(_learn_files, tasks, on_done=on_done, describe=describe):
        for o in chunk:
            _rewarn(o.warnings)
            if o.error is not None and not keep_going:
                raise o.error
            outcomes[o.index] = o
    records, index, reports, failures = {}, {}, [], []
    for o in outcomes:
        assert o is not None
        if o.error is None:
            records[o.name] = o.record
            if o.listing is not None:
                index[o.name] = o.listing
            reports.append(o.report)
        else:
            failures.append(o)
    return EachResult(records, index, reports, failures)


def failure_line(o: FileOutcome) -> str:
    """One line for a file that failed: its error (which names the file)."""
    msg = str(o.error)
    return msg if o.path in msg else f"{o.path}: {msg}"


# -- generalize -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Wanted:
    """What a generalize task returns besides the counts."""

    summary: bool = False
    csv: bool = False
    arrays: bool = False


@dataclass
class ChunkResult:
    """What one generalize task returns for its runs ``first_run ...``."""

    n_runs: int
    broken: int
    summary: str | None = None
    csv: str | None = None
    # (first run, t, x, v, a) per batch of runs at one duration
    batches: list[tuple] | None = None
    start: Any = None
    goal: Any = None
    duration: Any = None


def _primitive(kind: str, mapping):
    from dmpctl.catalog import primitive_from_record
    from dmpctl.storage import Record

    return primitive_from_record(Record(kind=kind, data=mapping, meta={}), where="primitive")


def _generalize_chunk(
    kind: str,
    mapping,
    first_run: int,
    starts,
    goals,
    durations,
    dt,
    limits,
    fit_limits: bool,
    chunk: int,
    wanted: Wanted,
) -> ChunkResult:
    """A generalize task: runs ``first_run ... first_run + len(goals) - 1``."""
    from dmpctl.core.batch import summarize_batch

    prim = _primitive(kind, mapping)
    s = summarize_batch(
        prim,
        starts=starts,
        goals=goals,
        durations=durations,
        dt=dt,
        limits=limits,
        fit_limits=fit_limits,
        chunk=chunk,
    )
    out = ChunkResult(s.n_runs, int((~s.within_limits).sum()))
    if wanted.summary:
        from dmpctl.io.trajcsv import summary_rows

        out.summary = summary_rows(s, first_run)
    if wanted.csv or wanted.arrays:
        _trajectories(prim, s, dt, chunk, first_run, wanted, out)
    return out


def _trajectories(prim, s, dt, chunk, first_run, wanted: Wanted, out: ChunkResult) -> None:
    """The runs of ``s`` as long CSV text and/or arrays, batched as ``write_runs`` does."""
    import io

    from dmpctl.core.discrete.rollout import rollout_batch
    from dmpctl.io.trajcsv import trajectory_columns, write_rows

    text = io.StringIO() if wanted.csv else None
    batches = [] if wanted.arrays else None
    R = s.n_runs
    lo = 0
    while lo < R:
        # Consecutive runs with the same duration share one batch.
        hi = lo + 1
        while hi < R and hi - lo < chunk and s.duration[hi] == s.duration[lo]:
            hi += 1
        b = rollout_batch(
            prim, x0=s.start[lo:hi], goals=s.goal[lo:hi], duration=float(s.duration[lo]), dt=dt
        )
        if text is not None:
            for k in range(hi - lo):
                rows = trajectory_columns(b.t, b.x[k], b.v[k], b.a[k])
                write_rows(text, rows, prefix=[str(first_run + lo + k)] * rows.shape[0])
        if batches is not None:
            batches.append((first_run + lo, b.t, b.x, b.v, b.a))
        lo = hi
    if text is not None:
        out.csv = text.getvalue()
    if batches is not None:
        out.batches = batches
        out.start, out.goal, out.duration = s.start, s.goal, s.duration


def runs_per_task(
    n_runs: int, nthreads: int, *, samples_per_run: int = 1, writing: bool = False
) -> int:
    """The default ``--chunk-size`` of ``generalize``: runs per task.

    At most RUNS_PER_TASK (summary only) or SAMPLES_PER_TASK / samples per run
    (when the trajectories are written), and small enough for
    TASKS_PER_THREAD tasks per worker thread.
    """
    largest = RUNS_PER_TASK
    if writing:
        largest = min(largest, max(1, SAMPLES_PER_TASK // max(1, samples_per_run)))
    return _per_task(n_runs, nthreads, largest)


def generalize_job(
    runner: Runner,
    prim,
    name: str,
    *,
    starts,
    goals,
    durations,
    dt: float | None,
    limits,
    fit_limits: bool,
    chunk: int,
    chunk_size: int | None = None,
    summary_path: str | None = None,
    summary_header: str = "",
    output: str | None = None,
    kind: str | None = None,
    rrd: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> int:
    """Run and write ``dmpctl generalize`` on ``runner``; the number of runs that broke a limit.

    Parameters
    ----------
    runner : Runner
    prim : DMP
        Sent to the workers as its ``to_mapping()``.
    name : str
        The primitive's name (HDF5 output).
    starts, goals : array (n_runs, n_dims)
    durations : array (n_runs,)
    dt, limits, fit_limits, chunk
        As for :func:`dmpctl.core.batch.summarize_batch` (``chunk``: runs
        computed at once inside a task).
    chunk_size : int, optional
        Runs per task [default: :func:`runs_per_task`].
    summary_path : str, optional
        The per-run summary CSV (``-``: stdout, written at the end).
    summary_header : str
        Its header line (without the newline).
    output, kind : str, optional
        ``-o`` and its kind (``csv`` or ``h5``).
    rrd : str, optional
        Rerun file of every run's path.
    progress : callable(n_runs_done), optional

    Every output is assembled in run order and is byte for byte what the
    serial command writes; files appear only when the whole job succeeded.
    """
    import numpy as np

    from dmpctl.io.writers import atomic_output

    R = int(goals.shape[0])
    if chunk_size is not None and chunk_size < 1:
        raise UsageError(f"--chunk-size must be at least 1, got {chunk_size}")
    writing = bool(output or rrd)
    if chunk_size is None:
        step = prim.dt if dt is None else dt
        samples = int(round(float(np.max(durations)) / step)) + 1
        chunk_size = runs_per_task(R, runner.nthreads, samples_per_run=samples, writing=writing)
    bounds = _chunks(R, chunk_size)
    wanted = Wanted(
        summary=summary_path is not None, csv=kind == "csv", arrays=kind == "h5" or bool(rrd)
    )
    mapping = prim.to_mapping()
    starts, goals = np.ascontiguousarray(starts), np.ascontiguousarray(goals)
    durations = np.asarray(durations, dtype=float)
    # One start for every run (the usual case) is sent once per task, not once per run;
    # summarize_batch broadcasts it, with the same bits.
    one_start = bool((starts == starts[0]).all())
    tasks = (
        (
            prim.kind,
            mapping,
            lo,
            starts[:1] if one_start else starts[lo:hi],
            goals[lo:hi],
            durations[lo:hi],
            dt,
            limits,
            fit_limits,
            chunk,
            wanted,
        )
        for lo, hi in bounds
    )
    done = 0

    def on_done(k: int) -> None:
        nonlocal done
        done += bounds[k][1] - bounds[k][0]
        if progress is not None:
            progress(done)

    def describe(k: int) -> str:
        lo, hi = bounds[k]
        return f"runs {lo}-{hi - 1}"

    broken = 0
    with contextlib.ExitStack() as stack:
        summary_fh = summary_buf = csv_fh = h5 = None
        paths: list | None = [] if rrd else None
        if summary_path == "-":
            summary_buf = [summary_header + "\n"]
        elif summary_path is not None:
            summary_fh = stack.enter_context(atomic_output(summary_path))
            summary_fh.write(summary_header + "\n")
        if kind == "csv":
            from dmpctl.io.trajcsv import trajectory_header

            csv_fh = stack.enter_context(atomic_output(output))
            csv_fh.write(",".join(["run"] + trajectory_header(prim.names)) + "\n")
        elif kind == "h5":
            from dmpctl.io.batch_h5 import BatchH5Writer

            h5 = BatchH5Writer(output, R, prim.names, name)
        for _, res in runner.map(
            _generalize_chunk, tasks, ordered=True, on_done=on_done, describe=describe
        ):
            broken += res.broken
            if summary_fh is not None:
                summary_fh.write(res.summary)
            elif summary_buf is not None:
                summary_buf.append(res.summary)
            if csv_fh is not None:
                csv_fh.write(res.csv)
            if res.batches is not None:
                _add_runs(res, prim, h5, paths)
        if h5 is not None:
            h5.close()
        if rrd:
            from dmpctl.viz.rerun_log import write_rrd

            write_rrd(rrd, paths)
    if summary_buf is not None:
        with atomic_output("-") as fh:
            fh.write("".join(summary_buf))
    return broken


def _add_runs(res: ChunkResult, prim, h5, paths) -> None:
    from dmpctl.core.trajectory import Trajectory

    first = res.batches[0][0]
    for run0, t, x, v, a in res.batches:
        for k in range(x.shape[0]):
            run = run0 + k
            j = run - first
            if h5 is not None:
                h5.add(
                    run,
                    t,
                    x[k],
                    v[k],
                    a[k],
                    res.start[j],
                    res.goal[j],
                    float(res.duration[j]),
                )
            if paths is not None:
                paths.append(Trajectory(t, x[k], v[k], a[k], prim.names))
