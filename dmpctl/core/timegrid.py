"""The uniform output grid of a rollout, shared by every kind and integrator."""

from __future__ import annotations

import numpy as np

from dmpctl.core.caps import check_samples
from dmpctl.core.validation import check_positive
from dmpctl.errors import UsageError


def time_grid(duration: float, dt: float, t_end: float | None = None) -> np.ndarray:
    """Uniform grid from 0 to ``t_end`` (default: the duration), shape (n_steps,).

    The step is adjusted (by less than half a step in total) so that the
    grid lands exactly on the duration. The sample count is checked against
    :data:`~dmpctl.core.caps.SAMPLES` before anything is allocated.
    """
    duration = check_positive(duration, "duration")
    dt = check_positive(dt, "dt")
    if dt > duration:
        raise UsageError(f"dt ({dt:g} s) is longer than the duration ({duration:g} s)")
    # Counted in floats first: duration / dt may be beyond any integer (1e300).
    check_samples(duration / dt + 1, f"duration {duration:g} s at dt {dt:g} s")
    n = max(2, int(round(duration / dt)) + 1)
    step = duration / (n - 1)
    if t_end is not None:
        t_end = check_positive(t_end, "t_end")
        check_samples(t_end / step + 1, f"t_end {t_end:g} s at dt {step:g} s")
        n = max(n, int(round(t_end / step)) + 1)
    return np.arange(n) * step


def check_grid(t) -> np.ndarray:
    """``t`` as a uniform grid from 0 of at least two samples, shape (n_steps,).

    Uniform to 1e-9 of a step (a grid computed as ``arange(n) * step`` is); the
    exact rollouts step through it with ``t[1] - t[0]``.
    """
    t = np.asarray(t, dtype=float)
    check_samples(t.size, "grid")
    ok = t.ndim == 1 and t.shape[0] >= 2 and bool(np.isfinite(t).all()) and t[0] == 0.0
    if ok:
        step = t[1]
        ok = step > 0 and float(np.abs(t - np.arange(t.shape[0]) * step).max()) <= 1e-9 * step
    if not ok:
        raise UsageError("grid must be uniformly spaced times from 0, at least two of them")
    return t
