"""Exact discretization of the transformation system ``dz/du = A z + B F(u)``.

``z = (x, v)``, ``A = [[0, 1], [-K, -D]]``, ``B = (0, 1)``. The input F is known in
advance on the grid (value and derivative), so it is represented by its cubic
Hermite interpolant on each step and the step map

    z_{k+1} = Phi z_k + b_k,  Phi = exp(A h),  b_k = G (F_k, F'_k, F_{k+1}, F'_{k+1})

is exact for that interpolant (error O(h^4) in the input, far below the kernel
approximation error). The recurrence is solved without a per-step Python loop:
``z_k = Phi^k (z_0 + sum_{j<k} Phi^{-(j+1)} b_j)``, a cumulative sum, with the
matrix powers in closed form. Blocks keep ``Phi^{-j}`` far from overflow.
"""

from __future__ import annotations

from functools import lru_cache
from math import factorial

import numpy as np


def system_matrix(K: float, D: float) -> np.ndarray:
    """``A = [[0, 1], [-K, -D]]``."""
    return np.array([[0.0, 1.0], [-K, -D]])


def expm_2x2(K: float, D: float, u: np.ndarray) -> np.ndarray:
    """``exp(A u)`` for every ``u (m,)``, shape (m, 2, 2), in closed form.

    With ``mu = -D/2``, ``M = A - mu I`` (traceless, ``M^2 = delta^2 I``) and
    ``delta^2 = D^2/4 - K``: ``exp(A u) = e^{mu u} (C I + S M)`` where
    ``C = cosh(delta u)`` and ``S = sinh(delta u) / delta`` (cos/sin when
    delta^2 < 0, a series near the critically damped case delta = 0).
    """
    u = np.asarray(u, dtype=float)
    mu = -0.5 * D
    d2 = 0.25 * D * D - K
    x = d2 * u * u
    small = np.abs(x) < 1e-3
    c = np.empty_like(u)
    s = np.empty_like(u)
    xs = x[small]
    c[small] = 1 + xs / 2 * (1 + xs / 12 * (1 + xs / 30))
    s[small] = u[small] * (1 + xs / 6 * (1 + xs / 20 * (1 + xs / 42)))
    big = ~small
    ub = u[big]
    if d2 > 0:
        dl = np.sqrt(d2)
        # e^{mu u} cosh(delta u) as two exponentials, so neither overflows alone.
        ep = np.exp((mu + dl) * ub)
        em = np.exp((mu - dl) * ub)
        c[big] = 0.5 * (ep + em)
        s[big] = 0.5 * (ep - em) / dl
        emu = np.ones_like(u)
        emu[small] = np.exp(mu * u[small])
    else:
        w = np.sqrt(-d2)
        c[big] = np.cos(w * ub)
        s[big] = np.sin(w * ub) / w
        emu = np.exp(mu * u)
    if d2 <= 0:
        c *= emu
        s *= emu
    else:
        c[small] *= emu[small]
        s[small] *= emu[small]
    out = np.empty(u.shape + (2, 2))
    # M = [[-mu, 1], [-K, -D - mu]] = [[D/2, 1], [-K, -D/2]]
    out[..., 0, 0] = c + s * (0.5 * D)
    out[..., 0, 1] = s
    out[..., 1, 0] = -K * s
    out[..., 1, 1] = c - s * (0.5 * D)
    return out


def expm_small(M: np.ndarray) -> np.ndarray:
    """``exp(M)`` of a small square matrix: scaling and squaring with a Taylor series.

    ``M`` is scaled by ``2^-k`` until its 1-norm is at most 1/4, its Taylor series summed to
    order 19 and the result squared k times.
    """
    norm = float(np.abs(M).sum(axis=0).max())
    k = int(np.ceil(np.log2(norm / 0.25))) if norm > 0.25 else 0
    Ms = M / 2.0**k
    out = np.eye(M.shape[0])
    term = np.eye(M.shape[0])
    for i in range(1, 20):
        term = term @ Ms / i
        out = out + term
    for _ in range(k):
        out = out @ out
    return out


@lru_cache(maxsize=256)
def hermite_step(K: float, D: float, h: float) -> np.ndarray:
    """``G (2, 4)``: the exact response over one step of length h to the cubic
    Hermite interpolant of (F_0, F'_0, F_1, F'_1), from zero state."""
    # Augmented system: dz = A z + B q0, dq_j = q_{j+1}; q0(sigma) = sum q_j sigma^j / j!.
    M = np.zeros((6, 6))
    M[:2, :2] = system_matrix(K, D)
    M[1, 2] = 1.0
    M[2, 3] = M[3, 4] = M[4, 5] = 1.0
    E = expm_small(M * h)[:2, 2:]  # columns: int e^{A(h-s)} B s^j/j! ds
    E = E * np.array([factorial(j) for j in range(4)])  # coefficients of s^j
    # Hermite data -> polynomial coefficients c_j of F(sigma) = sum c_j sigma^j.
    H = np.array(
        [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [-3.0 / h**2, -2.0 / h, 3.0 / h**2, -1.0 / h],
            [2.0 / h**3, 1.0 / h**2, -2.0 / h**3, 1.0 / h**2],
        ]
    )
    G = E @ H
    G.setflags(write=False)
    return G


