"""The hand-over between two steps of a task: at once, or smoothed over a window.

States are stacked as ``(3, n, n_dims)``: position, velocity (per s), acceleration
(per s^2) at n samples of step ``h``.

Both ways the new step's rollout starts from the previous step's state at the
hand-over (position and velocity): its own transformation system moves on from
there, with its own shape and timing. Without blending the acceleration jumps there
by the difference of the two systems' accelerations, ``da = a_new(0) - a_old(0)``,
and the jerk by ``dj``.

With a window of ``nb`` samples (``B = nb h`` seconds) those jumps are spread over
the window: the written trajectory is the new rollout plus a correction ``c(t)``::

    x = x_new + c,    v = v_new + c',    a = a_new + c''

``c`` is the degree-7 polynomial with ``c(0) = c'(0) = 0``, ``c''(0) = -da``,
``c'''(0) = -dj`` and ``c = c' = c'' = c''' = 0`` at ``t = B`` (:func:`correction`),
so position, velocity, acceleration and jerk are continuous at both ends of the
window (the jerks are read from the samples, to O(h^3)) and the written v and a are
the exact derivatives of the written x. The acceleration added is what the jumps
give, not what the steps' distance gives: ``c''`` is ``-da`` at the hand-over and at
most ``0.72 |da|`` the other way later in the window, plus ``0.04 |dj| B``. (A
cross-fade of the two rollouts, ``(1 - w) x_old + w x_new``, adds
``w'' (x_new - x_old) + 2 w' (v_new - v_old)`` instead: it compresses the new step's
start into the window, which doubled the peak acceleration of the pouring example.)

Orientation. ``p = q_new + c`` of a unit quaternion is not unit; it is renormalized,
``q = p / n`` with ``n = |p|``, and its derivatives follow from ``q n = p``::

    n'  = q . p'                       q'  = (p' - q n') / n
    n'' = (|p'|^2 + p . p'' - n'^2) / n    q'' = (p'' - 2 q' n' - q n'') / n

(at the window's edges p is unit and q = p, q' = p', q'' = p'' up to rounding).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import factorial

import numpy as np


@dataclass(frozen=True)
class Jumps:
    """The largest absolute differences over the dimensions between one-sided states."""

    position: float
    velocity: float
    acceleration: float


def jumps(*pairs: tuple[np.ndarray, np.ndarray]) -> Jumps:
    """The largest jumps between the states of each pair ``(a, b)``, each (3, n_dims)."""
    return Jumps(*(max(float(np.abs(a[k] - b[k]).max()) for a, b in pairs) for k in range(3)))


@lru_cache(maxsize=1)
def correction_basis() -> np.ndarray:
    """Coefficients (2, 8) in r of the two degree-7 polynomials on [0, 1] that vanish with
    their first three derivatives at r = 1, and at r = 0 but for ``P_a''(0) = 1`` (row 0)
    and ``P_j'''(0) = 1`` (row 1)."""
    M = np.zeros((8, 8))
    for d in range(4):
        M[d, d] = factorial(d)  # the d-th derivative at r = 0
        M[4 + d] = [factorial(i) / factorial(i - d) if i >= d else 0.0 for i in range(8)]
    rhs = np.zeros((8, 2))
    rhs[2, 0] = rhs[3, 1] = 1.0
    out = np.linalg.solve(M, rhs).T
    out.setflags(write=False)
    return out


def correction(da: np.ndarray, dj: np.ndarray, B: float, Bj: np.ndarray, n: int) -> np.ndarray:
    """``c, c', c''`` (3, n, n_dims) at ``t = B k / (n - 1)``, k = 0 .. n - 1: what takes
    an acceleration jump ``da`` out of a hand-over over the window ``[0, B]``, and a jerk
    jump ``dj`` over ``[0, Bj]`` (``da``, ``dj``, ``Bj <= B``: (n_dims,); module docstring)."""
    t = np.linspace(0.0, B, n)[:, None]
    out = np.zeros((3, n, da.shape[0]))
    rows = correction_basis()
    # (polynomial, jump, window, the derivative it sets): c = jump span^order P(t / span)
    parts = ((rows[0], -da, np.full_like(Bj, B), 2), (rows[1], -dj, Bj, 3))
    for row, jump, span, order in parts:
        r = np.minimum(t / span, 1.0)  # the polynomial is 0 with 3 derivatives at r = 1
        poly = np.polynomial.Polynomial(row)
        for k in range(3):  # d^k/dt^k = span^-k d^k/dr^k
            out[k] += np.where(r < 1.0, poly.deriv(k)(r), 0.0) * (jump * span ** (order - k))
    return out


def jerk(a: np.ndarray, h: float) -> np.ndarray:
    """The jerk at the first of the samples ``a`` (at least 4, n_dims) of step h, to O(h^3)."""
    return (-11.0 * a[0] + 18.0 * a[1] - 9.0 * a[2] + 2.0 * a[3]) / (6.0 * h)


#: The windows a jerk jump may be taken out over, as fractions of the blend. Jerk
#: continuity costs acceleration (``max |c''| = 0.0405 |dj| Bj``), or saves it where the
#: new step starts harder than the old one moves: per dimension the window with the
#: smallest peak acceleration in the blend window is taken (the longest among equals).
#: Fractions, not samples: the hand-over is the same on any grid.
JERK_WINDOWS = (1.0, 0.5, 0.25, 0.125, 0.0625)


def smoothed(
    old: np.ndarray, new: np.ndarray, h: float, quat: slice | None, new_jerk=None
) -> np.ndarray:
    """The hand-over into ``new`` from ``old``, smoothed over the window (module docstring).

    ``old``, ``new`` (3, nb + 1, n_dims), nb >= 1: the two rollouts from the hand-over
    on; the result has the same shape. ``quat`` selects the four columns (w, x, y, z) of
    a unit quaternion, renormalized after the correction; None if there is none.
    ``new_jerk`` (n_dims,): the new rollout's jerk at its start (default: read from its
    samples), which a new movement's start changes faster than an output grid resolves.
    """
    nb = new.shape[1] - 1
    B = nb * h
    da = new[2, 0] - old[2, 0]
    dj = np.zeros_like(da)  # a window of fewer than 3 steps takes out the acceleration only
    if nb >= 3:
        dj = (jerk(new[2], h) if new_jerk is None else new_jerk) - jerk(old[2], h)
    best, top = None, None
    for f in JERK_WINDOWS:
        Bj = np.full_like(da, f * B)
        out = new + correction(da, dj, B, Bj, nb + 1)
        peak = np.abs(out[2]).max(axis=0)
        if best is None:
            best, top = out, peak
            continue
        better = peak < top * (1 - 1e-3)  # clearly better: a shorter window
        best[:, :, better] = out[:, :, better]
        top = np.where(better, peak, top)
    best[:, 0] = old[:, 0]  # what the correction gives there, without the rounding
    if quat is not None:
        best[:, :, quat] = renormalized(best[:, :, quat])
    return best


def renormalized(p: np.ndarray) -> np.ndarray:
    """Unit quaternions and their first two time derivatives from ``p`` (3, n, 4), which
    holds non-unit quaternions and their derivatives (module docstring)."""
    x, v, a = p
    n = np.linalg.norm(x, axis=1)[:, None]
    q = x / n
    dn = (q * v).sum(axis=1)[:, None]
    dq = (v - q * dn) / n
    ddn = ((v * v).sum(axis=1)[:, None] + (x * a).sum(axis=1)[:, None] - dn * dn) / n
    ddq = (a - 2.0 * dq * dn - q * ddn) / n
    return np.stack([q, dq, ddq])
