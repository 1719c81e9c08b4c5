"""The Cartesian kind's primitive: :class:`CartesianDMP` answers the requests of
:mod:`dmpctl.core.primitive`.

Starts, goals and velocities are positions (``point_names`` x, y, z); the orientation
travels in the options ``start_quat`` and ``goal_quat`` and in a hand-over state, whose
quaternion columns hold q and dq/dt (the angular velocity is ``omega = 2 vec(dq/dt q*)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from dmpctl.core import quaternion as Q
from dmpctl.core.cartesian.coordinates import POSE_NAMES
from dmpctl.core.cartesian.model import CartesianModel
from dmpctl.core.cartesian.options import ROLLOUT_OPTIONS
from dmpctl.core.cartesian.quality import cartesian_reproduction_error
from dmpctl.core.cartesian.rollout import rollout_cartesian, rollout_cartesian_batch
from dmpctl.core.options import RolloutOption
from dmpctl.core.primitive import (
    BatchRequest,
    BatchRollout,
    Rollout,
    RolloutRequest,
    State,
    check_options,
    state_at,
)
from dmpctl.core.trajectory import Trajectory
from dmpctl.core.validation import check_batch, check_positive, check_vector, finite_rollout
from dmpctl.errors import DataError, UsageError

#: The keys of :meth:`CartesianDMP.quality`: the position's errors, then the angle's (rad).
QUALITY_KEYS = ("rmse", "max_error", "final_error", "angle_rmse", "angle_max_error")


@dataclass(frozen=True)
class CartesianDMP(CartesianModel):
    """A Cartesian DMP (:class:`CartesianModel`) as a :class:`dmpctl.core.primitive.Primitive`.

    ``names`` are x y z qw qx qy qz; starts, goals and velocities are positions (x y z);
    ``duration`` is the demonstration's (the time constant tau).
    """

    kind: ClassVar[str] = "cartesian"
    rollout_options: ClassVar[tuple[RolloutOption, ...]] = ROLLOUT_OPTIONS

    @finite_rollout
    def rollout(self, request: RolloutRequest) -> Rollout:
        """One rollout (:func:`~dmpctl.core.cartesian.rollout.rollout_cartesian`).

        ``info`` holds ``final_angle_error`` (rad, to the goal orientation asked for),
        ``peak_angular_vel`` and ``peak_angular_acc`` (norms of omega and its rate).
        """
        start_q, goal_q = self._parse_options(request)
        start, v0, omega0 = request.start, request.v0, None
        if request.state is not None:
            if start is not None or v0 is not None or start_q is not None:
                raise UsageError("a start state excludes start, v0 and start_quat")
            start, start_q, v0, omega0 = _pose_state(request.state)
        goal = self.goal if request.goal is None else check_vector(request.goal, 3, "goal")
        pose = rollout_cartesian(
            self,
            x0=start,
            goal=request.goal,
            q0=start_q,
            q_goal=goal_q,
            duration=self._duration(request.duration, request.time_scale),
            dt=request.dt,
            v0=v0,
            omega0=omega0,
            t_end=request.t_end,
            grid=request.grid,
            orientation=request.options.get("orientation"),
        )
        target = self.q_goal if goal_q is None else goal_q
        info = {
            "final_angle_error": float(Q.qdist(pose.orientation[-1], target)),
            "peak_angular_vel": float(np.linalg.norm(pose.angular_velocity, axis=1).max()),
            "peak_angular_acc": float(np.linalg.norm(pose.angular_acceleration, axis=1).max()),
        }
        at = POSE_NAMES.index("qw")
        traj = pose.to_trajectory()
        return Rollout(traj, pose.path(), goal, pose.orientation, info, orientation_at=at)

    @finite_rollout
    def rollout_batch(self, request: BatchRequest) -> BatchRollout:
        """Many rollouts (:func:`~dmpctl.core.cartesian.rollout.rollout_cartesian_batch`):
        per-run start and goal positions, one start and goal orientation for all.

        ``info`` holds the per-run (n_runs,) entries of :meth:`rollout`'s.
        """
        start_q, goal_q = self._parse_options(request)
        pose = rollout_cartesian_batch(
            self,
            x0=request.starts,
            goals=request.goals,
            q0=start_q,
            q_goals=goal_q,
            duration=self._duration(request.duration, request.time_scale),
            dt=request.dt,
            t_end=request.t_end,
            orientation=request.options.get("orientation"),
        )
        goals = self.goal if request.goals is None else check_batch(request.goals, 3, "goals")
        goals = np.array(np.broadcast_to(goals, (pose.n_runs, 3)))
        target = self.q_goal if goal_q is None else goal_q
        info = {
            "final_angle_error": Q.qdist(pose.orientation[:, -1], target),
            "peak_angular_vel": np.linalg.norm(pose.angular_velocity, axis=-1).max(axis=1),
            "peak_angular_acc": np.linalg.norm(pose.angular_acceleration, axis=-1).max(axis=1),
        }
        return BatchRollout(pose.to_trajectory(), pose.path(), goals, pose.orientation, info)

    def movement_duration(self, request: RolloutRequest) -> float:
        """The requested duration, or the learned one times ``time_scale``."""
        return self._duration(request.duration, request.time_scale)

    def handover(self, traj: Trajectory, k: int) -> State:
        """The pose and its rate at sample ``k`` of ``traj`` (x y z qw qx qy qz columns)."""
        return state_at(traj, k)

    def quality(self, demo) -> dict[str, float]:
        """Position errors (``rmse``, ``max_error``, ``final_error``) and angle errors (rad)."""
        q = cartesian_reproduction_error(self, demo).to_dict()
        return {k: q[k] for k in QUALITY_KEYS}

    def listing(self) -> dict[str, Any]:
        return {"duration": self.tau}

    def _parse_options(self, request: RolloutRequest | BatchRequest):
        """The options' start and goal orientations (unit, (4,), or None); refuses the rest."""
        check_options(self, request.options)
        if request.couplings:
            raise UsageError(
                "coupling terms (obstacle avoidance) do not apply to cartesian primitives"
            )
        return _quaternion(request.options, "start_quat"), _quaternion(request.options, "goal_quat")

    def _duration(self, duration: float | None, time_scale: float) -> float:
        if duration is not None:
            return duration
        return self.tau * check_positive(time_scale, "time_scale")


def _quaternion(options: Mapping[str, Any], name: str) -> np.ndarray | None:
    """``options[name]`` as a unit quaternion (4,) w, x, y, z, or None if not given."""
    value = options.get(name)
    if value is None:
        return None
    try:
        q = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be 4 numbers (w, x, y, z), got {value!r}") from None
    if q.shape != (4,):
        raise UsageError(f"{name}: expected 4 values (w, x, y, z), got {q.size}")
    if not np.isfinite(q).all():
        raise UsageError(f"{name} contains NaN or inf")
    n = np.linalg.norm(q)
    if n == 0:
        raise UsageError(f"{name}: the zero quaternion is not a rotation")
    return q / n


def _pose_state(state: State):
    """Start position, orientation, velocity and angular velocity of a pose state.

    ``state.x`` is (x, y, z, qw, qx, qy, qz), ``state.v`` its time derivative; the angular
    velocity is ``omega = 2 vec(dq/dt q*)`` (world frame) for the normalized q.
    """
    try:
        x = check_vector(state.x, 7, "state.x")
        v = check_vector(state.v, 7, "state.v")
        q = Q.qnormalize(x[3:], "state orientation")
    except DataError as e:
        raise UsageError(str(e)) from None
    return x[:3], q, v[:3], Q.angular_velocity_from_rate(q, v[3:])
