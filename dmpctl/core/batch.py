"""Limits on velocity and acceleration, and peaks taken between samples.

Temporal scaling: rolling out with duration ``k T`` instead of ``T`` (and the
initial velocity scaled by 1/k) gives the same path with velocities scaled by
``1/k`` and accelerations by ``1/k^2``. The shortest duration within limits is
therefore computed, not searched::

    k = max(1, max_d |v_d| / v_max_d, sqrt(max_d |a_d| / a_max_d))

Position limits (``lower``, ``upper``: a robot's joint range) do not scale with
time: a run that leaves them cannot be fitted, only reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.errors import UsageError

#: A peak may pass a velocity or acceleration limit by this fraction (rounding), a
#: position a position limit by this much.
RTOL = 1e-9
ATOL = 1e-12


@dataclass(frozen=True)
class Limits:
    """Velocity and acceleration limits per dimension (inf where unlimited), and
    position limits ``lower``, ``upper`` per dimension (None: none)."""

    max_vel: np.ndarray
    max_acc: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None

    @classmethod
    def from_values(cls, n_dims: int, max_vel=None, max_acc=None) -> Limits:
        def vec(value, what):
            if value is None:
                return np.full(n_dims, np.inf)
            a = np.asarray(value, dtype=float).reshape(-1)
            if a.size == 1:
                a = np.full(n_dims, a[0])
            if a.shape != (n_dims,):
                raise UsageError(f"{what} needs 1 or {n_dims} values, got {a.size}")
            if not (a > 0).all() or np.isnan(a).any():
                raise UsageError(f"{what} must be positive")
            return a

        return cls(vec(max_vel, "max_vel"), vec(max_acc, "max_acc"))

    @property
    def active(self) -> bool:
        return bool(np.isfinite(self.max_vel).any() or np.isfinite(self.max_acc).any())

    @property
    def bounded(self) -> bool:
        """Whether positions are limited (runs must then be rolled out to be judged)."""
        return self.lower is not None or self.upper is not None

    def broken(
        self,
        peak_vel: np.ndarray,
        peak_acc: np.ndarray,
        pos_min: np.ndarray | None = None,
        pos_max: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Which limit each dimension breaks: ``velocity``, ``acceleration`` (and, given the
        extreme positions, ``lower``, ``upper``), each a bool array of the peaks' shape
        (..., n_dims). The one judgement :meth:`held` and :meth:`positions_held` use."""
        out = {
            "velocity": peak_vel > self.max_vel * (1 + RTOL),
            "acceleration": peak_acc > self.max_acc * (1 + RTOL),
        }
        if pos_min is not None and self.lower is not None:
            out["lower"] = pos_min < self.lower - ATOL
        if pos_max is not None and self.upper is not None:
            out["upper"] = pos_max > self.upper + ATOL
        return out

    def positions_held(self, pos_min: np.ndarray, pos_max: np.ndarray) -> np.ndarray:
        """Whether each run stays within the position limits; extremes are (n_runs, n_dims)."""
        zero = np.zeros_like(pos_min)
        bad = self.broken(zero, zero, pos_min, pos_max)
        return ~(bad.get("lower", False) | bad.get("upper", False)).any(axis=-1)

    def scale_needed(self, peak_vel: np.ndarray, peak_acc: np.ndarray) -> np.ndarray:
        """Smallest time-scaling factor k >= 1 per run; peaks are (n_runs, n_dims)."""
        kv = (peak_vel / self.max_vel).max(axis=-1)
        ka = np.sqrt((peak_acc / self.max_acc).max(axis=-1))
        return np.maximum(1.0, np.maximum(kv, ka))

    def held(self, peak_vel: np.ndarray, peak_acc: np.ndarray) -> np.ndarray:
        """Whether each run (n_runs,) stays within both limits."""
        bad = self.broken(peak_vel, peak_acc)
        return ~(bad["velocity"] | bad["acceleration"]).any(axis=-1)


def peak(a: np.ndarray, axis: int = 0) -> np.ndarray:
    """Peak of sampled non-negative values ``a`` along ``axis``, between samples.

    A parabola through the largest sample and its two neighbours estimates the
    continuous maximum, so that a limit checked here also holds on another
    time grid (the sampled maximum alone can be low by ~(dt / T)^2).
    """
    a = np.moveaxis(a, axis, -1)
    n = a.shape[-1]
    i = np.argmax(a, axis=-1)[..., None]
    y0 = np.take_along_axis(a, i, -1)[..., 0]
    if n < 3:
        return y0
    ym = np.take_along_axis(a, np.clip(i - 1, 0, n - 1), -1)[..., 0]
    yp = np.take_along_axis(a, np.clip(i + 1, 0, n - 1), -1)[..., 0]
    inner = (i[..., 0] > 0) & (i[..., 0] < n - 1)
    curv = 2 * y0 - ym - yp
    with np.errstate(divide="ignore", invalid="ignore"):
        top = y0 + (yp - ym) ** 2 / (8 * curv)
    return np.where(inner & (curv > 0), np.maximum(top, y0), y0)
