"""The files of jobs writing task segments into a folder library (:mod:`dmpctl.storage.adopt`),
and the clean-up of those whose client is gone. Standard library only: every folder
writer imports it."""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
from pathlib import Path

#: A task segment's file name: ``task-<job>-<k>.h5`` (``k``: the task's number).
TASK_FILE = re.compile(r"task-(?P<job>[0-9a-f]{12})-(?P<k>m?\d{6})\.h5")
#: The lock file a job's client holds while the job runs.
JOB_LOCK = re.compile(r"\.job-(?P<job>[0-9a-f]{12})\.lock")


def delete_job_files(folder: Path, job: str) -> None:
    """Delete the task files of ``job`` in ``folder``, and their temp files (a task still
    writing one then fails to commit it); errors ignored: cleaning is a courtesy."""
    temp = f".task-{job}-"
    with contextlib.suppress(OSError):
        for entry in os.listdir(folder):
            match = TASK_FILE.fullmatch(entry)
            if (match is not None and match.group("job") == job) or entry.startswith(temp):
                with contextlib.suppress(OSError):
                    os.unlink(folder / entry)


def _held(path: Path) -> bool:
    """Whether another process holds the flock of the job lock ``path``."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)  # releases the flock if it was taken
    return False


def clean_dead_jobs(folder: Path) -> None:
    """Delete the task files (and lock files) of jobs whose client is gone: their lock is
    missing or nobody holds it. Call it under the library's lock (adoption takes it too)."""
    try:
        entries = os.listdir(folder)
    except OSError:
        return
    locks = [(m.group("job"), e) for e in entries if (m := JOB_LOCK.fullmatch(e))]
    jobs = {m.group("job") for e in entries if (m := TASK_FILE.fullmatch(e))}
    live = {job for job, name in locks if _held(folder / name)}
    for job in jobs - live:
        delete_job_files(folder, job)
    for job, name in locks:
        if job not in live:
            with contextlib.suppress(OSError):
                os.unlink(folder / name)
