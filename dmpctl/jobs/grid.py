"""A grid of goals (``generalize --goal-grid``) that a task materializes, not the client.

A grid of 10^6 7-D goals is 56 MB: built on the client and sent in slices it costs
the client and the scheduler more than the job's manifest. :class:`GoalGrid` holds the
grid's definition and a range of its rows; :meth:`Sweep.part
<dmpctl.jobs.generalize.Sweep.part>` slices it without building anything, and the task
builds its own rows (:func:`numpy.asarray`), bit for bit those of the full grid.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class GoalGrid:
    """Rows ``lo ... hi - 1`` of the product of ``axes`` over some dimensions, the other
    dimensions at ``base``, the whole product repeated ``repeat`` times (one block per
    duration).

    base : (n_points,) the goal of the dimensions no axis covers
    axes : per axis ``(dimension, lo, hi, n)``: ``numpy.linspace(lo, hi, n)``, the first
        axis varying slowest (``numpy.meshgrid(..., indexing="ij")`` raveled)
    repeat : copies of the product, one after the other
    lo, hi : the rows held (default: all of them)
    """

    base: np.ndarray
    axes: tuple[tuple[int, float, float, int], ...]
    repeat: int = 1
    lo: int = 0
    hi: int | None = None

    def __post_init__(self) -> None:
        if self.hi is None:
            object.__setattr__(self, "hi", self.block * self.repeat)

    @property
    def block(self) -> int:
        """Rows of one copy of the product."""
        return int(np.prod([n for *_, n in self.axes], dtype=np.int64))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.hi - self.lo, int(self.base.shape[0]))

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, rows: slice) -> GoalGrid:
        """Rows ``rows`` (a slice of step 1) of these, still as a grid."""
        if not isinstance(rows, slice) or rows.step not in (None, 1):
            raise TypeError("a GoalGrid is sliced by a range of rows (materialize it first)")
        start, stop, _ = rows.indices(len(self))
        return replace(self, lo=self.lo + start, hi=self.lo + max(start, stop))

    def tiled(self, n: int) -> GoalGrid:
        """The whole grid ``n`` times (``numpy.tile(goals, (n, 1))``)."""
        if self.lo != 0 or self.hi != self.block * self.repeat:
            raise ValueError("only a whole grid is tiled")
        return GoalGrid(self.base, self.axes, self.repeat * n)

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        """The goals: (hi - lo, n_points)."""
        goals = np.tile(self.base, (len(self), 1))
        index = np.arange(self.lo, self.hi, dtype=np.int64) % self.block
        shape = tuple(n for *_, n in self.axes)
        for (dim, lo, hi, n), k in zip(self.axes, np.unravel_index(index, shape), strict=True):
            goals[:, dim] = np.linspace(lo, hi, n)[k]
        return goals if dtype is None else goals.astype(dtype)


def materialized(goals) -> np.ndarray:
    """``goals`` as an array (a :class:`GoalGrid` built)."""
    return np.asarray(goals) if isinstance(goals, GoalGrid) else goals
