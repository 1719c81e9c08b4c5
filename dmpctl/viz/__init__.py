"""Visualization: Rerun recordings (``.rrd``) and static plots of rollouts.

Nothing heavy is imported here: :mod:`rerun` (about 0.4 s) and :mod:`matplotlib`
are imported inside the functions that write files, so ``import dmpctl.viz`` is free.

Public functions (imported lazily on first access):

- :func:`dmpctl.viz.rerun_log.write_rrd` -- rollouts, demo, obstacles and poses as a
  Rerun recording file;
- :func:`dmpctl.viz.rerun_log.read_rrd_summary` -- entity path -> row count of a
  recording file, read with Rerun's own reader;
- :func:`dmpctl.viz.plot.plot_rollout` -- one subplot per dimension as PNG, SVG or PDF.

Both writers replace their output atomically (:func:`atomic_output`): a reader
never sees a half-written file, and a failed write leaves the old file in place.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dmpctl.errors import DataError

if TYPE_CHECKING:
    from dmpctl.viz.plot import plot_rollout
    from dmpctl.viz.rerun_log import read_rrd_summary, write_rrd

__all__ = ["atomic_output", "plot_rollout", "read_rrd_summary", "write_rrd"]

_LAZY = {
    "write_rrd": "dmpctl.viz.rerun_log",
    "read_rrd_summary": "dmpctl.viz.rerun_log",
    "plot_rollout": "dmpctl.viz.plot",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(module), name)


def _umask() -> int:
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


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temp file beside ``path``; on success rename it over ``path``.

    The caller writes the complete file to the yielded path (it exists, empty).
    When the block ends without an exception the temp file is checked to be
    non-empty, fsync'ed, given the mode a newly created file would get
    (``0666`` minus the umask; ``mkstemp`` makes it ``0600``), renamed over
    ``path`` with :func:`os.replace` and the folder is fsync'ed. On an
    exception the temp file is deleted and ``path`` is left untouched.

    Parameters
    ----------
    path : str or path-like
        The final output file.

    Yields
    ------
    pathlib.Path
        The temp file (``.<name>.tmp-XXXXXXXX`` in the same folder).

    Raises
    ------
    DataError
        ``"<path>: folder does not exist"`` when the output folder is missing;
        also when ``path`` is a folder or the folder is not writable.
    """
    target = Path(path)
    folder = target.parent
    if not folder.is_dir():
        raise DataError(f"{path}: folder does not exist")
    if target.is_dir():
        raise DataError(f"{path}: is a folder")
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.tmp-", dir=folder)
    except OSError as exc:
        raise DataError(f"{path}: cannot write in folder {folder} ({exc.strerror})") from None
    os.close(fd)
    temp = Path(name)
    try:
        yield temp
        with open(temp, "rb+") as f:
            if os.fstat(f.fileno()).st_size == 0:
                raise DataError(f"{path}: nothing was written")
            os.fsync(f.fileno())
            os.fchmod(f.fileno(), 0o666 & ~_umask())
        os.replace(temp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            temp.unlink()
        raise
    with contextlib.suppress(OSError):  # durability of the rename; not all filesystems allow it
        dir_fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
