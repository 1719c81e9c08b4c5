"""Rolled-out trajectories: positions, velocities and accelerations over time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class _Samples:
    """The fields of a single or batch trajectory: ``t (n_steps,)``, ``x, v, a`` with
    ``n_dims`` last, the dimension names."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    names: tuple[str, ...] = ()

    @property
    def n_steps(self) -> int:
        return self.t.shape[0]

    @property
    def n_dims(self) -> int:
        return self.x.shape[-1]


@dataclass(frozen=True)
class Trajectory(_Samples):
    """One rollout.

    t : (n_steps,) seconds from the start; x, v, a : (n_steps, n_dims) position,
    velocity (per second) and acceleration (per second squared).
    """


@dataclass(frozen=True)
class BatchTrajectory(_Samples):
    """Many rollouts on one time grid.

    t : (n_steps,); x, v, a : (n_runs, n_steps, n_dims).
    """

    @property
    def n_runs(self) -> int:
        return self.x.shape[0]

    def run(self, i: int) -> Trajectory:
        """Run ``i`` as a :class:`Trajectory`."""
        return Trajectory(self.t, self.x[i], self.v[i], self.a[i], self.names)
