"""How well a Cartesian DMP reproduces a pose demonstration."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core import quaternion as Q
from dmpctl.core.cartesian.demo import pose_demo, rotation_demo
from dmpctl.core.cartesian.model import CartesianModel
from dmpctl.core.cartesian.rollout import rollout_cartesian
from dmpctl.core.demo import Demo


@dataclass(frozen=True)
class CartesianFitQuality:
    """Errors of the rollout at a demo's own start, goal, duration and grid.

    Position errors in the demo's position unit (Euclidean distance per sample), angle
    errors in radians (:func:`dmpctl.core.quaternion.qdist`). ``rmse``, ``max_error`` and
    ``final_error`` are the position ones, so the record has the keys of
    :class:`dmpctl.core.quality.FitQuality`.
    """

    position_rmse: float
    position_max_error: float
    position_final_error: float
    angle_rmse: float
    angle_max_error: float
    angle_final_error: float

    @property
    def rmse(self) -> float:
        return self.position_rmse

    @property
    def max_error(self) -> float:
        return self.position_max_error

    @property
    def final_error(self) -> float:
        return self.position_final_error

    def to_dict(self) -> dict:
        return {
            "rmse": self.position_rmse,
            "max_error": self.position_max_error,
            "final_error": self.position_final_error,
            "angle_rmse": self.angle_rmse,
            "angle_max_error": self.angle_max_error,
            "angle_final_error": self.angle_final_error,
        }


def cartesian_reproduction_error(dmp: CartesianModel, demo: Demo) -> CartesianFitQuality:
    """Roll ``dmp`` out from the demo's start pose to its goal pose over its duration.

    Uses the demo's initial velocities and as many uniform steps as it has samples; a
    non-uniformly sampled demo is compared at its own times (linear interpolation of the
    position, normalized linear interpolation of the quaternions).
    """
    p = pose_demo(demo, None)
    t = p.t - p.t[0]
    T = float(t[-1])
    v0 = np.gradient(p.position, t, axis=0, edge_order=2)[0]
    _, omega0 = rotation_demo(p)
    traj = rollout_cartesian(
        dmp,
        x0=p.position[0],
        goal=p.position[-1],
        q0=p.q[0],
        q_goal=p.q[-1],
        duration=T,
        dt=T / (len(t) - 1),
        v0=v0,
        omega0=omega0,
    )
    pos, q = traj.position, traj.orientation
    if traj.n_steps != len(t) or not np.allclose(traj.t, t, rtol=0, atol=1e-9 * T):
        pos = np.stack([np.interp(t, traj.t, traj.position[:, i]) for i in range(3)], axis=1)
        q = np.stack([np.interp(t, traj.t, traj.orientation[:, i]) for i in range(4)], axis=1)
        q = Q.qnormalize(q)
    dist = np.sqrt(((pos - p.position) ** 2).sum(axis=1))
    ang = Q.qdist(q, p.q)
    return CartesianFitQuality(
        position_rmse=float(np.sqrt(np.mean(dist * dist))),
        position_max_error=float(dist.max()),
        position_final_error=float(dist[-1]),
        angle_rmse=float(np.sqrt(np.mean(ang * ang))),
        angle_max_error=float(ang.max()),
        angle_final_error=float(ang[-1]),
    )
