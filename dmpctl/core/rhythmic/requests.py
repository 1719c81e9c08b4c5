"""The primitive interface's rollout requests, read as rhythmic rollouts.

A rhythmic primitive's goal is its anchor g, the centre of the oscillation (a request's
``goal`` or the ``anchor`` option). It runs for the request's ``duration`` or for ``cycles``
periods (default: the demonstration's cycles; :func:`movement_duration`), sampled on the
request's ``grid`` if given (the oscillation goes on to its end), at the period

    T = (the ``period`` option, else the learned T) * time_scale,

with the amplitude ``r = amplitude * r0`` (the option is a factor on the learned r0).

Hand-over from a task's previous step (``state`` = x_h, v_h): the rollout starts at x_h
with velocity v_h. Without an anchor the anchor is shifted so that the limit cycle begins
where the previous step ended,

    g = x_h - r L(0),

with ``L(0)`` the unit limit cycle at phase 0; with an anchor the motion converges onto the
cycle about that anchor (:mod:`dmpctl.core.rhythmic.rollout`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from dmpctl.core.primitive import BatchRequest, BatchRollout, Rollout, RolloutRequest
from dmpctl.core.rhythmic.rollout import scaled_amplitudes, states, timing
from dmpctl.core.rhythmic.system import RhythmicSystem
from dmpctl.core.timegrid import check_grid
from dmpctl.core.trajectory import BatchTrajectory, Trajectory
from dmpctl.core.validation import check_batch, check_parameter, check_vector
from dmpctl.errors import UsageError


def _positive(value: Any, what: str) -> float | None:
    """``value`` as a positive finite float (None stays None); UsageError names ``what``."""
    if value is None:
        return None
    if isinstance(value, str | bytes | bool):  # float() would take "2" and True
        raise UsageError(f"{what} must be a number, got {value!r}")
    return check_parameter(value, what)


def _refuse_couplings(couplings: tuple[Any, ...]) -> None:
    if couplings:
        raise UsageError("coupling terms (obstacle avoidance) do not apply to rhythmic primitives")


def _period(dmp: RhythmicSystem, request: RolloutRequest | BatchRequest) -> float:
    """The period of ``request``: the ``period`` option (else the learned one) times time_scale."""
    given = _positive(request.options.get("period"), "period")
    return (dmp.period if given is None else given) * _positive(request.time_scale, "time_scale")


def movement_duration(dmp: RhythmicSystem, request: RolloutRequest | BatchRequest) -> float:
    """Seconds of the movement ``request`` asks for: its duration, or its cycles (default:
    the demonstration's) times its period."""
    duration, cycles = request.duration, request.options.get("cycles")
    if duration is not None and cycles is not None:
        raise UsageError("give duration or cycles, not both")
    if duration is not None:
        return _positive(duration, "duration")
    n_cycles = _positive(cycles, "cycles")
    return (dmp.cycles if n_cycles is None else n_cycles) * _period(dmp, request)


def _timing(
    dmp: RhythmicSystem, request: RolloutRequest | BatchRequest, grid=None
) -> tuple[float, np.ndarray]:
    """The period used and the time grid (n_steps,) of ``request`` (``grid`` if given)."""
    duration = movement_duration(dmp, request)
    period = _period(dmp, request)
    if grid is not None:
        return period, check_grid(grid)
    dt, t_end = _positive(request.dt, "dt"), _positive(request.t_end, "t_end")
    return timing(dmp, duration, None, period, dt, t_end)


def _amplitudes(dmp: RhythmicSystem, value: Any, per_run: bool) -> np.ndarray:
    """``amplitude * r0`` (1 or n_runs, n_dims) for the ``amplitude`` option: None (1), one
    value, one per dimension (n_dims,), or for a batch one row per run, (n_runs, n_dims) or
    (n_runs, 1)."""
    if value is None:
        return scaled_amplitudes(dmp, None, "amplitude")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise UsageError(f"amplitude must be numbers, got {value!r}") from None
    n = dmp.n_dims
    if a.ndim <= 1:
        a = a.reshape(-1)
        if a.size not in (1, n):
            raise UsageError(f"amplitude: 1 or {n} values, got {a.size}")
    elif not (per_run and a.ndim == 2 and a.shape[0] >= 1 and a.shape[1] in (1, n)):
        per = f", or a row of 1 or {n} per run" if per_run else ""
        raise UsageError(f"amplitude: 1 or {n} values{per}, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise UsageError("amplitude must be finite")
    if (a < 0).any():
        raise UsageError("amplitude must not be negative")
    if a.ndim == 2:
        return scaled_amplitudes(dmp, np.broadcast_to(a, (a.shape[0], n)), "amplitude")
    return scaled_amplitudes(dmp, float(a[0]) if a.size == 1 else a, "amplitude")


def _anchor(goal: Any, options: Mapping[str, Any], goal_name: str) -> tuple[Any, str]:
    """The anchor asked for (None: the learned one) and what it was called."""
    anchor = options.get("anchor")
    if goal is not None and anchor is not None:
        raise UsageError(
            f"give {goal_name} or anchor, not both (a rhythmic primitive's goal is its anchor)"
        )
    return (goal, goal_name) if goal is not None else (anchor, "anchor")


def rollout_request(dmp: RhythmicSystem, request: RolloutRequest) -> Rollout:
    """One rollout as ``request`` asks (see the module docstring); info holds the period
    used and the anchor (by dimension name)."""
    _refuse_couplings(request.couplings)
    n = dmp.n_dims
    x0, v0, what = request.start, request.v0, ("start", "v0")
    if request.state is not None:
        if x0 is not None or v0 is not None:
            raise UsageError("give a state or a start and v0, not both")
        x0, v0, what = request.state.x, request.state.v, ("state.x", "state.v")
    x0 = None if x0 is None else check_vector(x0, n, what[0])[None]
    v0 = None if v0 is None else check_vector(v0, n, what[1])[None]
    amps = _amplitudes(dmp, request.options.get("amplitude"), per_run=False)
    anchor, name = _anchor(request.goal, request.options, "goal")
    if anchor is not None:
        anchors = check_vector(anchor, n, name)[None]
    elif request.state is not None:
        anchors = x0 - amps * dmp.cycle_table()[0, 0]  # the cycle begins at the hand-over
    else:
        anchors = dmp.anchor[None]
    period, t = _timing(dmp, request, request.grid)
    st = states(dmp, t, period, 0.0, anchors, amps, x0, v0)
    if request.state is not None:
        # The closed form meets the start only to rounding (v0 passes through 1/tau * tau):
        # a hand-over is continuous bit for bit.
        st[0, 0, 0], st[1, 0, 0] = x0[0], v0[0]
    traj = Trajectory(t, st[0, 0], st[1, 0], st[2, 0], dmp.names)
    info = {
        "period": float(period),
        "anchor": dict(zip(dmp.names, anchors[0].tolist(), strict=True)),
    }
    return Rollout(traj, path=traj, goal=None, info=info)


def rollout_batch_request(dmp: RhythmicSystem, request: BatchRequest) -> BatchRollout:
    """Many rollouts: per-run starts (at rest) and anchors (``goals``), the amplitude shared
    or per run, everything else shared. A run does not depend on the others, bit for bit."""
    _refuse_couplings(request.couplings)
    n = dmp.n_dims
    anchor, name = _anchor(request.goals, request.options, "goals")
    anchors = dmp.anchor[None] if anchor is None else check_batch(anchor, n, name)
    amps = _amplitudes(dmp, request.options.get("amplitude"), per_run=True)
    x0 = None if request.starts is None else check_batch(request.starts, n, "starts")
    sizes = {a.shape[0] for a in (anchors, amps, x0) if a is not None and a.shape[0] != 1}
    if len(sizes) > 1:
        raise UsageError(
            f"starts, goals and amplitude have different numbers of runs: {sorted(sizes)}"
        )
    R = sizes.pop() if sizes else 1
    anchors = np.broadcast_to(anchors, (R, n))
    amps = np.broadcast_to(amps, (R, n))
    x0 = None if x0 is None else np.broadcast_to(x0, (R, n))
    period, t = _timing(dmp, request)
    st = states(dmp, t, period, 0.0, anchors, amps, x0, None)
    traj = BatchTrajectory(t, st[0], st[1], st[2], dmp.names)
    return BatchRollout(traj, path=traj, goals=None, info={})
