"""``learn --each`` on a runner: one primitive per file, the library written once.

A file is learned by the same :func:`dmpctl.learning.learn_file` wherever it
runs, so the records are bit for bit those of the serial run. Workers return
records and the caller writes the library, or, given a
:class:`~dmpctl.storage.adopt.SegmentJob` (a folder library), each task writes its
records into a task segment and returns only that segment's name, count and range;
the segments are merged on the workers and the caller adopts them in one transaction.
A file that cannot be read or learned fails the job with its own one-line error,
unless ``keep_going``, which learns the rest and reports the failures.
"""

from __future__ import annotations

import functools
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from dmpctl.errors import DmpctlError, UsageError
from dmpctl.parallel.runners import (
    FILES_PER_TASK,
    Runner,
    SerialRunner,
    _per_task,
    chunks,
    counting_progress,
)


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
    them) and ``failures`` the files that failed (with ``keep_going``). With a
    :class:`~dmpctl.storage.adopt.SegmentJob`, ``records`` and ``index`` are empty and
    ``segments`` lists the task segments holding them (for ``FolderTransaction.adopt``).
    """

    records: dict[str, Any]
    index: dict[str, dict]
    reports: list[dict]
    failures: list[FileOutcome]
    segments: list = field(default_factory=list)


def _local_path(path: str, cwd: str) -> str:
    # Workers started in another folder read a relative path against the client's folder.
    if os.path.isabs(path) or os.getcwd() == cwd:
        return path
    return os.path.join(cwd, path)


@functools.cache
def _robot_model(spec: str):
    from dmpctl.robot.model import load_robot

    return load_robot(spec)


def _learn_one(index: int, path: str, name: str, opts, tags, created, cwd, robot) -> FileOutcome:
    from dmpctl.learning import learn_file

    try:
        item, caught = _with_warnings(
            learn_file, _local_path(path, cwd), name, opts, tuple(tags), created
        )
        record = item.record
        if robot is not None:
            from dmpctl.robot.store import with_robot

            record = with_robot(record, _robot_model(robot), name)
    except DmpctlError as e:
        return FileOutcome(index, path, name, error=e)
    return FileOutcome(index, path, name, record, item.report, item.index, warnings=caught)


def _learn_files(items: Sequence[tuple[int, str, str]], opts, tags, created, cwd, robot, job):
    """A learn task: one :class:`FileOutcome` per ``(index, path, name)``, and the task
    segment holding the records when ``job`` (a SegmentJob) is given (else None)."""
    outcomes = [_learn_one(i, p, n, opts, tags, created, cwd, robot) for i, p, n in items]
    if job is None:
        return outcomes, None
    from dmpctl.storage.transaction import check_records

    good = [o for o in outcomes if o.error is None]
    index = {o.name: o.listing for o in good if o.listing is not None}
    plan = check_records({o.name: o.record for o in good}, index)
    part = job.write(items[0][0], plan) if plan else None
    stripped = [
        FileOutcome(o.index, o.path, o.name, None, o.report, None, o.error, o.warnings)
        for o in outcomes
    ]
    return stripped, part


def _merge_parts(job, k: int, parts) -> Any:
    """A merge task: task segments ``parts`` as one (:meth:`SegmentJob.merge`)."""
    return job.merge(k, parts)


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
    robot: str | None = None,
    job=None,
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
    robot : str, optional
        A robot (URDF path or name, ``load_robot``) stored with every primitive.
    job : SegmentJob, optional
        Write the records into task segments of this job (a folder library) rather
        than returning them; ``EachResult.segments`` lists them, merged on the runner
        into about one per worker thread.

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
        raise UsageError(f"chunk_size must be at least 1, got {chunk_size}")
    size = 1
    if runner.distributed:
        size = chunk_size or _per_task(n, runner.nthreads, FILES_PER_TASK)
    bounds = chunks(n, size)
    cwd = os.getcwd()
    tags = tuple(tags)
    tasks = (
        ([(i, paths[i], names[i]) for i in range(lo, hi)], opts, tags, created, cwd, robot, job)
        for lo, hi in bounds
    )
    on_done = counting_progress(bounds, progress)

    def describe(k: int) -> str:
        lo, hi = bounds[k]
        return paths[lo] if hi - lo == 1 else f"{paths[lo]} (and {hi - lo - 1} more files)"

    outcomes: list[FileOutcome | None] = [None] * n
    parts = {}
    for k, (chunk, part) in runner.map(_learn_files, tasks, on_done=on_done, describe=describe):
        for o in chunk:
            _rewarn(o.warnings)
            if o.error is not None and not keep_going:
                raise o.error
            outcomes[o.index] = o
        if part is not None:
            parts[k] = part
    segments = _merged(runner, job, [parts[k] for k in sorted(parts)])
    records, index, reports, failures = {}, {}, [], []
    for o in outcomes:
        assert o is not None
        if o.error is None:
            if o.record is not None:  # else in a task segment
                records[o.name] = o.record
            if o.listing is not None:
                index[o.name] = o.listing
            reports.append(o.report)
        else:
            failures.append(o)
    return EachResult(records, index, reports, failures, segments)


def _merged(runner: Runner, job, parts: list) -> list:
    """The task segments ``parts`` merged on ``runner`` (about one per worker thread)."""
    from dmpctl.storage.adopt import merge_plan

    groups = merge_plan(parts, runner.nthreads) if runner.distributed else []
    if not groups:
        return parts
    tasks = ((job, k, group) for k, group in enumerate(groups))
    merged = dict(
        runner.map(_merge_parts, tasks, describe=lambda k: f"merging task segments {k + 1}")
    )
    return [merged[k] for k in range(len(groups))]


def failure_line(o: FileOutcome) -> str:
    """One line for a file that failed: its error (which names the file)."""
    msg = str(o.error)
    return msg if o.path in msg else f"{o.path}: {msg}"
