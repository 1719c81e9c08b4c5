"""Exact rollout of a Cartesian DMP, single and batched, to new goal poses.

The internal 6-D discrete DMP (position and ``e = 2 log(q g*)``) is rolled out exactly
(:mod:`dmpctl.core.discrete.rollout`) and mapped back to poses
(:func:`dmpctl.core.cartesian.coordinates.pose_states`). For a new goal orientation the
sign of ``g`` sets the winding (:func:`orient_goal`).
"""

from __future__ import annotations

import numpy as np

from dmpctl.core import quaternion as Q
from dmpctl.core.cartesian.coordinates import MAX_TURN, pose_states, rotation_state
from dmpctl.core.cartesian.model import CartesianModel
from dmpctl.core.cartesian.relative import MIN_TURN, check_orientation, relative_dmp, turn_map
from dmpctl.core.cartesian.trajectory import PoseBatchTrajectory, PoseTrajectory
from dmpctl.core.discrete.rollout import rollout, rollout_batch
from dmpctl.core.trajectory import BatchTrajectory
from dmpctl.core.validation import check_batch, check_positive, check_vector
from dmpctl.errors import DataError, UsageError

WINDINGS = ("learned", "shortest")


def check_quaternions(q, what: str) -> np.ndarray:
    """``q`` (4,) or (n_runs, 4) as unit quaternions (n_runs, 4); UsageError if it cannot be."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[1] != 4:
        raise UsageError(f"{what} must have shape (4,) or (n_runs, 4) (w, x, y, z), got {q.shape}")
    try:
        return Q.qnormalize(q, what)
    except DataError as e:
        raise UsageError(str(e)) from None


def orient_goal(
    dmp: CartesianModel, q0: np.ndarray, q_goal: np.ndarray, winding: str
) -> np.ndarray:
    """The sign of each goal ``q_goal (R, 4)`` to use from starts ``q0 (R, 4)``.

    The start-to-goal rotation ``p = q_goal q0*`` can be taken the short way (at most 180
    degrees) or the long way round (the other sign of p, 360 degrees minus that, about the
    opposite axis).

    * ``"shortest"``: always the short way.
    * ``"learned"`` (default): the long way only when it is within 90 degrees of the
      learned start-to-goal rotation (quaternion dot product >= cos 45 degrees) and turns by
      at most :data:`MAX_TURN`; otherwise the short way. A demonstrated turn of 200 degrees
      thus generalizes to a goal 10 degrees further as a turn of 210 degrees, not -150, while
      a goal at the start stays where it is (not a full turn).
    """
    if winding not in WINDINGS:
        raise UsageError(f"unknown winding {winding!r} (known: {', '.join(WINDINGS)})")
    p = Q.qmul(q_goal, Q.qconj(q0))
    sign = np.where(p[:, 0] < 0, -1.0, 1.0)  # makes p the short way (w >= 0)
    if winding == "learned":
        long_way = -sign[:, None] * p
        ref = Q.qmul(dmp.q_goal, Q.qconj(dmp.q0))
        turn = 2.0 * np.arctan2(np.linalg.norm(long_way[:, 1:], axis=1), long_way[:, 0])
        use_long = (long_way @ ref >= np.cos(np.pi / 4)) & (turn <= MAX_TURN)
        sign = np.where(use_long, -sign, sign)
    return sign[:, None] * q_goal


def rollout_cartesian(
    dmp: CartesianModel,
    *,
    x0=None,
    goal=None,
    q0=None,
    q_goal=None,
    duration: float | None = None,
    dt: float | None = None,
    v0=None,
    omega0=None,
    t_end: float | None = None,
    winding: str = "learned",
    grid=None,
    orientation: str | None = None,
) -> PoseTrajectory:
    """Roll out a Cartesian DMP exactly, to a new goal pose if given.

    Parameters
    ----------
    dmp : CartesianModel (a CartesianDMP)
    x0, goal : array, shape (3,), optional
        Start and goal position; default the learned ones.
    q0, q_goal : array, shape (4,), optional
        Start and goal orientation (w, x, y, z; normalized here; the goal's sign is chosen
        by ``winding``); default the learned ones.
    duration : float, optional
        The time constant tau, seconds (default: the demonstration's duration). Position and
        orientation are stretched together.
    dt : float, optional
        Output step, seconds (default: the demonstration's; adjusted to land on the duration).
    v0, omega0 : array, shape (3,), optional
        Initial linear and angular (world frame) velocity per second; default the learned
        ones scaled by learned duration / duration.
    t_end : float, optional
        Roll out until this time (default: the duration).
    winding : {"learned", "shortest"}
        How a new goal orientation is reached (see :func:`orient_goal`).
    grid : array, shape (n_steps,), optional
        Sample exactly at these uniformly spaced times from 0 (a task's grid) instead;
        ``dt`` and ``t_end`` are then not used.
    orientation : {"relative", "absolute"}, optional
        How a new start or goal orientation is reached
        (:mod:`dmpctl.core.cartesian.relative`): the demonstrated turn rotated and scaled
        onto the new one, or the forcing term as learned. Default: relative (absolute
        for ijspeert and version-1 primitives).

    Returns
    -------
    PoseTrajectory
        ``q(t) = exp(e(t) / 2) g`` with e from the 6-D exact rollout: unit-norm to rounding,
        continuous in sign, at the goal orientation when the phase has decayed.
    """
    d = dmp.dmp
    mode = check_orientation(orientation, d)
    x0 = d.x0[:3] if x0 is None else check_vector(x0, 3, "start")
    goal = d.goal[:3] if goal is None else check_vector(goal, 3, "goal")
    duration = d.tau if duration is None else check_positive(duration, "duration")
    scale = d.tau / duration
    v0 = d.v0[:3] * scale if v0 is None else check_vector(v0, 3, "v0")
    if q0 is None and q_goal is None and omega0 is None:
        e0, de0, g = d.x0[3:], d.v0[3:] * scale, dmp.q_goal
    else:
        qs = dmp.q0[None] if q0 is None else check_quaternions(q0, "start orientation")
        qg = dmp.q_goal[None] if q_goal is None else check_quaternions(q_goal, "goal orientation")
        if qs.shape[0] != 1 or qg.shape[0] != 1:
            raise UsageError("rollout_cartesian takes one start and one goal orientation")
        g = orient_goal(dmp, qs, qg, winding)[0]
        w0 = dmp.omega0 * scale if omega0 is None else check_vector(omega0, 3, "omega0")
        e0, de0 = rotation_state(qs[0], w0, g)
        if mode == "relative" and np.linalg.norm(d.x0[3:]) >= MIN_TURN:
            S = turn_map(d.x0[3:], e0)
            if omega0 is None:  # the learned initial rate, mapped with the turn
                de0 = S @ (d.v0[3:] * scale)
            d = relative_dmp(d, S)
    tr = rollout(
        d,
        x0=np.concatenate([x0, e0]),
        goal=np.concatenate([goal, np.zeros(3)]),
        duration=duration,
        dt=dt,
        v0=np.concatenate([v0, de0]),
        t_end=t_end,
        grid=grid,
    )
    q, omega, alpha = pose_states(tr.x[:, 3:], tr.v[:, 3:], tr.a[:, 3:], g)
    return PoseTrajectory(tr.t, tr.x[:, :3], q, tr.v[:, :3], omega, tr.a[:, :3], alpha)


def rollout_cartesian_batch(
    dmp: CartesianModel,
    *,
    x0=None,
    goals=None,
    q0=None,
    q_goals=None,
    duration: float | None = None,
    dt: float | None = None,
    v0=None,
    omega0=None,
    t_end: float | None = None,
    winding: str = "learned",
    orientation: str | None = None,
) -> PoseBatchTrajectory:
    """Many Cartesian rollouts at one duration, vectorized (see :func:`rollout_cartesian`).

    Parameters
    ----------
    x0, goals, v0, omega0 : array, shape (n_runs, 3) or (3,), optional
        Per-run start and goal positions and initial velocities; a (3,) vector is shared.
    q0, q_goals : array, shape (n_runs, 4) or (4,), optional
        Per-run start and goal orientations (w, x, y, z).
    duration, dt, t_end, winding, orientation
        As in :func:`rollout_cartesian`.

    Returns
    -------
    PoseBatchTrajectory
    """
    d = dmp.dmp
    duration = d.tau if duration is None else check_positive(duration, "duration")
    scale = d.tau / duration
    x0 = d.x0[None, :3] if x0 is None else check_batch(x0, 3, "starts")
    goals = d.goal[None, :3] if goals is None else check_batch(goals, 3, "goals")
    v0 = (d.v0[:3] * scale)[None] if v0 is None else check_batch(v0, 3, "v0")
    w0 = (dmp.omega0 * scale)[None] if omega0 is None else check_batch(omega0, 3, "omega0")
    qs = dmp.q0[None] if q0 is None else check_quaternions(q0, "start orientations")
    qg = dmp.q_goal[None] if q_goals is None else check_quaternions(q_goals, "goal orientations")
    arrays = (x0, goals, v0, w0, qs, qg)
    runs = {a.shape[0] for a in arrays if a.shape[0] != 1}
    if len(runs) > 1:
        raise UsageError(
            "starts, goals, orientations and velocities have different numbers of runs: "
            + ", ".join(str(a.shape[0]) for a in arrays)
        )
    R = runs.pop() if runs else 1
    x0, goals, v0, w0, qs, qg = (np.broadcast_to(a, (R, a.shape[1])) for a in arrays)
    g = orient_goal(dmp, qs, qg, winding)
    e0, de0 = rotation_state(qs, w0, g)
    mode = check_orientation(orientation, d)
    relative = mode == "relative" and np.linalg.norm(d.x0[3:]) >= MIN_TURN
    relative &= not (q0 is None and q_goals is None and omega0 is None)
    S = turn_map(d.x0[3:], e0) if relative else None
    if relative and omega0 is None:
        de0 = S @ (d.v0[3:] * scale)
    batch = {
        "x0": np.concatenate([x0, e0], axis=1),
        "goals": np.concatenate([goals, np.zeros_like(goals)], axis=1),
        "v0": np.concatenate([v0, de0], axis=1),
    }
    shared = {"duration": duration, "dt": dt, "t_end": t_end}
    if S is None or (S == S[0]).all():
        d = d if S is None else relative_dmp(d, S[0])
        tr = rollout_batch(d, **batch, **shared)
    else:  # a turn of its own for every run
        runs = [
            rollout_batch(
                relative_dmp(d, S[i]), **{k: v[i : i + 1] for k, v in batch.items()}, **shared
            )
            for i in range(R)
        ]
        stack = [np.concatenate([getattr(r, k) for r in runs]) for k in ("x", "v", "a")]
        tr = BatchTrajectory(runs[0].t, *stack, d.names)
    q, omega, alpha = pose_states(tr.x[..., 3:], tr.v[..., 3:], tr.a[..., 3:], g[:, None, :])
    return PoseBatchTrajectory(tr.t, tr.x[..., :3], q, tr.v[..., :3], omega, tr.a[..., :3], alpha)
