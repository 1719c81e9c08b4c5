"""Rolled-out poses: position and orientation with their derivatives over time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core import quaternion as Q
from dmpctl.core.cartesian.coordinates import POSE_NAMES, POSITION_NAMES
from dmpctl.core.trajectory import BatchTrajectory, Trajectory


def _pose_columns(pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, v, a of ``pose`` (a single or batch pose trajectory) over x y z qw qx qy qz."""
    dq, ddq = Q.quaternion_derivatives(
        pose.orientation, pose.angular_velocity, pose.angular_acceleration
    )
    return (
        np.concatenate([pose.position, pose.orientation], axis=-1),
        np.concatenate([pose.velocity, dq], axis=-1),
        np.concatenate([pose.acceleration, ddq], axis=-1),
    )


@dataclass(frozen=True)
class _PoseSamples:
    """The fields of a single or batch pose trajectory (see :class:`PoseTrajectory`)."""

    t: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    acceleration: np.ndarray
    angular_acceleration: np.ndarray

    @property
    def n_steps(self) -> int:
        return self.t.shape[0]


@dataclass(frozen=True)
class PoseTrajectory(_PoseSamples):
    """One Cartesian rollout.

    Parameters
    ----------
    t : array, shape (n_steps,)
        Seconds from the start.
    position, velocity, acceleration : array, shape (n_steps, 3)
        Position (m), velocity (per s), acceleration (per s^2).
    orientation : array, shape (n_steps, 4)
        Unit quaternions w, x, y, z, continuous in sign.
    angular_velocity, angular_acceleration : array, shape (n_steps, 3)
        World frame, rad/s and rad/s^2 (``dq/dt = 1/2 omega q``).
    """

    def to_trajectory(self) -> Trajectory:
        """As a :class:`Trajectory` with dims x, y, z, qw, qx, qy, qz (CSV output).

        The quaternion columns' velocities and accelerations are ``dq/dt = 1/2 omega q`` and
        ``d2q/dt2 = 1/2 (alpha q + omega dq/dt)``.
        """
        return Trajectory(self.t, *_pose_columns(self), POSE_NAMES)

    def path(self) -> Trajectory:
        """The position alone, a :class:`Trajectory` over x, y, z."""
        return Trajectory(self.t, self.position, self.velocity, self.acceleration, POSITION_NAMES)


@dataclass(frozen=True)
class PoseBatchTrajectory(_PoseSamples):
    """Many Cartesian rollouts on one time grid: the fields of :class:`PoseTrajectory` with a
    leading run axis, e.g. ``position (n_runs, n_steps, 3)``, ``orientation (n_runs, n_steps,
    4)``; ``t (n_steps,)``."""

    @property
    def n_runs(self) -> int:
        return self.position.shape[0]

    def run(self, i: int) -> PoseTrajectory:
        """Run ``i`` as a :class:`PoseTrajectory`."""
        return PoseTrajectory(
            self.t,
            self.position[i],
            self.orientation[i],
            self.velocity[i],
            self.angular_velocity[i],
            self.acceleration[i],
            self.angular_acceleration[i],
        )

    def to_trajectory(self) -> BatchTrajectory:
        """As a :class:`BatchTrajectory` over x y z qw qx qy qz, shape (n_runs, n_steps, 7)."""
        return BatchTrajectory(self.t, *_pose_columns(self), POSE_NAMES)

    def path(self) -> BatchTrajectory:
        """The positions alone, a :class:`BatchTrajectory` over x, y, z."""
        return BatchTrajectory(
            self.t, self.position, self.velocity, self.acceleration, POSITION_NAMES
        )
