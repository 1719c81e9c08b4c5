"""Velocities and accelerations from sampled positions, on any time grid."""

from __future__ import annotations

import numpy as np


def velocity_acceleration(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Second-order finite differences on a possibly non-uniform grid.

    Parameters
    ----------
    t : array, shape (n_steps,)
    y : array, shape (n_steps, n_dims)

    Returns
    -------
    v, a : arrays, shape (n_steps, n_dims)
        dy/dt and d2y/dt2 (``numpy.gradient`` with the sample times as
        coordinates, second-order at the edges too).
    """
    dt = np.diff(t)
    # A uniform grid (to rounding) takes numpy's faster scalar-spacing path.
    spacing = float(dt.mean()) if np.ptp(dt) <= 1e-9 * abs(dt.mean()) else t
    v = np.gradient(y, spacing, axis=0, edge_order=2)
    a = np.gradient(v, spacing, axis=0, edge_order=2)
    return v, a
