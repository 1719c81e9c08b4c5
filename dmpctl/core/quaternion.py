"""Unit quaternions and rotation vectors, vectorized over leading axes.

Conventions
-----------
* A quaternion is an array ``(..., 4)`` ordered **w, x, y, z** (scalar first), the order of
  the CSV columns ``qw qx qy qz`` and of ROS / Foxglove messages read by :mod:`dmpctl.io`.
  Rerun wants x, y, z, w: reorder with ``q[..., [1, 2, 3, 0]]``.
* Products are Hamilton products, ``qmul(a, b) = a b``: rotating by ``b`` first, then by
  ``a``. A unit quaternion ``q = (cos(theta/2), sin(theta/2) n)`` rotates vectors actively
  by the angle theta about the unit axis n: ``v' = q v q*``.
* ``q`` and ``-q`` are the same rotation. Nothing here normalizes the sign (no ``w >= 0``):
  the sign carries the winding of a continuous motion (a turn of 200 degrees is not a
  turn of -160 degrees), see :func:`make_continuous`.
* The logarithm of a unit quaternion is the vector ``qlog(q) = (theta / 2) n`` (half the
  rotation vector), with the half angle ``theta / 2 = atan2(|v|, w)`` in ``[0, pi]``: a
  quaternion with ``w < 0`` gives a rotation vector longer than pi, the continuation of a
  turn beyond 180 degrees. ``qexp`` is its inverse, ``qexp(r) = (cos|r|, sin|r| r/|r|)``.
  The rotation vector is ``e = 2 qlog(q)`` (:func:`to_rotation_vector`).
* Angular velocities are in the fixed (world) frame: ``dq/dt = 1/2 omega q`` with omega a
  pure quaternion.

Numerics: every function is accurate near the identity (rotations of 1e-12 rad and exact
zeros are handled by series or by ``sinc``) and near 180 degrees (the angle comes from
``atan2``, never from ``arccos``). The one singular point is the log of ``-1`` (a full turn,
axis undefined), where :func:`qlog` returns a half angle of pi about the x axis.
"""

from __future__ import annotations

import numpy as np

from dmpctl.errors import DataError

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
IDENTITY.setflags(write=False)


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a b``.

    Parameters
    ----------
    a, b : array, shape (..., 4)
        Quaternions w, x, y, z; leading axes broadcast.

    Returns
    -------
    array, shape (..., 4)
        ``(aw bw - av.bv, aw bv + bw av + av x bv)``.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    shape = np.broadcast_shapes(a.shape, b.shape)
    out = np.empty(shape)
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def qconj(q: np.ndarray) -> np.ndarray:
    """Conjugate ``(w, -x, -y, -z)``, the inverse of a unit quaternion; shape (..., 4)."""
    out = np.array(q, dtype=float)
    out[..., 1:] *= -1.0
    return out


def qnormalize(q: np.ndarray, what: str = "quaternion", where: str = "") -> np.ndarray:
    """``q / |q|`` for ``q (..., 4)``; DataError for NaN/inf or a norm below 1e-9."""
    q = np.asarray(q, dtype=float)
    pre = f"{where}: " if where else ""
    if q.shape[-1:] != (4,):
        raise DataError(f"{pre}{what} must have 4 components (w, x, y, z), got shape {q.shape}")
    if not np.isfinite(q).all():
        raise DataError(f"{pre}{what} contains NaN or inf")
    norm = np.sqrt(np.einsum("...i,...i->...", q, q))
    if (norm < 1e-9).any():
        raise DataError(f"{pre}{what} has zero norm")
    return q / norm[..., None]


def qlog(q: np.ndarray) -> np.ndarray:
    """Logarithm of unit quaternions: the vector ``(theta / 2) n``, shape (..., 3).

    ``theta / 2 = atan2(|v|, w)`` lies in ``[0, pi]``, so ``w < 0`` (a rotation of more than
    180 degrees in this sign) is kept, not folded. The scale of ``q`` does not matter (the
    log of ``q / |q|`` is returned). For ``q = -1`` exactly the axis is undefined and
    ``(pi, 0, 0)`` is returned.

    Parameters
    ----------
    q : array, shape (..., 4)
        Quaternions w, x, y, z.
    """
    q = np.asarray(q, dtype=float)
    w = q[..., 0]
    v = q[..., 1:]
    nv = np.sqrt(np.einsum("...i,...i->...", v, v))
    half = np.arctan2(nv, w)
    # half / nv is 1 / |q| as nv -> 0 with w > 0 (no cancellation: atan2(nv, w) ~ nv / w).
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(nv > 0, half / np.where(nv > 0, nv, 1.0), 1.0 / np.abs(w))
    out = v * scale[..., None]
    full = (nv == 0) & (w < 0)
    if np.any(full):
        out = np.array(out)
        out[full] = (np.pi, 0.0, 0.0)
    return out


