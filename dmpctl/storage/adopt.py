"""Segments written by a job's tasks, adopted by the library in one transaction.

With a folder library and a cluster (``learn --each --library DIR/ --workers N``), each
task writes the entries it learned into a segment file of its own in the library
folder, and returns only its :class:`TaskSegment` (file name, count, name range); the
client never receives the records. At the end the client adopts every task segment in
ONE transaction (:meth:`FolderTransaction.adopt`): under the library's lock the names
are checked against the library, the files are renamed to the next segment numbers and
the manifest is replaced once. Until then the files are invisible to readers::

    FOLDER/
      .job-<job>.lock           held (flock) by the job's client while the job runs
      task-<job>-<k>.h5         a task's segment (same format as seg-*.h5), not yet listed

A job that fails deletes its lock, then its task files (a task still running when
the job fails finds the lock gone and deletes what it wrote); a client killed mid-job
leaves them, and the next writer deletes the files of every job whose lock nobody
holds (:func:`clean_dead_jobs`). So a failed job leaves no adopted segment and the library as
it was. Before adoption the task segments are merged on the workers into about one per
worker thread (:func:`merge_plan`), so that a job adds a few segments, not one per task.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import uuid
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from dmpctl.errors import LibraryError
from dmpctl.storage.jobfiles import TASK_FILE, clean_dead_jobs, delete_job_files
from dmpctl.storage.names import NAMESPACES

__all__ = [
    "TASK_FILE",
    "SegmentJob",
    "TaskSegment",
    "clean_dead_jobs",
    "merge_plan",
    "segment_job",
]


@dataclass(frozen=True)
class TaskSegment:
    """What a task returns for the segment it wrote: its file in the library folder, the
    number of entries and their range (``{namespace: [first, last] or None}``)."""

    file: str
    count: int
    span: dict


@dataclass(frozen=True)
class SegmentJob:
    """Where a job's tasks write their segments: the library folder (absolute) and the
    job's id. A plain value, sent to the workers."""

    folder: str
    job: str

    @property
    def lock(self) -> Path:
        """The job's lock file: deleted by the client when the job ends."""
        return Path(self.folder) / f".job-{self.job}.lock"

    def _commit(self, pending, name: str) -> None:
        """Rename ``pending`` to the task file ``name``, unless the job has ended meanwhile
        (failed: its client deleted its lock, then its files), in which case delete it."""
        if not self.lock.exists():
            pending.discard()
            raise LibraryError(f"{self.folder}: job {self.job} has ended")
        pending.commit()
        if not self.lock.exists():  # the client's clean-up may have listed the folder first
            with contextlib.suppress(FileNotFoundError):
                os.unlink(Path(self.folder) / name)
            raise LibraryError(f"{self.folder}: job {self.job} has ended")

    def file(self, k: int | str) -> str:
        return f"task-{self.job}-{k:06d}.h5" if isinstance(k, int) else f"task-{self.job}-{k}.h5"

    def write(self, k: int, plan) -> TaskSegment:
        """Write ``plan`` (``[(name, record, namespace, summary)]``,
        :func:`~dmpctl.storage.transaction.check_records`) as task segment ``k``: a temp
        file, fsync'ed, renamed (a rerun of the task replaces it with the same bytes)."""
        from dmpctl.storage import atomic, codec
        from dmpctl.storage.folder_tx import seal

        name = self.file(k)
        pending = atomic.new_temp(Path(self.folder) / name, shown=self.folder)
        try:
            f = codec.create_file(pending.path)
            try:
                index: dict = {ns: {} for ns in NAMESPACES}
                codec.write_entries(f, plan, index)
                span = seal(f, index, {ns: [] for ns in NAMESPACES})
            finally:
                f.close()
        except BaseException:
            pending.discard()
            raise
        self._commit(pending, name)
        return TaskSegment(name, len(plan), span)

    def merge(self, k: int, parts: Sequence[TaskSegment]) -> TaskSegment:
        """Merge task segments ``parts`` into the one task segment ``m<k>`` and delete them."""
        from dmpctl.storage import atomic
        from dmpctl.storage.folder_tx import merge_segments

        folder, name = Path(self.folder), self.file(f"m{k:06d}")
        pending = atomic.new_temp(folder / name, shown=self.folder)
        try:
            files = [p.file for p in parts]
            span = merge_segments(folder, files, pending.path, drop_removed=True, shown=folder)
        except BaseException:
            pending.discard()
            raise
        self._commit(pending, name)
        for p in parts:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(folder / p.file)
        return TaskSegment(name, sum(p.count for p in parts), span)

    def delete(self) -> None:
        """Delete every task file of this job (a failed job)."""
        delete_job_files(Path(self.folder), self.job)


def merge_plan(parts: Sequence[TaskSegment], nthreads: int) -> list[list[TaskSegment]]:
    """Groups of consecutive task segments to merge into one each: about one group per
    worker thread (so the merges run side by side), none when there are that few parts."""
    if len(parts) <= nthreads:
        return []
    n_groups = max(1, nthreads)
    size = -(-len(parts) // n_groups)
    return [list(parts[i : i + size]) for i in range(0, len(parts), size)]


@contextlib.contextmanager
def segment_job(
    folder: Path, shown: object, *, create_folder: bool, lock_timeout: float
) -> Iterator[SegmentJob]:
    """A job writing task segments into the folder library ``folder``: its lock is held
    until the block ends; an exception deletes the job's task files."""
    from dmpctl.storage.atomic import FileLock
    from dmpctl.storage.folder import MANIFEST
    from dmpctl.storage.folder_tx import make_folder

    make_folder(folder, shown, create_folder)
    job = uuid.uuid4().hex[:12]
    lock = Path(folder) / f".job-{job}.lock"
    library_lock = FileLock(Path(folder) / MANIFEST, lock_timeout, shown=shown)
    library_lock.acquire()  # a writer cleaning up never sees the job's lock unheld
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o644)
        fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError as exc:
        raise LibraryError(
            f"{shown}: cannot write in the library folder ({exc.strerror})"
        ) from None
    finally:
        library_lock.release()
    spec = SegmentJob(os.path.realpath(folder), job)
    try:
        yield spec
    except BaseException:
        # The lock first: a task finishing meanwhile then deletes what it writes.
        with contextlib.suppress(OSError):
            os.unlink(lock)
        spec.delete()
        raise
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)