def kink_step(h: float, n: int, at: float = 1.0) -> tuple[int, float] | None:
    """The step k of the grid ``u = h j``, j < n, with ``at`` strictly inside, and the
    offset ``sigma`` of ``at`` in it (None: ``at`` is on a node, within 1e-9, or off the
    grid)."""
    k = int(np.floor(at / h))
    sigma = at - k * h
    if k + 1 >= n or sigma <= 1e-9 or h - sigma <= 1e-9:
        return None
    return k, sigma


def split_step(
    b: tuple[np.ndarray, np.ndarray],
    K: float,
    D: float,
    h: float,
    kink: tuple[int, float],
    F,
    dF,
    mid,
) -> None:
    """Make step ``k`` of the step inputs ``b`` exact for an input with a kink inside it.

    ``kink = (k, sigma)`` (:func:`kink_step`); ``F, dF (n, m)`` the grid's inputs; ``mid =
    (F, dF from the left, dF from the right)`` at the kink, (m,) each. The step is two
    Hermite pieces, ``z(h) = Phi(h - sigma) (Phi(sigma) z + b_1) + b_2``, so its input is
    ``Phi(h - sigma) b_1 + b_2``.
    """
    k, sigma = kink
    at, left, right = mid
    b1 = hermite_step(K, D, sigma) @ np.stack([F[k], dF[k], at, left])
    b2 = hermite_step(K, D, h - sigma) @ np.stack([at, right, F[k + 1], dF[k + 1]])
    total = expm_2x2(K, D, np.array([h - sigma]))[0] @ b1 + b2
    b[0][k], b[1][k] = total[0], total[1]


def step_inputs(
    G: np.ndarray, F: np.ndarray, dF: np.ndarray, dF_left: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``b = (b_x, b_v)``, each (n_steps - 1, m), from input values and derivatives (n_steps, m).

    ``dF_left``: the derivatives from the left, where they differ (a kink at a node): each
    step takes its start's ``dF`` and its end's ``dF_left`` (default ``dF``); a kink inside
    a step is :func:`split_step`'s.
    """
    dF_end = dF if dF_left is None else dF_left
    out = []
    for r in range(2):
        g0, g1, g2, g3 = G[r]
        b = g0 * F[:-1]
        b += g1 * dF[:-1]
        b += g2 * F[1:]
        b += g3 * dF_end[1:]
        out.append(b)
    return out[0], out[1]


def propagate(
    K: float, D: float, h: float, x0: np.ndarray, v0: np.ndarray, b: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Solve ``z_{k+1} = Phi z_k + b_k`` exactly, vectorized; ``z = (x, v)``.

    Parameters
    ----------
    x0, v0 : array, shape (m,)
        Initial state of each of m independent systems.
    b : pair of arrays, shape (n_steps - 1, m)
        Step inputs of x and v (:func:`step_inputs`).

    Returns
    -------
    x, v : arrays, shape (n_steps, m)
    """
    bx, bv = b
    n = bx.shape[0] + 1
    m = bx.shape[1]
    rate = 0.5 * D + np.sqrt(max(0.25 * D * D - K, 0.0))
    # Keep |Phi^{-j}| <= e^30 inside a block.
    block = n - 1 if rate * h * (n - 1) <= 30.0 else max(1, int(30.0 / (rate * h)))
    x = np.empty((n, m))
    v = np.empty((n, m))
    x[0], v[0] = x0, v0
    start = 0
    while start < n - 1:
        L = min(block, n - 1 - start)
        P, Pinv = matrix_powers(K, D, h, L)  # Phi^j and Phi^{-j}, j = 0..L
        inv = Pinv[1:]  # Phi^{-(j+1)}, j = 0..L-1
        b0 = bx[start : start + L]
        b1 = bv[start : start + L]
        # y_j = Phi^{-(j+1)} b_j, then running sums starting from z[start].
        a0 = inv[:, 0, 0, None] * b0
        a0 += inv[:, 0, 1, None] * b1
        a1 = inv[:, 1, 0, None] * b0
        a1 += inv[:, 1, 1, None] * b1
        a0[0] += x[start]
        a1[0] += v[start]
        np.cumsum(a0, axis=0, out=a0)
        np.cumsum(a1, axis=0, out=a1)
        fw = P[1:]
        xs = x[start + 1 : start + L + 1]
        vs = v[start + 1 : start + L + 1]
        np.multiply(fw[:, 0, 0, None], a0, out=xs)
        xs += fw[:, 0, 1, None] * a1
        np.multiply(fw[:, 1, 0, None], a0, out=vs)
        vs += fw[:, 1, 1, None] * a1
        start += L
    return x, v


@lru_cache(maxsize=64)
def matrix_powers(K: float, D: float, h: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``Phi^j`` and ``Phi^{-j}`` for j = 0..n, each (n + 1, 2, 2), read-only.

    ``det exp(A u) = exp(tr(A) u) = exp(-D u)``, so the inverse is the adjugate
    times ``exp(D u)``. Cached: a pure function of four numbers, reused by every
    rollout on the same grid.
    """
    u = h * np.arange(n + 1)
    P = expm_2x2(K, D, u)
    inv = np.empty_like(P)
    scale = np.exp(D * u)
    inv[:, 0, 0] = P[:, 1, 1] * scale
    inv[:, 0, 1] = -P[:, 0, 1] * scale
    inv[:, 1, 0] = -P[:, 1, 0] * scale
    inv[:, 1, 1] = P[:, 0, 0] * scale
    P.setflags(write=False)
    inv.setflags(write=False)
    return P, inv
