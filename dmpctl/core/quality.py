"""How well a primitive reproduces a demonstration."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.core.discrete.rollout import rollout
from dmpctl.core.discrete.model import DMP


@dataclass(frozen=True)
class FitQuality:
    """Errors of the rollout at the demo's own start, goal, duration and grid.

    ``rmse`` over every sample and dimension, ``max_error`` the largest
    absolute deviation, ``final_error`` the largest deviation at the end.
    """

    rmse: float
    max_error: float
    final_error: float

    def to_dict(self) -> dict:
        return {"rmse": self.rmse, "max_error": self.max_error, "final_error": self.final_error}


def reproduction_error(dmp: DMP, demo: Demo) -> FitQuality:
    """Roll ``dmp`` out from the demo's start to its goal over its duration.

    The rollout uses as many uniform steps as the demo has samples; a
    non-uniformly sampled demo is compared at its own times by linear
    interpolation of the rollout.
    """
    t = demo.t - demo.t[0]
    T = float(t[-1])
    v0 = np.gradient(demo.y, t, axis=0, edge_order=2)[0]
    traj = rollout(dmp, x0=demo.y[0], goal=demo.y[-1], duration=T, dt=T / (demo.n_steps - 1), v0=v0)
    x = traj.x
    if traj.n_steps != demo.n_steps or not np.allclose(traj.t, t, rtol=0, atol=1e-9 * T):
        x = np.stack([np.interp(t, traj.t, traj.x[:, i]) for i in range(dmp.n_dims)], axis=1)
    err = x - demo.y
    return FitQuality(
        rmse=float(np.sqrt(np.mean(err * err))),
        max_error=float(np.abs(err).max()),
        final_error=float(np.abs(err[-1]).max()),
    )
