"""Atomic replacement of a plot or recording file, refusing an empty one.

Both viz writers (:mod:`dmpctl.viz.plot`, :mod:`dmpctl.viz.rerun_log`) go through
:func:`atomic_output`: a reader never sees a half-written file, and a failed write
leaves the old file in place.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from dmpctl.errors import DataError
from dmpctl.io.atomic import atomic_path

__all__ = ["atomic_output"]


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
    with atomic_path(path) as temp:
        yield temp
        # An empty plot or recording means the writer failed without saying so.
        if os.path.getsize(temp) == 0:
            raise DataError(f"{path}: nothing was written")
