"""Serialized library writes: a flock'd sidecar lock, and temp files beside the library.

In-place HDF5 writes killed mid-way were measured to destroy the file, and two
unlocked replace-writers to silently lose updates (docs/library-format.md,
"Writing"). So every write holds ``<file>.lock`` and builds a complete new
file beside the old one before it is renamed over it; the temp file, fsync
and rename are :mod:`dmpctl.io.atomic`'s, shared with every other writer.
"""

from __future__ import annotations

import errno
import fcntl
import os
import time
from pathlib import Path

from dmpctl.errors import LibraryError
from dmpctl.io.atomic import PendingFile, temp_pattern, writer_alive

# A new library is 0644 minus the umask (docs/library-format.md), not open()'s 0666.
NEW_LIBRARY_MODE = 0o644


class FileLock:
    """An exclusive ``fcntl.flock`` on ``<path>.lock``, waited for up to ``timeout`` s.

    The lock file is never deleted: deleting it would let two writers lock
    two different files. It is opened without following a symlink (a link
    planted as ``<path>.lock`` must not make a writer create or lock another file).
    """

    def __init__(self, path: Path, timeout: float, shown: object = None) -> None:
        self.target = path if shown is None else shown  # named in messages
        self.path = path.with_name(path.name + ".lock")
        self.timeout = timeout
        self._fd: int | None = None

    def acquire(self) -> None:
        flags = os.O_CLOEXEC | os.O_NOFOLLOW
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | flags, 0o666)
        except PermissionError:
            try:  # flock works on a read-only descriptor too
                fd = os.open(self.path, os.O_RDONLY | flags)
            except OSError as exc:
                raise LibraryError(
                    f"{self.target}: cannot open the lock file {self.path} ({exc.strerror})"
                ) from None
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise LibraryError(
                    f"{self.target}: the lock file {self.path} is a symbolic link "
                    "(refused: it could lead to any file)"
                ) from None
            raise LibraryError(
                f"{self.target}: cannot create the lock file {self.path} ({exc.strerror})"
            ) from None
        deadline = time.monotonic() + self.timeout
        delay = 0.001
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    os.close(fd)
                    raise LibraryError(
                        f"{self.target}: cannot lock {self.path} ({exc.strerror})"
                    ) from None
            if time.monotonic() >= deadline:
                os.close(fd)
                raise LibraryError(
                    f"{self.target}: another process is writing the library "
                    f"(waited {self.timeout:g} s for the lock on {self.path})"
                )
            # Polling (not a blocking flock) so that the wait can time out.
            time.sleep(delay)
            delay = min(delay * 2, 0.02)
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)  # closing the descriptor releases the flock


def new_temp(path: Path, shown: object = None) -> PendingFile:
    """An empty temp file beside the library ``path`` that ``commit()`` renames over it."""
    return PendingFile(path, new_mode=NEW_LIBRARY_MODE, error=LibraryError, shown=shown)


def check_folder(path: Path, create: bool) -> None:
    """Refuse a missing folder for ``path``, or create it if ``create``."""
    folder = path.parent
    if folder.is_dir():
        return
    if create and not folder.exists():
        folder.mkdir(parents=True, exist_ok=True)
        return
    raise LibraryError(f"{path}: folder {folder} does not exist")


def clean_stale_temps(path: Path) -> list[Path]:
    """Delete temp files left beside ``path`` by killed writers; return those deleted.

    Call this only while holding the :class:`FileLock` of ``path``: a writer
    creates its temp file under the lock, so every temp file seen then belongs
    to a writer that died, whatever its age; only one whose process is known
    to run (another program writing an output of that name) is kept.
    """
    pattern = temp_pattern(path)
    removed = []
    try:
        entries = os.listdir(path.parent)
    except OSError:
        return removed
    for entry in entries:
        match = pattern.fullmatch(entry)
        if match is not None and not writer_alive(match):
            stale = path.parent / entry
            try:
                stale.unlink()
                removed.append(stale)
            except OSError:
                pass  # someone else removed it, or no permission: harmless
    return removed
