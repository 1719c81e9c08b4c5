"""The one summarizer: what a rollout, or each of many, did against its goal and limits.

Peaks are those of the continuous trajectory, over the point coordinates
(``point_names``: a pose's position), so that a limit checked here holds on any
time grid: each is the bound of :func:`dmpctl.core.batch.envelope` between the
samples, on a grid refined (by powers of two, the rollout evaluated again at
``dt / m``) until that bound lies within :data:`~dmpctl.core.batch.PEAK_RTOL`
of the largest sample (:func:`continuous_peaks`; for many runs
:func:`dmpctl.jobs.generalize.summarize`, run by run).

Temporal scaling: rolling out ``k`` times slower gives the same path with
velocities scaled by ``1/k`` and accelerations by ``1/k^2`` (for every kind
without coupling terms), so the shortest timing within limits is computed, not
searched::

    k = max(1, max_d |v_d| / v_max_d, sqrt(max_d |a_d| / a_max_d))
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from dmpctl.core.batch import PEAK_RTOL, Envelope, Limits, envelope, max_oversampling
from dmpctl.core.primitive import BatchRollout, Primitive, Rollout, RolloutRequest
from dmpctl.jobs.breaks import broken_limits, extremes

#: Fitting to limits stretches this much more than computed: the peaks of the stretched
#: rollout, measured again, may lie up to PEAK_RTOL higher relative to the continuous
#: ones than those it was stretched by (velocities scale with 1 / k).
FIT_MARGIN = PEAK_RTOL


def _per_point(prim: Primitive, values) -> dict[str, float]:
    return dict(zip(prim.point_names, np.asarray(values, dtype=float).tolist(), strict=True))


def finer(request: RolloutRequest, prim: Primitive, m: int) -> RolloutRequest:
    """``request`` on a grid ``m`` times finer (its own grid, or its dt)."""
    if request.grid is not None:
        g = np.asarray(request.grid, dtype=float)
        return replace(request, grid=np.arange((g.shape[0] - 1) * m + 1) * ((g[1] - g[0]) / m))
    return replace(request, dt=(prim.dt if request.dt is None else request.dt) / m)


def continuous_peaks(
    prim: Primitive, request: RolloutRequest, r: Rollout
) -> tuple[np.ndarray, np.ndarray, int]:
    """Peak |v| and |a| (n_points,) of the continuous trajectory of ``r``, and the
    refinement m of ``request``'s grid they were taken on (``r`` is its rollout).

    The rollout is evaluated again at ``dt / m`` while the envelope's slack exceeds
    :data:`~dmpctl.core.batch.PEAK_RTOL` of the peak (and the samples cap allows).
    """
    ev, ea = envelope(r.path.v), envelope(r.path.a)
    m, cap = 1, max_oversampling(r.path.n_steps, coupled=bool(request.couplings))
    while m < cap:
        need = int(max(ev.oversampling(), ea.oversampling()))
        if need <= 1:
            break
        m = min(m * need, cap)
        path = prim.rollout(finer(request, prim, m)).path
        ev, ea = envelope(path.v), envelope(path.a)
    return ev.peak, ea.peak, m


def rollout_summary(
    prim: Primitive, r: Rollout, limits: Limits, peaks: tuple[np.ndarray, np.ndarray] | None = None
) -> dict:
    """The summary of one rollout (``rollout --json``): timing, start, goal, errors, peaks.

    ``peaks``: peak |v| and |a| (:func:`continuous_peaks`); default: the bound
    between ``r``'s own samples.
    """
    path = r.path
    pv, pa = peaks if peaks is not None else (envelope(path.v).peak, envelope(path.a).peak)
    out: dict = {
        "duration": float(path.t[-1]),
        "dt": float(path.t[1] - path.t[0]),
        "n_steps": int(path.n_steps),
        "start": _per_point(prim, path.x[0]),
    }
    if r.goal is not None:
        err = np.abs(path.x[-1] - r.goal)
        out["goal"] = _per_point(prim, r.goal)
        out["final_error"] = float(err.max())
        out["final_error_per_dim"] = _per_point(prim, err)
    out["peak_vel"] = _per_point(prim, pv)
    out["peak_acc"] = _per_point(prim, pa)
    out["within_limits"] = bool(limits.held(pv[None], pa[None])[0])
    if limits.bounded:
        lo, hi = extremes(path.x)
        out["within_limits"] &= bool(limits.positions_held(lo[None], hi[None])[0])
    if not out["within_limits"]:
        out["limits_broken"] = broken_limits(
            prim.point_names, limits, path.t, path.x, path.v, path.a, (pv, pa)
        )
    out.update(r.info)
    return out


def scale_for_limits(limits: Limits, summary: Mapping) -> float:
    """How much slower a rollout of ``summary`` must run to stay within ``limits``."""
    pv = np.array(list(summary["peak_vel"].values()))
    pa = np.array(list(summary["peak_acc"].values()))
    return float(limits.scale_needed(pv[None], pa[None])[0]) * (1 + FIT_MARGIN)


@dataclass
class Runs:
    """One row per run (what ``generalize --summary`` writes).

    start, goal : (n_runs, n_points); duration, time_scale : (n_runs,) (after
    fitting to limits: run i is ``time_scale[i]`` times slower than asked);
    final_error : (n_runs,) (NaN for a movement without a goal);
    peak_vel, peak_acc : (n_runs, n_points); within_limits : (n_runs,) bool;
    extra : name -> (n_runs,), the kind's own columns and ``min_clearance``;
    pos_min, pos_max : (n_runs, n_points) extreme positions, when the runs were rolled
    out (None from a kind's fast summary), judged against position limits.
    breaks : row -> the limits it breaks, in words, of rows judged beyond their point
    coordinates (the joints executing a Cartesian run).
    """

    start: np.ndarray
    goal: np.ndarray
    duration: np.ndarray
    time_scale: np.ndarray
    final_error: np.ndarray
    peak_vel: np.ndarray
    peak_acc: np.ndarray
    within_limits: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    pos_min: np.ndarray | None = None
    pos_max: np.ndarray | None = None
    breaks: dict[int, str] = field(default_factory=dict)

    @property
    def n_runs(self) -> int:
        return int(self.goal.shape[0])

    @property
    def broken(self) -> int:
        return int((~self.within_limits).sum())


def empty_runs(n_runs: int, n_points: int) -> Runs:
    """Rows to fill in (:func:`fill_runs`)."""
    return Runs(
        start=np.empty((n_runs, n_points)),
        goal=np.empty((n_runs, n_points)),
        duration=np.empty(n_runs),
        time_scale=np.ones(n_runs),
        final_error=np.empty(n_runs),
        peak_vel=np.empty((n_runs, n_points)),
        peak_acc=np.empty((n_runs, n_points)),
        within_limits=np.ones(n_runs, dtype=bool),
    )


def fill_peaks(runs: Runs, sel: np.ndarray, got: Mapping[str, np.ndarray]) -> np.ndarray:
    """Rows ``sel`` of ``runs`` from a kind's fast summary (``Kind.peaks``); per run the
    refinement its peaks still need (:meth:`~dmpctl.core.batch.Envelope.oversampling`)."""
    runs.start[sel] = got["start"]
    runs.final_error[sel] = got["final_error"]
    return set_peaks(runs, sel, got["vel"], got["acc"])


def set_peaks(runs: Runs, sel: np.ndarray, vel: Envelope, acc: Envelope) -> np.ndarray:
    """Peaks of rows ``sel`` from the envelopes of their v and a; the refinement they need."""
    runs.peak_vel[sel] = vel.peak
    runs.peak_acc[sel] = acc.peak
    return np.maximum(vel.oversampling(), acc.oversampling())


def fill_runs(runs: Runs, sel: np.ndarray, b: BatchRollout, clearance=None) -> np.ndarray:
    """Rows ``sel`` of ``runs`` from the batch ``b`` (one run per row of ``sel``); per run
    the refinement its peaks still need.

    A batch whose runs last differently (a parameterized primitive's, by their
    queries) gives each run's duration as ``info["movement_duration"]``.
    """
    path = b.path
    runs.start[sel] = path.x[:, 0]
    if runs.pos_min is None:
        runs.pos_min, runs.pos_max = (
            np.full_like(runs.start, np.nan),
            np.full_like(runs.start, np.nan),
        )
    runs.pos_min[sel], runs.pos_max[sel] = extremes(path.x, axis=1)
    if b.goals is None:
        runs.final_error[sel] = np.nan
    else:
        runs.final_error[sel] = np.abs(path.x[:, -1] - b.goals).max(axis=1)
    columns = dict(b.info)
    if "movement_duration" in columns:  # a kind whose runs' durations differ by goal
        runs.duration[sel] = columns.pop("movement_duration")
    if clearance is not None:
        columns["min_clearance"] = clearance
    for key, values in columns.items():
        runs.extra.setdefault(key, np.full(runs.n_runs, np.nan))[sel] = values
    return set_peaks(runs, sel, envelope(path.v, axis=1), envelope(path.a, axis=1))


def fit_to_limits(runs: Runs, limits: Limits, fit: bool) -> None:
    """Judge every run against ``limits``; with ``fit``, stretch those that break one."""
    if fit and limits.active:
        k = limits.scale_needed(runs.peak_vel, runs.peak_acc)
        k = np.where(k > 1.0, k * (1 + FIT_MARGIN), 1.0)
        runs.duration = runs.duration * k
        runs.time_scale = runs.time_scale * k
        runs.peak_vel = runs.peak_vel / k[:, None]
        runs.peak_acc = runs.peak_acc / (k * k)[:, None]
    runs.within_limits = limits.held(runs.peak_vel, runs.peak_acc)
    if limits.bounded and runs.pos_min is not None:
        runs.within_limits &= limits.positions_held(runs.pos_min, runs.pos_max)


def summary_header(prim: Primitive, extra: tuple[str, ...] = ()) -> list[str]:
    """The columns of the per-run summary CSV."""
    p = prim.point_names
    return (
        ["run"]
        + [f"start_{n}" for n in p]
        + [f"goal_{n}" for n in p]
        + ["duration", "final_error"]
        + [f"peak_vel_{n}" for n in p]
        + [f"peak_acc_{n}" for n in p]
        + list(extra)
        + ["within_limits"]
    )
