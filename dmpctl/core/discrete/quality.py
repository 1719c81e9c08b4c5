"""How well a discrete DMP reproduces its demonstrations.

A demonstration is reproduced from its own start (and start velocity) to its
own goal over its own duration, with as many uniform steps as it has samples;
the error is ``y - x`` at the demonstration's times.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.core.derivatives import start_velocity
from dmpctl.core.discrete.rollout import integrate_one
from dmpctl.core.quality import FitQuality
from dmpctl.core.timegrid import time_grid


def reproduction_residual(dmp, demo: Demo) -> np.ndarray:
    """``y - x (n_steps, n_dims)``: the demo minus the rollout of ``dmp`` (a DMP).

    The rollout starts at the demo's start with its start velocity and ends at
    its goal after its duration. A non-uniformly sampled demo is compared at its
    own times by linear interpolation of the rollout. It is the exact rollout of
    :func:`~dmpctl.core.discrete.rollout.rollout` integrated for this one start and goal
    (:func:`~dmpctl.core.discrete.rollout.integrate_one`, the same states to about 1e-12
    of the extent): the superposed kernel responses a rollout keeps cost 15 ms to compute
    for a 2,000-sample demonstration of a length not seen before, once per learned file
    of another length, against 2 ms for the one rollout.
    """
    t = demo.t - demo.t[0]
    T = float(t[-1])
    v0 = start_velocity(t, demo.y)
    grid = time_grid(T, T / (demo.n_steps - 1))
    x = integrate_one(dmp, grid, T, demo.y[0], demo.y[-1], v0)[0]
    if grid.shape[0] != demo.n_steps or np.abs(grid - t).max() > 1e-9 * T:
        x = np.stack([np.interp(t, grid, x[:, i]) for i in range(dmp.n_dims)], axis=1)
    return demo.y - x


def reproduction_error(dmp, demo: Demo) -> FitQuality:
    """The errors of :func:`reproduction_residual`: RMSE, largest, largest at the end."""
    err = reproduction_residual(dmp, demo)
    return FitQuality(
        rmse=float(np.sqrt(np.mean(err * err))),
        max_error=float(np.abs(err).max()),
        final_error=float(np.abs(err[-1]).max()),
    )


def pooled_rmse(dmp, demos: Demo | Sequence[Demo]) -> float:
    """Reproduction RMSE over every sample and dimension of every demonstration.

    ``sqrt(sum_k n_k rmse_k^2 / sum_k n_k)``, with ``rmse_k`` the RMSE of
    :func:`reproduction_error` on demonstration k (``n_k`` samples): the RMSE
    ``dmpctl learn`` reports for a primitive learned from several demonstrations,
    the one :func:`~dmpctl.core.discrete.kernel_search.learn_auto` compares with
    the tolerance and the one a fitted kernel placement must not make worse.
    In the demonstrations' units.
    """
    demos = [demos] if isinstance(demos, Demo) else list(demos)
    n = np.array([d.n_steps for d in demos], dtype=float)
    rmse = np.array([reproduction_error(dmp, d).rmse for d in demos])
    return float(np.sqrt(np.sum(n * rmse * rmse) / n.sum()))
