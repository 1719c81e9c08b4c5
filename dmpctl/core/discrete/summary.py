"""Discrete batch rollouts summarized without materializing every trajectory.

For a parameter study only a few numbers per run matter: the final error, the
peak speed and acceleration per dimension, and whether they stay within the
actuator limits. Runs are grouped by duration; each group shares one set of
responses (:func:`dmpctl.core.discrete.rollout.responses`) and is processed in
chunks, so memory stays bounded for any number of runs. The arithmetic is that
of :func:`~dmpctl.core.discrete.rollout.rollout_batch`, so the numbers are the
same bits as rolling every run out: :func:`batch_peaks` is the discrete kind's
fast path for :mod:`dmpctl.jobs.summary` (``Kind.peaks``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.batch import Limits, peak
from dmpctl.core.discrete.rollout import responses
from dmpctl.core.timegrid import time_grid
from dmpctl.core.validation import check_batch
from dmpctl.errors import DataError, UsageError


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
    dmp,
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


def batch_peaks(dmp, request, chunk: int = 64) -> dict | None:
    """The discrete kind's fast summary of a :class:`~dmpctl.core.primitive.BatchRequest`.

    ``{"start", "peak_vel", "peak_acc", "final_error"}`` (per run) without rolling
    every position out: the same bits as :meth:`DMP.rollout_batch` followed by
    :func:`~dmpctl.core.batch.peak`. None when the request needs a real rollout
    (coupling terms, an end time past the movement). ``chunk``: runs at once.
    """
    if request.couplings or request.t_end is not None:
        return None
    goals = check_batch(request.goals, dmp.n_dims, "goals")
    with np.errstate(over="ignore", invalid="ignore"):  # overflow: one error below
        s = summarize_batch(
            dmp,
            starts=request.starts,
            goals=goals,
            durations=dmp.duration_of(request.duration, request.time_scale),
            dt=request.dt,
            chunk=chunk,
        )
    out = {
        "start": s.start,
        "peak_vel": s.peak_vel,
        "peak_acc": s.peak_acc,
        "final_error": s.final_error,
    }
    for key, quantity in (("peak_vel", "velocity"), ("peak_acc", "acceleration")):
        _check_finite_peaks(out[key], quantity)
    _check_finite_peaks(out["final_error"], "position")
    return out


def _check_finite_peaks(a: np.ndarray, quantity: str) -> None:
    """As :func:`~dmpctl.core.validation.check_finite_rollout` for a summary's column."""
    bad = ~np.isfinite(a)
    if bad.any():
        run = int(np.argwhere(bad)[0][0])
        raise DataError(
            f"the rollout overflows: its {quantity} is not finite (run {run}); "
            "the start, goal or weights are too large"
        )
