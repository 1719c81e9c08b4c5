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
        dy/dt and d2y/dt2, second order everywhere (``numpy.gradient`` with the
        sample times as coordinates on a non-uniform grid).
    """
    dt = np.diff(t)
    h = float(dt.mean())
    if t.shape[0] < 4 or np.ptp(dt) > 1e-9 * abs(h):
        v = np.gradient(y, t, axis=0, edge_order=2)
        a = np.gradient(v, t, axis=0, edge_order=2)
        return v, a
    # Uniform grid (to rounding): central differences, second-order one-sided at
    # the ends; the 3-point second difference is 4x more accurate than
    # differentiating the velocity again (stencil h instead of 2h).
    v = np.empty_like(y)
    a = np.empty_like(y)
    v[1:-1] = (y[2:] - y[:-2]) * (0.5 / h)
    v[0] = (-3.0 * y[0] + 4.0 * y[1] - y[2]) * (0.5 / h)
    v[-1] = (3.0 * y[-1] - 4.0 * y[-2] + y[-3]) * (0.5 / h)
    a[1:-1] = (y[2:] - 2.0 * y[1:-1] + y[:-2]) * (1.0 / (h * h))
    a[0] = (2.0 * y[0] - 5.0 * y[1] + 4.0 * y[2] - y[3]) * (1.0 / (h * h))
    a[-1] = (2.0 * y[-1] - 5.0 * y[-2] + 4.0 * y[-3] - y[-4]) * (1.0 / (h * h))
    return v, a


def start_velocity(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``dy/dt`` at the first sample, (n_dims,): the first row of
    ``numpy.gradient(y, t, axis=0, edge_order=2)``, to the bit, from three samples.

    The one-sided second-order difference ``a y_0 + b y_1 + c y_2`` with numpy's
    coefficients: ``(-1.5, 2, -0.5) / h`` where every interval equals the first (numpy's
    uniform case), else from the first two intervals h1, h2.
    """
    dt = t[1:] - t[:-1]
    if (dt == dt[0]).all():
        h = dt[0]
        a, b, c = -1.5 / h, 2.0 / h, -0.5 / h
    else:
        h1, h2 = dt[0], dt[1]
        a = -(2.0 * h1 + h2) / (h1 * (h1 + h2))
        b = (h1 + h2) / (h1 * h2)
        c = -h1 / (h2 * (h1 + h2))
    return a * y[0] + b * y[1] + c * y[2]
