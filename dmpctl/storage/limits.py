"""Caps on what a library file or an entry JSON document may make dmpctl allocate.

A library or a JSON document from someone else is input like any other: a few
bytes may declare an array of 2^40 rows, or nest lists 100,000 deep. These caps
are checked before anything is allocated (docs/limits.md).

Standard library only: cheap to import.
"""

from __future__ import annotations

import math
import os

from dmpctl.errors import DataError

#: Largest array rank: HDF5's own limit (H5S_MAX_RANK), so every stored array can be read back.
MAX_RANK = 32
#: Deepest nesting of lists and objects in an entry JSON document (a real one nests 5 deep).
MAX_JSON_DEPTH = 64
#: Environment variable that raises :data:`DEFAULT_MAX_ARRAY_ELEMENTS`.
ARRAY_ELEMENTS_ENV = "DMPCTL_MAX_ARRAY_ELEMENTS"
#: Elements of one stored array (2^24 = 128 MiB of float64; a primitive holds a few hundred).
DEFAULT_MAX_ARRAY_ELEMENTS = 1 << 24


def max_array_elements() -> int:
    """The cap on elements per array: ``$DMPCTL_MAX_ARRAY_ELEMENTS`` if set, else the default.

    Raises
    ------
    DataError
        The variable is set to something other than a positive integer.
    """
    raw = os.environ.get(ARRAY_ELEMENTS_ENV, "").strip()
    if not raw:
        return DEFAULT_MAX_ARRAY_ELEMENTS
    try:
        value = int(raw)
    except ValueError:
        value = 0
    if value <= 0:
        raise DataError(f"{ARRAY_ELEMENTS_ENV} must be a positive integer, got {raw!r}")
    return value


def array_size_problem(shape: tuple[int, ...]) -> str | None:
    """Why an array of ``shape`` may not be allocated, or None if it may.

    The rank is at most :data:`MAX_RANK` and the element count at most
    :func:`max_array_elements`; the message states the cap and how to raise it.
    """
    if len(shape) > MAX_RANK:
        return f"{len(shape)} dimensions, more than the {MAX_RANK} allowed"
    count, cap = math.prod(shape), max_array_elements()
    if count > cap or any(n > cap for n in shape):  # (0, 2**62) holds no elements
        return (
            f"shape {tuple(shape)} is larger than the cap of {cap} elements per array "
            f"(set {ARRAY_ELEMENTS_ENV} to raise it)"
        )
    return None
