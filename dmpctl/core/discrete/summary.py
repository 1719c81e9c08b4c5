"""The discrete kind's fast path for summaries (``Kind.peaks``): peaks without positions.

For a parameter study only a few numbers per run matter: the final error and the
peak speed and acceleration per dimension (the one summarizer,
:mod:`dmpctl.jobs.summary`, judges them against limits). The runs of one timing
share one set of responses (:func:`dmpctl.core.discrete.rollout.responses`) and
are processed in chunks, so memory stays bounded for any number of runs. The
arithmetic is that of :func:`~dmpctl.core.discrete.rollout.rollout_batch`, so
the numbers are the same bits as rolling every run out.
"""

from __future__ import annotations

import numpy as np

from dmpctl.core.batch import Envelope, envelope
from dmpctl.core.discrete.rollout import responses
from dmpctl.core.timegrid import time_grid
from dmpctl.core.validation import check_batch
from dmpctl.errors import DataError, UsageError


def batch_peaks(dmp, request, chunk: int = 64) -> dict | None:
    """The discrete kind's fast summary of a :class:`~dmpctl.core.primitive.BatchRequest`.

    ``{"start", "vel", "acc", "final_error"}`` per run (``vel``, ``acc``: the
    :func:`~dmpctl.core.batch.envelope` of each), without rolling every position
    out: velocity and acceleration over time, the position only at the end, with
    the arithmetic of :meth:`DMP.rollout_batch` (one set of responses shared by
    every run, the same bits as rolling out and taking the envelopes). None when
    the request needs a real rollout (coupling terms, an end time past the
    movement). ``chunk``: runs at once (memory: about chunk x n_steps x n_dims floats).
    """
    if request.couplings or request.t_end is not None:
        return None
    d = dmp.n_dims
    goals = check_batch(request.goals, d, "goals")
    starts = dmp.x0[None] if request.starts is None else check_batch(request.starts, d, "starts")
    starts = np.broadcast_to(starts, goals.shape) if starts.shape[0] == 1 else starts
    if starts.shape != goals.shape:
        raise UsageError(
            f"{starts.shape[0]} starts for {goals.shape[0]} goals: give one start or one per goal"
        )
    T = dmp.duration_of(request.duration, request.time_scale)
    t = time_grid(T, dmp.dt if request.dt is None else float(request.dt))
    with np.errstate(over="ignore", invalid="ignore"):  # overflow: one error below
        out = _peaks(responses(dmp, float(T), t), starts, goals, dmp.v0 * (dmp.tau / T), chunk)
    for key, quantity in (("vel", "velocity"), ("acc", "acceleration")):
        _check_finite_peaks(out[key].peak, quantity)
    _check_finite_peaks(out["final_error"], "position")
    return out


def _peaks(resp, starts: np.ndarray, goals: np.ndarray, v0: np.ndarray, chunk: int) -> dict:
    """Time is the last axis here (runs, dims, steps), so that the envelopes' passes and
    reductions run along contiguous memory; the sums are those of ``rollout_batch``."""
    R, d = goals.shape
    final = np.empty(R)
    bounds = {k: [np.empty((R, d)) for _ in range(3)] for k in (1, 2)}  # lower, upper, slack
    one_start = bool((starts == starts[0]).all())
    goal_t = {k: np.ascontiguousarray(resp.goal[k].T) for k in (1, 2)}  # (d, n)
    shared = {k: np.ascontiguousarray(resp.constant(k, starts[0], v0).T) for k in (1, 2)}
    buf = np.empty((min(chunk, R), d, resp.goal.shape[1]))
    for lo in range(0, R, chunk):
        sel = slice(lo, min(R, lo + chunk))
        g, x0 = goals[sel][:, :, None], starts[sel][:, None, :]
        b = buf[: g.shape[0]]
        for k in (1, 2):
            np.multiply(g, goal_t[k], out=b)
            b += shared[k] if one_start else np.swapaxes(resp.constant(k, x0, v0), 1, 2)
            e = envelope(b, axis=2)
            for whole, part in zip(bounds[k], (e.lower, e.upper, e.slack), strict=True):
                whole[sel] = part
        x_end = goals[sel] * resp.goal[0, -1]
        x_end += starts[sel] * resp.start[0, -1] + resp.free[0, -1] + v0 * resp.vel0[0, -1]
        final[sel] = np.abs(x_end - goals[sel]).max(axis=1)
    vel, acc = (Envelope(*bounds[k]) for k in (1, 2))
    return {"start": np.array(starts), "vel": vel, "acc": acc, "final_error": final}


def _check_finite_peaks(a: np.ndarray, quantity: str) -> None:
    """As :func:`~dmpctl.core.validation.check_finite_rollout` for a summary's column."""
    bad = ~np.isfinite(a)
    if bad.any():
        run = int(np.argwhere(bad)[0][0])
        raise DataError(
            f"the rollout overflows: its {quantity} is not finite (run {run}); "
            "the start, goal or weights are too large"
        )
