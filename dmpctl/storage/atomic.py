"""Serialized, atomic replacement of a file: a flock'd sidecar lock, a temp file, os.replace.

In-place HDF5 writes killed mid-way were measured to destroy the file, and two
unlocked replace-writers to silently lose updates (docs/library-format.md,
"Writing"). So every write holds ``<file>.lock`` and builds a complete new
file beside the old one before it is renamed over it.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import tempfile
import time
from pathlib import Path

from dmpctl.errors import LibraryError

_TEMP_INFIX = ".tmp-"
# mkstemp names: prefix + 8 characters of [a-z0-9_].
_TEMP_RANDOM = r"[a-z0-9_]{8}"


class FileLock:
    """An exclusive ``fcntl.flock`` on ``<path>.lock``, waited for up to ``timeout`` s.

    The lock file is never deleted: deleting it would let two writers lock
    two different files.
    """

    def __init__(self, path: Path, timeout: float, shown: object = None) -> None:
        self.target = path if shown is None else shown  # named in messages
        self.path = path.with_name(path.name + ".lock")
        self.timeout = timeout
        self._fd: int | None = None

    def acquire(self) -> None:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except PermissionError:
            try:  # flock works on a read-only descriptor too
                fd = os.open(self.path, os.O_RDONLY | os.O_CLOEXEC)
            except OSError as exc:
                raise LibraryError(
                    f"{self.target}: cannot open the lock file {self.path} ({exc.strerror})"
                ) from None
        except OSError as exc:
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


def temp_pattern(path: Path) -> re.Pattern[str]:
    """The names of temp files that writers of ``path`` create beside it."""
    return re.compile(re.escape("." + path.name + _TEMP_INFIX) + _TEMP_RANDOM)


def make_temp(path: Path, shown: object = None) -> tuple[int, Path]:
    """Create an empty temp file (mode 0600) beside ``path``: ``(fd, temp_path)``."""
    try:
        fd, name = tempfile.mkstemp(prefix="." + path.name + _TEMP_INFIX, dir=path.parent)
    except OSError as exc:
        raise LibraryError(
            f"{path if shown is None else shown}: cannot write in folder {path.parent} "
            f"({exc.strerror})"
        ) from None
    return fd, Path(name)


def clean_stale_temps(path: Path) -> list[Path]:
    """Delete temp files left beside ``path`` by killed writers; return those deleted.

    Call this only while holding the :class:`FileLock` of ``path``: a writer
    creates its temp file under the lock, so every temp file seen then belongs
    to a writer that died.
    """
    pattern = temp_pattern(path)
    removed = []
    try:
        entries = os.listdir(path.parent)
    except OSError:
        return removed
    for entry in entries:
        if pattern.fullmatch(entry):
            stale = path.parent / entry
            try:
                stale.unlink()
                removed.append(stale)
            except OSError:
                pass  # someone else removed it, or no permission: harmless
    return removed


def current_umask() -> int:
    """The process umask, read without changing it where Linux allows."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # not thread-safe, hence the /proc route first
    os.umask(mask)
    return mask


def new_file_mode() -> int:
    """Mode bits of a new library: 0644 minus the umask."""
    return 0o644 & ~current_umask()


def fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def replace_into(temp: Path, fd: int, path: Path, mode: int, owner: tuple[int, int] | None) -> None:
    """fsync ``temp`` (open as ``fd``), give it ``mode``/``owner``, rename it to ``path``.

    ``fd`` is closed. A crash before the rename leaves ``path`` as it was; after
    it, the new file is complete on disk.
    """
    try:
        os.fsync(fd)
        os.fchmod(fd, mode)  # mkstemp made it 0600
        if owner is not None:
            try:
                os.fchown(fd, *owner)
            except OSError:
                pass  # only root may give files away; keep ours
    finally:
        os.close(fd)
    os.replace(temp, path)
    fsync_folder(path.parent)
