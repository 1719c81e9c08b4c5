"""The internal coordinates of a pose: position and the rotation vector relative to the goal.

An orientation ``q`` (unit quaternion w, x, y, z) is represented by its rotation vector
relative to the goal orientation ``g``, with the world-frame angular velocity mapped
through the left Jacobian of SO(3) (:mod:`dmpctl.core.quaternion`):

    e = 2 log(q g*),        q = exp(e / 2) g,
    de/dt = J_l(e)^-1 omega,    omega = J_l(e) de/dt.

The internal 6-D discrete DMP runs on ``x, y, z, rx, ry, rz`` = (position, e).
"""

from __future__ import annotations

import numpy as np

from dmpctl.core import quaternion as Q

#: Pose dimension names, in the order of CSV columns and of trajectories' columns.
POSE_NAMES = ("x", "y", "z", "qw", "qx", "qy", "qz")
#: The point coordinates of a pose: what starts, goals and velocities are given in.
POSITION_NAMES = POSE_NAMES[:3]
#: Names of the internal 6-D DMP: position and the rotation vector relative to the goal.
INTERNAL_NAMES = ("x", "y", "z", "rx", "ry", "rz")
#: A demonstration may turn by at most this angle (rad) away from its goal orientation: the
#: rotation vector is singular at a full turn (2 pi).
MAX_TURN = 2.0 * np.pi - 0.1


def rotation_state(q: np.ndarray, omega: np.ndarray, g: np.ndarray):
    """``e = 2 log(q g*)`` and ``de/dt = J_l(e)^-1 omega``.

    Parameters
    ----------
    q, g : array, shape (..., 4)
        Orientations and goal orientations (unit).
    omega : array, shape (..., 3)
        World-frame angular velocities, rad/s.

    Returns
    -------
    e, de : arrays, shape (..., 3)
    """
    e = Q.to_rotation_vector(Q.qmul(q, Q.qconj(g)))
    return e, Q.rotation_vector_rate(e, omega)


def pose_states(e: np.ndarray, de: np.ndarray, dde: np.ndarray, g: np.ndarray):
    """Orientation, angular velocity and acceleration from rotation-vector states.

    ``q = exp(e / 2) g`` and ``omega, alpha`` of
    :func:`dmpctl.core.quaternion.angular_velocity_acceleration`, fused for speed: one
    cos and one sin of the half angle give both the exponential and the Jacobian
    coefficients (``a = (1 - cos t) / t^2 = 2 (sin(t/2) / t)^2`` has no cancellation; b and
    the derivatives use their series below 1e-2 rad).

    Parameters
    ----------
    e, de, dde : array, shape (..., 3)
        Rotation vectors relative to the goal and their first and second time derivatives.
    g : array, shape (4,) or broadcastable to (..., 4)
        Goal orientations.

    Returns
    -------
    q : array, shape (..., 4)
    omega, alpha : arrays, shape (..., 3)
    """

    def comp(v):
        c = v.T.copy() if v.ndim == 2 else np.ascontiguousarray(np.moveaxis(v, -1, 0))
        return c[0], c[1], c[2]

    e0, e1, e2 = comp(e)
    d0, d1, d2 = comp(de)
    f0, f1, f2 = comp(dde)
    t2 = e0 * e0 + e1 * e1 + e2 * e2
    theta = np.sqrt(t2)
    half = 0.5 * theta
    ch, sh = np.cos(half), np.sin(half)
    small = theta < 1e-2
    any_small = bool(small.any())
    ts = np.where(small, 1.0, theta) if any_small else theta
    so = sh / ts  # sin(theta / 2) / theta
    sin_t = 2.0 * sh * ch
    a = 2.0 * so * so
    b = (ts - sin_t) / (ts * ts * ts)
    a1 = (sin_t / ts - 2.0 * a) / (ts * ts)
    b1 = (a - 3.0 * b) / (ts * ts)
    if any_small:
        z2 = t2[small]
        z4 = z2 * z2
        so[small] = 0.5 - z2 / 48 + z4 / 3840
        a[small] = 0.5 - z2 / 24 + z4 / 720
        b[small] = 1 / 6 - z2 / 120 + z4 / 5040
        a1[small] = -1 / 12 + z2 / 180 - z4 / 6720
        b1[small] = -1 / 60 + z2 / 1260 - z4 / 60480
    # q = p g with p = exp(e / 2) = (ch, so e)
    px, py, pz = so * e0, so * e1, so * e2
    g = np.asarray(g, dtype=float)
    gw, gx, gy, gz = (g[..., i] for i in range(4))
    shape = theta.shape
    q = np.empty(shape + (4,))
    q[..., 0] = ch * gw - px * gx - py * gy - pz * gz
    q[..., 1] = ch * gx + px * gw + py * gz - pz * gy
    q[..., 2] = ch * gy - px * gz + py * gw + pz * gx
    q[..., 3] = ch * gz + px * gy - py * gx + pz * gw
    # omega = de + a (e x de) + b (e x (e x de))
    c0, c1, c2 = e1 * d2 - e2 * d1, e2 * d0 - e0 * d2, e0 * d1 - e1 * d0
    k0, k1, k2 = e1 * c2 - e2 * c1, e2 * c0 - e0 * c2, e0 * c1 - e1 * c0
    omega = np.empty(shape + (3,))
    omega[..., 0] = d0 + a * c0 + b * k0
    omega[..., 1] = d1 + a * c1 + b * k1
    omega[..., 2] = d2 + a * c2 + b * k2
    # alpha = dde + a' c + a (e x dde) + b' k + b (de x c + e x (e x dde))
    edot = e0 * d0 + e1 * d1 + e2 * d2
    da, db = a1 * edot, b1 * edot
    m0, m1, m2 = e1 * f2 - e2 * f1, e2 * f0 - e0 * f2, e0 * f1 - e1 * f0
    n0 = d1 * c2 - d2 * c1 + e1 * m2 - e2 * m1
    n1 = d2 * c0 - d0 * c2 + e2 * m0 - e0 * m2
    n2 = d0 * c1 - d1 * c0 + e0 * m1 - e1 * m0
    alpha = np.empty(shape + (3,))
    alpha[..., 0] = f0 + da * c0 + a * m0 + db * k0 + b * n0
    alpha[..., 1] = f1 + da * c1 + a * m1 + db * k1 + b * n1
    alpha[..., 2] = f2 + da * c2 + a * m2 + db * k2 + b * n2
    return q, omega, alpha
