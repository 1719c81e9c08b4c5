"""``learn --each`` on a runner: one primitive per file, the library written once, here.

A file is learned by the same :func:`dmpctl.learning.learn_file` wherever it
runs, so the records are bit for bit those of the serial run. Workers return
records; only the caller writes the library. A file that cannot be read or
learned fails the job with its own one-line error, unless ``keep_going``, which
learns the rest and reports the failures.
"""

from __future__ import annotations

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
        raise UsageError(f"chunk_size must be at least 1, got {chunk_size}")
    size = 1
    if runner.distributed:
        size = chunk_size or _per_task(n, runner.nthreads, FILES_PER_TASK)
    bounds = chunks(n, size)
    cwd = os.getcwd()
    tags = tuple(tags)
    tasks = (
        ([(i, paths[i], names[i]) for i in range(lo, hi)], opts, tags, created, cwd)
        for lo, hi in bounds
    )
    on_done = counting_progress(bounds, progress)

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
