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


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temp file beside ``path``; on success rename it over ``path``.

    :func:`dmpctl.io.atomic.atomic_path` (fsync, the old file's mode or ``0666``
    minus the umask, ``os.replace``, folder fsync; on an exception the temp file
    is deleted and ``path`` is untouched), plus a check that something was written.

    Parameters
    ----------
    path : str or path-like
        The final output file.

    Yields
    ------
    pathlib.Path
        The temp file (``.<name>.tmp-XXXXXXXX`` in the same folder, empty).

    Raises
    ------
    DataError
        ``"<path>: folder does not exist"`` when the output folder is missing;
        also when ``path`` is a folder, the folder is not writable, or the
        block left the temp file empty (``"<path>: nothing was written"``).
    """
    from dmpctl.io.atomic import atomic_path

    with atomic_path(path) as temp:
        yield temp
        # An empty plot or recording means the writer failed without saying so.
        if os.path.getsize(temp) == 0:
            raise DataError(f"{path}: nothing was written")
