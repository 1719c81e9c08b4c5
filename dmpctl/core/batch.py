"""Batch rollouts summarized without materializing every trajectory, and limits.

For a parameter study only a few numbers per run matter: the final error, the
peak speed and acceleration per dimension, and whether they stay within the
actuator limits. Runs are grouped by duration; each group shares one set of
responses (:func:`dmpctl.core.discrete.rollout.responses`) and is processed in chunks,
so memory stays bounded for any number of runs.

Temporal scaling: rolling out with duration ``k T`` instead of ``T`` (and the
initial velocity scaled by 1/k) gives the same path with velocities scaled by
``1/k`` and accelerations by ``1/k^2``. The shortest duration within limits is
therefore computed, not searched::

    k = max(1, max_d |v_d| / v_max_d, sqrt(max_d |a_d| / a_max_d))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.discrete.model import DMP
from dmpctl.core.discrete.rollout import responses
from dmpctl.core.timegrid import time_grid
from dmpctl.core.validation import check_batch
from dmpctl.errors import DataError, UsageError


@dataclass(frozen=True)
class Limits:
    """Velocity and acceleration limits per dimension (inf where unlimited)."""

    max_vel: np.ndarray
    max_acc: np.ndarray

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

        return cls(vec(max_vel, "--max-vel"), vec(max_acc, "--max-acc"))

    @property
    def active(self) -> bool:
        return bool(np.isfinite(self.max_vel).any() or np.isfinite(self.max_acc).any())

    def scale_needed(self, peak_vel: np.ndarray, peak_acc: np.ndarray) -> np.ndarray:
        """Smallest time-scaling factor k >= 1 per run; peaks are (n_runs, n_dims)."""
        kv = (peak_vel / self.max_vel).max(axis=-1)
        ka = np.sqrt((peak_acc / self.max_acc).max(axis=-1))
        return np.maximum(1.0, np.maximum(kv, ka))

    def held(self, peak_vel: np.ndarray, peak_acc: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
        """Whether each run (n_runs,) stays within both limits."""
        ok_v = (peak_vel <= self.max_vel * (1 + rtol)).all(axis=-1)
        ok_a = (peak_acc <= self.max_acc * (1 + rtol)).all(axis=-1)
        return ok_v & ok_a


@dataclass(frozen=True)
class BatchSummary:
    """One row per run.

    ``start, goal (n_runs, n_dims)``, ``duration (n_runs,)`` (after fitting to
    the limits), ``final_error (n_runs,)`` (largest deviation from the goal at
    the end, any dimension), ``peak_vel, peak_acc (n_runs, n_dims)``,
    ``within_limits (n_runs,)`` bool.
    """

    start: np.ndarray
    goal: np.ndarray
    duration: np.ndarray
    final_error: np.ndarray
    peak_vel: np.ndarray
    peak_acc: np.ndarray
    within_limits: np.ndarray

    @property
    def n_runs(self) -> int:
        return self.goal.shape[0]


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


def check_durations(durations, n_runs: int, default: float) -> np.ndarray:
    """Durations (n_runs,) from None, a scalar, or one value per run."""
    if durations is None:
        return np.full(n_runs, float(default))
    d = np.asarray(durations, dtype=float).reshape(-1)
    if d.size == 1:
        d = np.full(n_runs, d[0])
    if d.shape != (n_runs,):
        raise UsageError(f"need 1 or {n_runs} durations, got {d.size}")
    if not (np.isfinite(d).all() and (d > 0).all()):
        bad = int(np.argmax(~(np.isfinite(d) & (d > 0))))
        raise DataError(f"duration of run {bad} must be positive, got {float(d[bad])!r}")
    return d


def summarize_batch(
    dmp: DMP,
    *,
    starts=None,
    goals=None,
    durations=None,
    dt: float | None = None,
    limits: Limits | None = None,
    fit_limits: bool = False,
    chunk: int = 64,
    progress=None,
) -> BatchSummary:
    """Summaries of many rollouts; see the module docstring.

    Parameters
    ----------
    starts, goals : array, shape (n_runs, n_dims) or (n_dims,), optional
    durations : float or array (n_runs,), optional
    dt : float, optional
    limits : Limits, optional
    fit_limits : bool
        Stretch each run to the shortest duration (>= the requested one)
        within the limits.
    chunk : int
        Runs processed at once (memory: ~2 x chunk x n_steps x n_dims floats).
    progress : callable(n_done), optional
        Called after each chunk.

    Initial velocities are the learned ones, scaled with the duration.
    """
    d = dmp.n_dims
    starts = dmp.x0[None] if starts is None else check_batch(starts, d, "starts")
    goals = dmp.goal[None] if goals is None else check_batch(goals, d, "goals")
    if starts.shape[0] == 1 and goals.shape[0] > 1:
        starts = np.broadcast_to(starts, goals.shape)
    if goals.shape[0] == 1 and starts.shape[0] > 1:
        goals = np.broadcast_to(goals, starts.shape)
    if starts.shape != goals.shape:
        raise UsageError(
            f"{starts.shape[0]} starts for {goals.shape[0]} goals: give one start or one per goal"
        )
    R = goals.shape[0]
    durations = check_durations(durations, R, dmp.tau)
    dt = dmp.dt if dt is None else float(dt)
    limits = limits or Limits.from_values(d)
    final = np.empty(R)
    pv = np.empty((R, d))
    pa = np.empty((R, d))
    done = 0
    one_start = bool((starts == starts[0]).all())
    for T in np.unique(durations):
        idx = np.flatnonzero(durations == T)
        t = time_grid(T, dt)
        resp = responses(dmp, float(T), t)
        v0 = dmp.v0 * (dmp.tau / T)
        # Velocity and acceleration over time; position only at the end. The
        # arithmetic is that of rollout_batch, so the numbers are the same.
        shared = [resp.constant(k, starts[0], v0) for k in (1, 2)] if one_start else None
        n = t.shape[0]
        buf = np.empty((min(chunk, idx.size), n, d))
        for lo in range(0, idx.size, chunk):
            sel = idx[lo : lo + chunk]
            m = sel.size
            g = goals[sel][:, None, :]
            x0 = starts[sel][:, None, :]
            b = buf[:m]
            for k, out in ((1, pv), (2, pa)):
                np.multiply(g, resp.goal[k], out=b)
                b += shared[k - 1] if one_start else resp.constant(k, x0, v0)
                np.abs(b, out=b)
                out[sel] = peak(b, axis=1)
            x_end = goals[sel] * resp.goal[0, -1]
            x_end += starts[sel] * resp.start[0, -1] + resp.free[0, -1] + v0 * resp.vel0[0, -1]
            final[sel] = np.abs(x_end - goals[sel]).max(axis=1)
            done += m
            if progress is not None:
                progress(done)
    out_dur = durations.copy()
    if fit_limits and limits.active:
        # 0.1% longer than computed, so that the limits hold on any output
        # grid, not just on the samples the peaks were taken from.
        k = limits.scale_needed(pv, pa)
        k = np.where(k > 1.0, k * (1 + 1e-3), 1.0)
        out_dur = durations * k
        pv = pv / k[:, None]
        pa = pa / (k * k)[:, None]
    return BatchSummary(
        start=np.array(starts),
        goal=np.array(goals),
        duration=out_dur,
        final_error=final,
        peak_vel=pv,
        peak_acc=pa,
        within_limits=limits.held(pv, pa),
    )
