"""A recorded demonstration: timestamps in seconds and positions per dimension."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dmpctl.core.validation import check_positions, check_times
from dmpctl.errors import DataError


@dataclass(frozen=True)
class Demo:
    """One demonstration of a movement.

    Parameters
    ----------
    t : array, shape (n_steps,)
        Time in seconds, strictly increasing (need not start at 0 or be uniform).
    y : array, shape (n_steps, n_dims)
        Positions; a 1-D array is one dimension.
    names : tuple of str, length n_dims
        Dimension names (joint names, ``x``, ``y``, ...). Defaults to
        ``y0, y1, ...``.
    units : tuple of str, length n_dims or empty
        Physical units per dimension, free text (``rad``, ``m``).
    source : str
        Where the demo came from (file path, topic); errors name it.
    meta : dict
        Provenance (file sha256, topic, columns, ...), JSON-serializable; a reader may
        add values the learn pipeline uses but does not store as they are (a TF pose's
        ``joint_states``: :mod:`dmpctl.io.startjoints`).

    Validation raises :class:`dmpctl.errors.DataError` with an exact message
    for wrong shapes, NaN/inf, fewer than 5 samples and non-increasing time.
    """

    t: np.ndarray
    y: np.ndarray
    names: tuple[str, ...] = ()
    units: tuple[str, ...] = ()
    source: str = ""
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        # Copies: the demo's arrays are made read-only, the caller's must not be.
        t = check_times(np.array(self.t, dtype=float), self.source)
        names = tuple(str(n) for n in self.names)
        n_cols = np.shape(self.y)[1] if np.ndim(self.y) == 2 else 1
        names = names or tuple(f"y{i}" for i in range(n_cols))
        y = check_positions(np.array(self.y, dtype=float), t.shape[0], self.source, names)
        if len(names) != y.shape[1]:
            raise DataError(
                f"{self.source + ': ' if self.source else ''}"
                f"{len(names)} names for {y.shape[1]} dimensions"
            )
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise DataError(
                f"{self.source + ': ' if self.source else ''}duplicate dimension name {dup!r}"
            )
        units = tuple(str(u) for u in self.units)
        if units and len(units) != len(names):
            raise DataError(
                f"{self.source + ': ' if self.source else ''}"
                f"{len(units)} units for {len(names)} dimensions"
            )
        t.setflags(write=False)
        y.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "units", units or ("",) * len(names))

    @property
    def n_steps(self) -> int:
        return self.t.shape[0]

    @property
    def n_dims(self) -> int:
        return self.y.shape[1]

    @property
    def duration(self) -> float:
        """t[-1] - t[0] in seconds."""
        return float(self.t[-1] - self.t[0])
