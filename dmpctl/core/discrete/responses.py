"""Responses of the transformation system to each kernel, shared and cached.

A rollout without coupling terms is linear in the weights: with the regressors
``phi_i(s) = psi_i(s) s / sum_j psi_j(s)`` the forcing term is ``f = sum_i w_i
phi_i``, so the response to ``f`` is ``sum_i w_i R_i`` where ``R_i`` is the
response to ``phi_i(s(u))`` alone. The ``R_i`` depend only on the kernels, the
gains, the phase constant and the normalized grid ``u_k = k h`` — not on the
weights, the start, the goal or the duration. Every primitive with the same
kernels (all primitives learned with the same options) rolled out on a grid
of the same normalized step shares them; a rollout is then one small matrix
product.

They are kept in a small LRU cache bounded in bytes; entries are read-only.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from dmpctl.core import lti
from dmpctl.core.basis import Kernels
from dmpctl.core.gating import GATES, gate_signals, tail_signals

#: Cache budget in bytes (entries larger than a quarter of it are not kept).
CACHE_BYTES = 64 * 2**20


@dataclass(frozen=True)
class KernelResponses:
    """Zero-state responses on ``u_k = k h`` in normalized units.

    Each has x, dx/du and d2x/du2 stacked first: ``one`` and ``phase`` (3, n)
    are the responses to the inputs 1 and s; ``kernels`` (3, n, n_kernels) to
    each ``phi_i(s)``; ``hom_x`` and ``hom_v`` (3, n) to x(0) = 1 and
    dx/du(0) = 1 with no input.
    """

    one: np.ndarray
    phase: np.ndarray
    kernels: np.ndarray
    hom_x: np.ndarray
    hom_v: np.ndarray
    #: All of them as columns (3, n, n_kernels + 4): kernels (and a gate's tail signals,
    #: :mod:`dmpctl.core.gating`), one, phase, hom_x, hom_v.
    stacked: np.ndarray

    @property
    def nbytes(self) -> int:
        return self.stacked.nbytes


_lock = threading.Lock()
_cache: OrderedDict[tuple, KernelResponses] = OrderedDict()
_used = 0


def cache_key(kernels: Kernels, K: float, D: float, alpha: float, h: float, n: int, sub: int, gate):
    return (kernels.centers.tobytes(), kernels.widths.tobytes(), K, D, alpha, h, n, sub, gate)


def fits(n_kernels: int, n: int, sub: int) -> bool:
    """Whether the responses for this grid are small enough to compute and keep.

    Larger grids (very long rollouts) are integrated directly for the one
    primitive instead; the choice depends only on sizes, so the same call
    always takes the same path and gives the same bits.
    """
    n_out = (n - 1) // sub + 1
    return 3 * n_out * (n_kernels + 4) * 8 <= CACHE_BYTES // 4


def get(kernels: Kernels, K: float, D: float, alpha: float, h: float, n: int, sub: int, gate):
    """The responses on this grid, from the cache or computed now (see :func:`fits`).

    ``gate`` is the primitive's (:mod:`dmpctl.core.gating`).
    """
    key = cache_key(kernels, K, D, alpha, h, n, sub, gate)
    with _lock:
        hit = _cache.get(key)
        if hit is not None:
            _cache.move_to_end(key)
            return hit
    return compute(kernels, K, D, alpha, h, n, sub, gate)


def rollout_states(basis: KernelResponses, dmp, tau: float, x0, goal, v0) -> np.ndarray:
    """States (3, n, n_dims) (x, v, a in physical units) of one rollout, as one product.

    ``x = [R_kernels | R_1 | R_p | H_x | H_v] @ C`` with the coefficient rows
    ``w * (f-gain)``, the goal/start gains on 1 and p (plus ``w_p * (f-gain)``), ``x0``
    and ``tau v0``.
    """
    sysf = dmp.system
    w = dmp.basis_weights
    N = w.shape[0]
    C = np.empty((N + 4, dmp.n_dims))
    a1, a_s, a_f = sysf.goal
    b1, b_s, b_f = sysf.start
    c1, c_s, c_f = sysf.free
    np.multiply(w, goal * a_f + x0 * b_f + c_f, out=C[:N])
    C[N] = goal * a1 + x0 * b1 + c1
    C[N + 1] = goal * a_s + x0 * b_s + c_s
    if dmp.pastor_weights is not None:  # the forcing term's own share of p
        C[N + 1] += dmp.pastor_weights * (goal * a_f + x0 * b_f + c_f)
    C[N + 2] = x0
    C[N + 3] = tau * v0
    out = np.matmul(basis.stacked, C)
    out[1] *= 1.0 / tau
    out[2] *= 1.0 / (tau * tau)
    return out


def _regressors(kernels: Kernels, alpha: float, h: float, n: int, gate: str):
    """``p, dp/du, phi, dphi/du`` and ``dphi/du`` from the left (None: the same) on
    ``u = h k``: the inputs besides 1 (the Pastor signal p, then each kernel's
    ``phi_i = q psi_i / sum psi``, :mod:`dmpctl.core.gating`)."""
    if gate == "phase":
        s = np.exp(-alpha * h * np.arange(n))
        phi, dphi = kernels.features_and_derivative(s)
        dphi *= (-alpha * s)[:, None]
        return s, -alpha * s, phi, dphi, None
    return _regressors_at(kernels, alpha, h * np.arange(n), gate)


def _regressors_at(kernels: Kernels, alpha: float, u: np.ndarray, gate: str):
    """:func:`_regressors` of a gated form at normalized times ``u``."""
    sig = gate_signals(gate, alpha, u)
    m, dm = kernels.means_and_derivative(sig.s)  # phi = q m
    if GATES[gate].tails:  # r's tail signals u^k, after the kernels' columns
        tails, dtails = tail_signals(gate, u)
        dm *= (-alpha * sig.s)[:, None]
        m, dm = np.concatenate([m, tails], 1), np.concatenate([dm, dtails], 1)
        dm *= sig.q[:, None]
    else:
        dm *= (-alpha * sig.s * sig.q)[:, None]
    left = dm + sig.dq_left[:, None] * m  # from the left at q's kink (dmpctl.core.gating)
    dm += sig.dq[:, None] * m
    m *= sig.q[:, None]
    return sig.p, sig.dp, m, dm, left


def propagate_columns(K: float, D: float, h: float, signals, kink=None):
    """Zero-state responses ``x, dx/du (n, m + 2)`` and the inputs ``F`` to the columns
    ``1, z, rest_1..rest_m`` on ``u = h k``.

    ``signals = (z, dz/du, rest (n, m), drest/du, drest/du from the left or None)``;
    ``kink``: the same at u = 1 (1 row each), where a gated form has its kink (exact
    also when u = 1 falls inside a step, :func:`dmpctl.core.lti.split_step`).
    """

    def columns(sig):
        z, dz, rest, drest, left = sig
        F = np.empty((z.shape[0], rest.shape[1] + 2))
        dF = np.empty_like(F)
        F[:, 0], dF[:, 0] = 1.0, 0.0
        F[:, 1], dF[:, 1] = z, dz
        F[:, 2:], dF[:, 2:] = rest, drest
        dF_left = None
        if left is not None:
            dF_left = dF.copy()
            dF_left[:, 2:] = left
        return F, dF, dF_left

    F, dF, dF_left = columns(signals)
    n = F.shape[0]
    b = lti.step_inputs(lti.hermite_step(K, D, h), F, dF, dF_left)
    where = None if kink is None else lti.kink_step(h, n)
    if where is not None:
        at, right, left = (a[0] for a in columns(kink))
        lti.split_step(b, K, D, h, where, F, dF, (at, left, right))
    zero = np.zeros(F.shape[1])
    x, v = lti.propagate(K, D, h, zero, zero, b)
    return x, v, F


def compute(kernels: Kernels, K: float, D: float, alpha: float, h: float, n: int, sub: int, gate):
    """Compute (and cache) the responses on a fine grid of n nodes, decimated by ``sub``."""
    global _used
    N = kernels.n_kernels + len(GATES[gate].tails)
    kink = None if gate == "phase" else _regressors_at(kernels, alpha, np.ones(1), gate)
    x, v, F = propagate_columns(K, D, h, _regressors(kernels, alpha, h, n, gate), kink)
    acc = -K * x - D * v + F
    R = np.stack([x, v, acc])[:, ::sub]  # (3, n_out, N + 2)
    P = lti.matrix_powers(K, D, h, n - 1)[0][::sub]
    hom_x = np.stack([P[:, 0, 0], P[:, 1, 0], -K * P[:, 0, 0] - D * P[:, 1, 0]])
    hom_v = np.stack([P[:, 0, 1], P[:, 1, 1], -K * P[:, 0, 1] - D * P[:, 1, 1]])
    stacked = np.concatenate([R[:, :, 2:], R[:, :, :2], hom_x[:, :, None], hom_v[:, :, None]], 2)
    stacked.setflags(write=False)
    out = KernelResponses(
        one=stacked[:, :, N],
        phase=stacked[:, :, N + 1],
        kernels=stacked[:, :, :N],
        hom_x=stacked[:, :, N + 2],
        hom_v=stacked[:, :, N + 3],
        stacked=stacked,
    )
    key = cache_key(kernels, K, D, alpha, h, n, sub, gate)
    size = out.nbytes
    if size <= CACHE_BYTES // 4:
        with _lock:
            if key not in _cache:
                _cache[key] = out
                _used += size
                while _used > CACHE_BYTES:
                    _, old = _cache.popitem(last=False)
                    _used -= old.nbytes
    return out


def clear_cache() -> None:
    """Forget every cached response (tests, memory pressure)."""
    global _used
    with _lock:
        _cache.clear()
        _used = 0
