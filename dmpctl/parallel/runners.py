"""Where a job's tasks run: in this process, or on a Dask cluster.

:class:`SerialRunner` runs every task here, in order (the default, no Dask);
:class:`DaskRunner` sends them to a Dask cluster (``dask[distributed]``, the
``cluster`` extra, imported only then), a window at a time, as plain values only
(paths, options, primitive mappings, numpy arrays; never a class read from a
file). Jobs (:mod:`dmpctl.parallel.each`, :mod:`dmpctl.jobs.generalize`)
are written once and run on either.

Failures. A worker that dies while it runs a task (killed, out of memory) is
replaced by its nanny and the task runs again elsewhere
(``distributed.scheduler.allowed-failures``, 3 on the clusters started here); a
task that raises is retried ``TASK_RETRIES`` times. A task Dask gives up on
fails the job with one line, before anything is written.

On a cluster of your own, start the workers with one thread each
(``dask worker ADDRESS --nthreads 1 --nworkers N``) and, for full speed, without
the workers' profiler (``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False``),
as :data:`LOCAL_CLUSTER_CONFIG` does for the clusters started here.
"""

from __future__ import annotations

import contextlib
import logging
import math
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from dmpctl.core.defaults import FILES_PER_TASK, RUNS_PER_TASK  # noqa: F401  (public here)
from dmpctl.errors import DmpctlError, UsageError

#: What to install for ``workers``/``scheduler``.
INSTALL_HINT = "pip install 'dmpctl[cluster]'"
#: Largest number of trajectory samples (runs x steps) in one generalize task that
#: writes the trajectories (``-o``, ``--rrd``): bounds the memory of a result.
SAMPLES_PER_TASK = 1 << 16
#: The same for a task that writes its own part file (``-o DIR/``) and returns
#: only its manifest entry: bounds the task's memory and the part's size.
PART_SAMPLES_PER_TASK = 1 << 20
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
            raise UsageError(f"workers must be at least 1, got {self.workers}")

    @property
    def distributed(self) -> bool:
        """Whether the job runs on Dask."""
        return self.scheduler is not None or self.workers > 1

    @property
    def option(self) -> str:
        """The parameter that asked for Dask (for messages)."""
        return "scheduler" if self.scheduler is not None else "workers"


def import_distributed(option: str = "workers"):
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
    from dmpctl.version import __version__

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
        raise DmpctlError(f"scheduler {address}: cannot reach the Dask scheduler ({why})") from None
    try:
        client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
    except (OSError, TimeoutError):
        client.close()
        raise DmpctlError(
            f"scheduler {address}: no Dask worker joined within {WORKER_TIMEOUT:g} s"
        ) from None
    return client


def _check_workers(client, where: str) -> None:
    from dmpctl.version import __version__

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


def chunks(n: int, size: int) -> list[tuple[int, int]]:
    return [(lo, min(n, lo + size)) for lo in range(0, n, size)]


def _per_task(n: int, nthreads: int, largest: int) -> int:
    """Units per task: at most ``largest``, and at least TASKS_PER_THREAD tasks per thread."""
    return max(1, min(largest, math.ceil(n / (TASKS_PER_THREAD * nthreads))))


def runs_per_task(
    n_runs: int,
    nthreads: int,
    *,
    samples_per_run: int = 1,
    writing: bool = False,
    samples_per_task: int = SAMPLES_PER_TASK,
) -> int:
    """The default ``--chunk-size`` of ``generalize``: runs per task.

    At most RUNS_PER_TASK (summary only) or ``samples_per_task`` / samples per run
    (when the trajectories are written), and small enough for
    TASKS_PER_THREAD tasks per worker thread.
    """
    largest = RUNS_PER_TASK
    if writing:
        largest = min(largest, max(1, samples_per_task // max(1, samples_per_run)))
    return _per_task(n_runs, nthreads, largest)


def counting_progress(
    bounds: Sequence[tuple[int, int]], progress: Callable[[int], None] | None
) -> Callable[[int], None]:
    """An ``on_done`` for :meth:`Runner.map` over tasks of ``bounds`` (units ``lo ... hi - 1``):
    reports the units done so far to ``progress``."""
    done = 0

    def on_done(k: int) -> None:
        nonlocal done
        done += bounds[k][1] - bounds[k][0]
        if progress is not None:
            progress(done)

    return on_done