def qexp(r: np.ndarray) -> np.ndarray:
    """Exponential of pure quaternions ``r (..., 3)``: ``(cos|r|, sin|r| r / |r|)``, (..., 4).

    Exactly unit-norm up to rounding; ``qexp(0)`` is the identity.
    """
    r = np.asarray(r, dtype=float)
    n = np.sqrt(np.einsum("...i,...i->...", r, r))
    out = np.empty(r.shape[:-1] + (4,))
    out[..., 0] = np.cos(n)
    # sin(n) / n = sinc(n / pi), exact at 0 and accurate for tiny n.
    out[..., 1:] = r * np.sinc(n / np.pi)[..., None]
    return out


def to_rotation_vector(q: np.ndarray) -> np.ndarray:
    """Rotation vector ``e = theta n = 2 qlog(q)``, shape (..., 3); ``|e|`` in ``[0, 2 pi]``."""
    return 2.0 * qlog(q)


def from_rotation_vector(e: np.ndarray) -> np.ndarray:
    """Quaternion ``qexp(e / 2)`` of rotation vectors ``e (..., 3)``, shape (..., 4)."""
    return qexp(0.5 * np.asarray(e, dtype=float))


def qdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle between orientations, in ``[0, pi]`` radians (sign-insensitive).

    ``2 atan2(|vec(a b*)|, |w(a b*)|)``: ``q`` and ``-q`` are at distance 0, and the
    angle is accurate near 0 and near pi (no ``arccos``).

    Parameters
    ----------
    a, b : array, shape (..., 4)
        Unit quaternions; leading axes broadcast.

    Returns
    -------
    array, shape (...)
    """
    d = qmul(a, qconj(b))
    v = d[..., 1:]
    # |v| scaled by its largest component, so that it does not underflow below 1e-154
    big = np.abs(v).max(axis=-1)
    safe = np.where(big > 0, big, 1.0)
    nv = big * np.sqrt(np.einsum("...i,...i->...", v / safe[..., None], v / safe[..., None]))
    return 2.0 * np.arctan2(nv, np.abs(d[..., 0]))


def make_continuous(q: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """Flip signs so that consecutive quaternions have non-negative dot products.

    Parameters
    ----------
    q : array, shape (n, 4)
        Quaternions w, x, y, z (recorders often keep ``w >= 0``, which jumps between
        ``q`` and ``-q``).
    reference : array, shape (4,), optional
        If given, the first quaternion is first flipped to have a non-negative dot
        product with it; otherwise it keeps its sign.

    Returns
    -------
    array, shape (n, 4)
        A copy, continuous in sign.
    """
    q = np.array(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise DataError(f"quaternions must have shape (n, 4), got {q.shape}")
    if q.shape[0] == 0:
        return q
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    sign = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    if reference is not None and np.dot(q[0], np.asarray(reference, dtype=float)) < 0:
        sign = -sign
    return q * sign[:, None]


# -- rotation-vector kinematics ----------------------------------------------------------------

_SMALL = 1e-2  # below this angle the Jacobian coefficients use their Taylor series


def _coefficients(theta: np.ndarray, derivatives: bool = False) -> tuple[np.ndarray, ...]:
    """``a, b`` (and ``a'/theta, b'/theta``) of the left Jacobian, stable for small theta.

    ``a = (1 - cos t) / t^2``, ``b = (t - sin t) / t^3``; below 1e-2 rad the Taylor series
    (truncation error below 1e-14) replace the closed forms, which would cancel.
    """
    small = theta < _SMALL
    ts = np.where(small, 1.0, theta) if small.any() else theta
    c, s = np.cos(ts), np.sin(ts)
    t2 = ts * ts
    omc = 1.0 - c
    tms = ts - s
    a = omc / t2
    b = tms / (t2 * ts)
    out = [a, b]
    if derivatives:
        t4 = t2 * t2
        out.append((ts * s - 2.0 * omc) / t4)
        out.append((omc * ts - 3.0 * tms) / (t4 * ts))
    if small.any():
        z2 = theta[small] ** 2
        z4 = z2 * z2
        series = [
            0.5 - z2 / 24 + z4 / 720,
            1 / 6 - z2 / 120 + z4 / 5040,
            -1 / 12 + z2 / 180 - z4 / 6720,
            -1 / 60 + z2 / 1260 - z4 / 60480,
        ]
        for o, v in zip(out, series, strict=False):
            o[small] = v
    return tuple(out)


def _cross(a: tuple, b: tuple) -> tuple:
    """Cross product of vectors given as component tuples (x, y, z) of arrays."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def _components(v: np.ndarray) -> tuple:
    """Contiguous component arrays (x, y, z) of ``v (..., 3)``: faster than strided views."""
    v = np.ascontiguousarray(np.moveaxis(np.asarray(v, dtype=float), -1, 0))
    return v[0], v[1], v[2]


def _stack(c: tuple) -> np.ndarray:
    out = np.empty(np.broadcast_shapes(*(np.shape(x) for x in c)) + (3,))
    for i, x in enumerate(c):
        out[..., i] = x
    return out


