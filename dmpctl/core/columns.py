"""Exact per-column reductions of tall ``(n, d)`` arrays (a demonstration's samples).

numpy reduces ``axis=0`` of a C-ordered ``(n, d)`` array row by row, d values at a time,
which for d = 7 costs about as much as 25 whole-array operations. Maxima and
any-nonzero tests do not depend on the order of their terms, so they are taken here on
the transposed copy, each column a contiguous run: the same values, 3-4 times faster
(1000 x 7: 37 against 10 us). Sums are not: they are left to numpy where their bits matter.
"""

from __future__ import annotations

import numpy as np


def column_max_abs(x: np.ndarray) -> np.ndarray:
    """``max_k |x_kj|`` per column j of ``x (n, d)``, (d,): what ``np.abs(x).max(axis=0)``
    gives (NaN where a column holds one)."""
    xt = np.array(x.T, order="C")  # a copy, whatever the layout of x
    return np.abs(xt, out=xt).max(axis=1)


def column_any(x: np.ndarray) -> np.ndarray:
    """Whether column j of ``x (n, d)`` holds a nonzero (NaN counts), (d,) bool: what
    ``np.any(x != 0, axis=0)`` gives."""
    return np.ascontiguousarray(x.T).any(axis=1)
