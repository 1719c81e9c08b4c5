"""Atomic replacement of an output file: the one implementation every dmpctl writer uses.

A writer writes a temp file ``.<name>.tmp-<pid>.<host>-XXXXXXXX`` in the target's folder
(``<pid>`` its process id, ``<host>`` six hex digits naming this machine). When it
succeeds the temp file is fsync'ed, given the permissions a plain ``open(path, "w")``
would leave (the old file's mode and owner when it replaces one, else ``new_mode``
minus the umask), renamed over the target with :func:`os.replace`, and the folder is
fsync'ed. On any exception the temp file is deleted and the target is left untouched,
so a reader never sees a half-written file. A writer killed before either leaves its temp
file behind; the next writer in the same folder deletes it (:func:`clean_stale_temps`) once
it is older than :data:`STALE_AFTER` seconds and its process is gone.

Standard library only (plus :mod:`dmpctl.errors`): importing it is cheap.

- :func:`atomic_path` -- yield a temp *path*, for writers that open files themselves
  (h5py, rerun, matplotlib);
- :func:`atomic_output` -- yield an open file handle; ``-`` is standard output;
- :class:`PendingFile` -- the same without a ``with`` block, for a writer whose
  temp file outlives one call (library transactions).
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import stat
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from dmpctl.errors import DataError, UsageError

__all__ = [
    "PendingFile",
    "atomic_output",
    "atomic_path",
    "clean_stale_temps",
    "current_umask",
    "fsync_folder",
    "temp_pattern",
]

TEMP_INFIX = ".tmp-"
# mkstemp names: prefix + 8 characters of [a-z0-9_]; the writer's pid and host before
# them (absent in the names of older versions).
_TEMP_RANDOM = r"(?:(?P<pid>[0-9]{1,10})\.(?P<host>[0-9a-f]{6})-)?[a-z0-9_]{8}"
#: Seconds after which a temp file of a dead writer is deleted (a few minutes: a
#: writer is never mistaken for dead while it is starting or on another machine).
STALE_AFTER = 300.0
_ANY_TEMP = re.compile(r"\..+" + re.escape(TEMP_INFIX) + _TEMP_RANDOM)


@functools.cache
def host_tag() -> str:
    """Six hex digits naming this machine and process-id namespace.

    A pid means something only where it was issued: temp files of another
    host or container sharing the folder are never judged by it.
    """
    import hashlib  # here: a command that writes no file does not load OpenSSL
    import socket

    try:
        namespace = os.readlink("/proc/self/ns/pid")
    except OSError:
        namespace = ""
    key = f"{socket.gethostname()}\0{namespace}".encode()
    return hashlib.sha256(key).hexdigest()[:6]


def temp_prefix(target: Path) -> str:
    """The start of every temp file name made for ``target``: ``.<name>.tmp-``."""
    return "." + target.name + TEMP_INFIX


def temp_pattern(target: Path) -> re.Pattern[str]:
    """Matches (fullmatch) the names of the temp files made for ``target``."""
    return re.compile(re.escape(temp_prefix(target)) + _TEMP_RANDOM)


def writer_alive(match: re.Match[str]) -> bool | None:
    """Whether the writer of a temp file (a match of :func:`temp_pattern`) still runs.

    None when it cannot be told: a name without a pid (older versions) or one
    written on another host or container.
    """
    if match.group("pid") is None or match.group("host") != host_tag():
        return None
    pid = int(match.group("pid"))
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)  # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # another user's process (or an absurd pid): keep its file
    return True


def clean_stale_temps(folder: str | os.PathLike[str], now: float | None = None) -> list[Path]:
    """Delete the temp files of killed writers in ``folder``; return those deleted.

    A temp file is deleted only if its name carries this host's tag and a pid
    that no longer runs, and it was last changed more than :data:`STALE_AFTER`
    seconds ago; anything else (a live writer's, another host's, a name
    without a pid, a symlink) is left alone. Errors are ignored: cleaning is a
    courtesy, never a reason for a write to fail.
    """
    now = time.time() if now is None else now
    removed: list[Path] = []
    try:
        entries = os.listdir(folder)
    except OSError:
        return removed
    for entry in entries:
        match = _ANY_TEMP.fullmatch(entry)
        if match is None or writer_alive(match) is not False:
            continue
        path = Path(folder) / entry
        try:
            st = os.lstat(path)
            if stat.S_ISREG(st.st_mode) and now - st.st_mtime > STALE_AFTER:
                path.unlink()
                removed.append(path)
        except OSError:
            pass  # removed by someone else meanwhile, or not ours to remove
    return removed


def _proc_umask() -> int | None:
    # Linux >= 4.7 reports it; reading it changes nothing, unlike os.umask().
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return None


def _probe_umask(folder: str | os.PathLike[str] | None) -> int:
    # Create a file asking for 0777 and see what the kernel left: never touches the umask.
    with tempfile.TemporaryDirectory(prefix=".dmpctl-umask-", dir=folder) as probe_dir:
        fd = os.open(os.path.join(probe_dir, "probe"), os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o777)
        try:
            mode = stat.S_IMODE(os.fstat(fd).st_mode)
        finally:
            os.close(fd)
    return 0o777 & ~mode


def current_umask(folder: str | os.PathLike[str] | None = None) -> int:
    """The process umask, read thread-safely (never via ``os.umask(0); os.umask(old)``).

    From ``/proc/self/status`` where the kernel reports it, else by creating a probe
    file in a temp folder inside ``folder`` (default: the system temp folder).
    """
    mask = _proc_umask()
    return _probe_umask(folder) if mask is None else mask


def fsync_folder(folder: str | os.PathLike[str]) -> None:
    """Make a rename in ``folder`` durable (silently skipped where folders cannot be fsync'ed)."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


class PendingFile:
    """An empty temp file beside ``target`` that :meth:`commit` renames over it.

    Parameters
    ----------
    target : path-like
        The final file. A symlink is replaced, not written through: pass its
        resolved path to keep the link.
    new_mode : int
        Permission bits asked for when no old file exists (minus the umask), as
        ``open``'s ``0666``; the library asks for ``0644``.
    error : exception class
        Raised, with ``shown`` as the file name, when the folder is missing, the
        target is a folder or the temp file cannot be created.
    shown : object, optional
        How the target is named in messages (default ``target``).
    """

    def __init__(
        self,
        target: str | os.PathLike[str],
        *,
        new_mode: int = 0o666,
        error: type[Exception] = DataError,
        shown: object = None,
    ) -> None:
        self.target = Path(target)
        self.new_mode = new_mode
        shown = target if shown is None else shown
        folder = self.target.parent
        if not folder.is_dir():
            raise error(f"{shown}: folder does not exist")
        if self.target.is_dir():
            raise error(f"{shown}: is a folder")
        clean_stale_temps(folder)
        prefix = f"{temp_prefix(self.target)}{os.getpid()}.{host_tag()}-"
        try:
            fd, name = tempfile.mkstemp(prefix=prefix, dir=folder)
        except OSError as exc:
            raise error(f"{shown}: cannot write in folder {folder} ({exc.strerror})") from None
        os.close(fd)  # writers open it by name (h5py, rerun, ...)
        self.path = Path(name)
        self._pending = True

    def _permissions(self) -> tuple[int, tuple[int, int] | None]:
        # What open(target, "w") would leave: the old file's mode and owner, or a new file's.
        try:
            st = os.stat(self.target)
        except FileNotFoundError:
            return self.new_mode & ~current_umask(self.target.parent), None
        same = (st.st_uid, st.st_gid) == (os.getuid(), os.getgid())
        return stat.S_IMODE(st.st_mode), None if same else (st.st_uid, st.st_gid)

    def commit(self) -> None:
        """fsync the temp file, give it its permissions, rename it over the target.

        A crash before the rename leaves the target as it was; after it, the new
        file is complete on disk. If this fails the temp file is deleted.
        """
        if not self._pending:
            raise UsageError(f"{self.target}: this temp file was already committed or discarded")
        try:
            mode, owner = self._permissions()
            fd = os.open(self.path, os.O_RDWR | os.O_CLOEXEC)
            try:
                os.fsync(fd)
                os.fchmod(fd, mode)  # mkstemp made it 0600
                if owner is not None:
                    with contextlib.suppress(OSError):  # only root may give files away
                        os.fchown(fd, *owner)
            finally:
                os.close(fd)
            os.replace(self.path, self.target)
        except BaseException:
            self.discard()
            raise
        self._pending = False
        fsync_folder(self.target.parent)

    def discard(self) -> None:
        """Delete the temp file (if still there); the target is not touched."""
        if self._pending:
            self._pending = False
            with contextlib.suppress(OSError):
                self.path.unlink()


@contextlib.contextmanager
def atomic_path(
    path: str | os.PathLike[str],
    *,
    new_mode: int = 0o666,
    error: type[Exception] = DataError,
    shown: object = None,
) -> Iterator[Path]:
    """Yield an empty temp file beside ``path``; rename it over ``path`` if the block succeeds.

    For writers that need a file name (h5py, mcap, rerun). The arguments are those
    of :class:`PendingFile`; ``-`` is an ordinary file name here.

    Raises
    ------
    DataError (or ``error``)
        ``"<path>: folder does not exist"``, ``"<path>: is a folder"`` or
        ``"<path>: cannot write in folder <folder> (<reason>)"``; nothing is created.
    """
    pending = PendingFile(path, new_mode=new_mode, error=error, shown=shown)
    try:
        yield pending.path
    except BaseException:
        pending.discard()
        raise
    pending.commit()


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO]:
    """Open ``path`` for writing so that it is replaced only if the block succeeds.

    Parameters
    ----------
    path : str or path-like
        Destination; ``-`` yields standard output (``sys.stdout``, or
        ``sys.stdout.buffer`` for ``mode='wb'``), which is flushed, not closed.
    mode : {'w', 'wb'}
        Text (UTF-8) or binary.

    Raises
    ------
    DataError
        As :func:`atomic_path`; nothing is created.
    UsageError
        Another ``mode``.
    """
    if mode not in ("w", "wb"):
        raise UsageError(f"atomic_output mode must be 'w' or 'wb', got {mode!r}")
    if os.fspath(path) == "-":
        stream = sys.stdout if mode == "w" else sys.stdout.buffer
        yield stream
        stream.flush()
        return
    with atomic_path(path) as temp:
        with open(temp, mode, **({"encoding": "utf-8"} if mode == "w" else {})) as f:
            yield f