def angular_velocity(e: np.ndarray, de: np.ndarray) -> np.ndarray:
    """World-frame angular velocity of ``q = exp(e / 2) g`` for a fixed g.

    ``omega = J_l(e) de/dt`` with the left Jacobian of SO(3)

        J_l(e) = I + a(theta) [e]x + b(theta) [e]x^2,
        a = (1 - cos theta) / theta^2,  b = (theta - sin theta) / theta^3,  theta = |e|.

    Parameters
    ----------
    e, de : array, shape (..., 3)
        Rotation vectors and their time derivatives.

    Returns
    -------
    omega : array, shape (..., 3)
    """
    ec, dc = _components(e), _components(de)
    theta = np.sqrt(ec[0] ** 2 + ec[1] ** 2 + ec[2] ** 2)
    a, b = _coefficients(np.atleast_1d(theta))
    a, b = a.reshape(theta.shape), b.reshape(theta.shape)
    c1 = _cross(ec, dc)
    c2 = _cross(ec, c1)
    return _stack(tuple(d + a * x + b * y for d, x, y in zip(dc, c1, c2, strict=True)))


def angular_velocity_acceleration(
    e: np.ndarray, de: np.ndarray, dde: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Angular velocity and acceleration (world frame) of ``q = exp(e / 2) g``.

    With ``omega = de + a (e x de) + b (e x (e x de))`` (see :func:`angular_velocity`),

        d omega / dt = dde + a' (e x de) + a (e x dde)
                       + b' (e x (e x de)) + b (de x (e x de) + e x (e x dde)),

    where ``a' = da/dt = (da/dtheta) (e . de) / theta`` and likewise ``b'``.

    Parameters
    ----------
    e, de, dde : array, shape (..., 3)
        Rotation vectors and their first and second time derivatives.

    Returns
    -------
    omega, alpha : arrays, shape (..., 3)
    """
    ec, dc, ddc = _components(e), _components(de), _components(dde)
    theta = np.sqrt(ec[0] ** 2 + ec[1] ** 2 + ec[2] ** 2)
    shape = theta.shape
    a, b, a1, b1 = (x.reshape(shape) for x in _coefficients(np.atleast_1d(theta), True))
    edot = ec[0] * dc[0] + ec[1] * dc[1] + ec[2] * dc[2]
    da, db = a1 * edot, b1 * edot
    c1 = _cross(ec, dc)
    c2 = _cross(ec, c1)
    ed = _cross(ec, ddc)
    c3 = _cross(dc, c1)
    c4 = _cross(ec, ed)
    omega = _stack(tuple(d + a * x + b * y for d, x, y in zip(dc, c1, c2, strict=True)))
    alpha = _stack(
        tuple(
            dd + da * x + a * z + db * y + b * (u + w)
            for dd, x, y, z, u, w in zip(ddc, c1, c2, ed, c3, c4, strict=True)
        )
    )
    return omega, alpha


def rotation_vector_rate(e: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """``de/dt = J_l(e)^-1 omega``: the inverse of :func:`angular_velocity`.

    ``J_l^-1(e) = I - 1/2 [e]x + c(theta) [e]x^2`` with
    ``c = 1 / theta^2 - (1 + cos theta) / (2 theta sin theta)`` (series
    ``1/12 + theta^2/720 + theta^4/30240`` below 1e-2 rad). Singular at theta = 2 pi.

    Parameters
    ----------
    e, omega : array, shape (..., 3)

    Returns
    -------
    array, shape (..., 3)
    """
    e = np.asarray(e, dtype=float)
    omega = np.asarray(omega, dtype=float)
    theta = np.sqrt(np.einsum("...i,...i->...", e, e))
    t2 = theta * theta
    small = theta < _SMALL
    ts = np.where(small, 1.0, theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        big = 1 / ts**2 - (1 + np.cos(ts)) / (2 * ts * np.sin(ts))
    c = np.where(small, 1 / 12 + t2 / 720 + t2 * t2 / 30240, big)
    c1 = np.cross(e, omega)
    return omega - 0.5 * c1 + c[..., None] * np.cross(e, c1)


def quaternion_derivatives(
    q: np.ndarray, omega: np.ndarray, alpha: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``dq/dt = 1/2 omega q`` and ``d2q/dt2 = 1/2 (alpha q + omega dq/dt)``, each (..., 4).

    Parameters
    ----------
    q : array, shape (..., 4)
    omega, alpha : array, shape (..., 3)
        World-frame angular velocity and acceleration.
    """
    zeros = np.zeros(np.shape(omega)[:-1] + (1,))
    w = np.concatenate([zeros, omega], axis=-1)
    a = np.concatenate([zeros, alpha], axis=-1)
    dq = 0.5 * qmul(w, q)
    ddq = 0.5 * (qmul(a, q) + qmul(w, dq))
    return dq, ddq


def angular_velocity_from_rate(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """World-frame angular velocity ``omega = 2 vec(dq/dt q*)`` of unit quaternions ``q``.

    The inverse of ``dq/dt = 1/2 omega q`` (:func:`quaternion_derivatives`).

    Parameters
    ----------
    q, dq : array, shape (..., 4)
        Unit quaternions and their time derivatives.

    Returns
    -------
    omega : array, shape (..., 3)
    """
    return 2.0 * qmul(dq, qconj(q))[..., 1:]
