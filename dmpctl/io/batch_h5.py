"""Many rollouts as HDF5 arrays (``generalize -o runs.h5``).

Layout (every dataset plain float64 unless noted)::

    /t        (n_runs, n_max)          time of each sample, NaN past a run's end
    /x /v /a  (n_runs, n_max, n_dims)  position, velocity, acceleration (NaN padded)
    /n_steps  (n_runs,) int64          samples of each run
    /start /goal (n_runs, n_points)    start and goal of each run
    /duration (n_runs,)
    attrs: format = "dmpctl-rollouts", version = 1, primitive, names (JSON list:
    the columns of x, v, a), point_names (JSON list: the columns of start and goal;
    a pose's x, y, z where x holds x y z qw qx qy qz)
"""

from __future__ import annotations

import json
import os

import numpy as np

from dmpctl.errors import DataError
from dmpctl.io.atomic import atomic_path

#: The ``format`` attribute of a rollouts file.
FORMAT = "dmpctl-rollouts"


class BatchH5Writer:
    """Collect runs (in run order) and write them atomically on :meth:`close`.

    The folder is checked here, so that a bad path fails before any rollout runs.
    """

    def __init__(self, path: str, n_runs: int, names, primitive: str, point_names=None) -> None:
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise DataError(f"{path}: folder does not exist")
        self.path = path
        self.names = list(names)
        self.point_names = list(names if point_names is None else point_names)
        self.primitive = primitive
        self.n_runs = n_runs
        self._runs: dict[int, tuple] = {}

    def add(self, run: int, t, x, v, a, start, goal, duration: float) -> None:
        self._runs[run] = (t, x, v, a, start, goal, duration)

    def close(self) -> None:
        import h5py

        R, d = self.n_runs, len(self.names)
        n_max = max(r[0].shape[0] for r in self._runs.values())
        T = np.full((R, n_max), np.nan)
        X, V, A = (np.full((R, n_max, d), np.nan) for _ in range(3))
        n_steps = np.zeros(R, dtype=np.int64)
        p = len(self.point_names)
        S, G, Dur = np.empty((R, p)), np.empty((R, p)), np.empty(R)
        for i, (t, x, v, a, s, g, dur) in self._runs.items():
            n = t.shape[0]
            T[i, :n], X[i, :n], V[i, :n], A[i, :n] = t, x, v, a
            n_steps[i], S[i], G[i], Dur[i] = n, s, g, dur
        with atomic_path(self.path) as tmp, h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["version"] = 1
            f.attrs["primitive"] = self.primitive
            f.attrs["names"] = json.dumps(self.names)
            f.attrs["point_names"] = json.dumps(self.point_names)
            for key, arr in (
                ("t", T),
                ("x", X),
                ("v", V),
                ("a", A),
                ("n_steps", n_steps),
                ("start", S),
                ("goal", G),
                ("duration", Dur),
            ):
                f.create_dataset(key, data=arr)
