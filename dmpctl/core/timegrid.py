"""The uniform output grid of a rollout, shared by every kind and integrator."""

from __future__ import annotations

import numpy as np

from dmpctl.core.validation import check_positive
from dmpctl.errors import UsageError


def time_grid(duration: float, dt: float, t_end: float | None = None) -> np.ndarray:
    """Uniform grid from 0 to ``t_end`` (default: the duration), shape (n_steps,).

    The step is adjusted (by less than half a step in total) so that the
    grid lands exactly on the duration.
    """
    duration = check_positive(duration, "duration")
    dt = check_positive(dt, "dt")
    if dt > duration:
        raise UsageError(f"dt ({dt:g} s) is longer than the duration ({duration:g} s)")
    n = max(2, int(round(duration / dt)) + 1)
    step = duration / (n - 1)
    if t_end is not None:
        t_end = check_positive(t_end, "t_end")
        n = max(n, int(round(t_end / step)) + 1)
    return np.arange(n) * step
