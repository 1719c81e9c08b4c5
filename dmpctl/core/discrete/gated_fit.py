"""The weights of a gated discrete DMP (:mod:`dmpctl.core.gating`), in one solve.

The forcing term ``f = q (sum_i w_i psi_i / sum psi + sum_j c_j u^k_j) + w_p p`` is linear
in its weights, with the columns ``phi = [q m_1..q m_N, q u^k_1..q u^k_m, p]`` (``m_i =
psi_i / sum psi``). For every demonstration (its samples, or its targets interpolated
onto a finer grid where the kernels are narrower than its sample spacing,
:func:`~dmpctl.core.regression.densify_time`) the ridge fit minimizes

    J = |phi w - f_target|^2 + END_WEIGHT^2 |A w - B|^2 + ridge |S w|^2

over every dimension at once (one solve of the normal equations, the
dimensions as its right-hand sides), with the end rows ``A w = B`` of the
demonstrations that end at rest (:mod:`dmpctl.core.discrete.endpoint`) and ``S`` the
norms of the *ungated* columns (``m_i``, ``u^k``, p), so that a column the gate makes small
is penalized as if it were not and its weight stays bounded. The columns are evaluated
once, on the demonstration's own grid; the end rows are a small product with them.

Locally weighted regression (``lwr``) fits each kernel's weight on its own (Schaal 2006);
the last kernel's weight (the one nearest the end, where the end rows act), the tail
signals' and the Pastor signal's are then fitted by the same ridge problem on what the
other kernels leave, end rows included, so that an ``lwr`` primitive ends at rest at its
goal too.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core.basis import Kernels
from dmpctl.core.discrete.endpoint import END_WEIGHT, end_rows
from dmpctl.core.gating import GATES, Signals, gate_signals, tail_signals
from dmpctl.core.regression import NormalizedGram, densify_time

#: The end rows take the input's derivatives as differences of its values
#: (:func:`~dmpctl.core.discrete.endpoint.end_weights`), whose error at the last node
#: grows like h^4 times the input's third derivative: a grid of fewer nodes (pour.2 has
#: 61) is replaced by one of this many for them.
END_NODES = 401


@dataclass(frozen=True)
class Columns:
    """One demonstration's regression data: ``phi (n, c)`` (module docstring; c = N + m + 1)
    and the squared norms of the ungated columns (c,), the targets ``f (n, d)``, the phase s
    and the gate q (n,); its end rows ``(A (2, c), B (2, d))``, unweighted, or None (it does
    not end at rest). ``stacked (n + 2, c)``: phi's array with two rows to spare below it,
    where a single demonstration's weighted end rows go for the normal equations."""

    phi: np.ndarray
    norms: np.ndarray
    f: np.ndarray
    s: np.ndarray
    q: np.ndarray
    rows: tuple[np.ndarray, np.ndarray] | None
    stacked: np.ndarray | None = None


@dataclass(frozen=True)
class GatedFit:
    """What the columns depend on besides the kernels and the demonstration."""

    gate: str
    alpha: float
    formulation: str
    K: float
    D: float

    def signals(self, kernels: Kernels, u: np.ndarray, sig: Signals | None = None, spare: int = 0):
        """``phi (n, c)``, the squared norms of its ungated columns (c,), s and q (n,) at
        normalized times ``u`` (``sig``: the gate's signals there, if known). ``phi`` is the
        first n rows of an ``(n + spare, c)`` array (:attr:`Columns.stacked`)."""
        if sig is None:
            sig = gate_signals(self.gate, self.alpha, u)
        N, m = kernels.n_kernels, len(GATES[self.gate].tails)
        n = u.shape[0]
        stacked = np.empty((n + spare, N + m + 1))
        phi = stacked[:n]
        # Contiguous (numpy loops over strided rows slowly), in this thread's scratch array.
        means = kernels.means(sig.s, out=scratch((n, N)))
        norms = np.empty(N + m + 1)
        norms[:N] = np.einsum("ij,ij->j", means, means)
        np.multiply(means, sig.q[:, None], out=phi[:, :N])
        if m:
            tails = tail_signals(self.gate, u, derivative=False)[0]
            norms[N : N + m] = np.einsum("ij,ij->j", tails, tails)
            np.multiply(tails, sig.q[:, None], out=phi[:, N : N + m])
        phi[:, -1] = sig.p
        norms[-1] = sig.p @ sig.p
        return phi, norms, sig.s, sig.q

    def columns(self, kernels: Kernels, x, width: float) -> Columns:
        """The :class:`Columns` of the demonstration ``x`` (a FitSample); ``width``: the
        narrowest kernel's standard deviation in u."""
        u, f, sig = x.u, x.f_target, x.signals
        du = u[1:] - u[:-1]
        if du.max() > width:
            # Interpolate what is not the Pastor signal's share (known in closed form).
            u, f = densify_time(u, f - sig.p[:, None] * x.pastor, width)
            sig = gate_signals(self.gate, self.alpha, u)
            f = f + sig.p[:, None] * x.pastor
            du = u[1:] - u[:-1]
        spare = 2 if x.at_rest else 0
        phi, norms, s, q = self.signals(kernels, u, sig, spare)
        rows = None
        if x.at_rest:
            n = u.shape[0]
            h = 1.0 / (n - 1)
            du -= h
            uniform = np.abs(du, out=du).max() <= 1e-9 * h
            if uniform and n >= END_NODES and h <= 0.25 * width:
                grid_phi = phi
            else:  # a grid as fine as the exact rollout's steps (dmpctl.core.discrete.rollout)
                n = int(min(max(END_NODES, np.ceil(4.0 / width) + 1), 200_001))
                grid_phi = self.signals(kernels, np.linspace(0.0, 1.0, n))[0]
            rows = end_rows(
                grid_phi, grid_phi[:, -1], x, formulation=self.formulation, K=self.K, D=self.D
            )
        return Columns(phi, norms, f, s, q, rows, phi.base if spare else None)

    def weights(
        self, kernels: Kernels, samples: Sequence, width: float, regression: str, ridge: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The kernels' weights (N, d), the Pastor signal's (d,) and the tails' (m, d) (None:
        a gate without tails)."""
        cols = [self.columns(kernels, x, width) for x in samples]
        one = len(cols) == 1
        phi = cols[0].phi if one else np.concatenate([c.phi for c in cols])
        norms = np.sqrt(np.sum([c.norms for c in cols], axis=0))
        f = cols[0].f if one else np.concatenate([c.f for c in cols])
        ends = [c.rows for c in cols if c.rows is not None]
        A = np.concatenate([a for a, _ in ends]) * END_WEIGHT if ends else None
        B = np.concatenate([b for _, b in ends]) * END_WEIGHT if ends else None
        N, m = kernels.n_kernels, len(GATES[self.gate].tails)
        if regression == "ridge":
            w = _ridge(phi, norms, f, A, B, ridge, cols[0].stacked if one else None)
        else:
            s = cols[0].s if one else np.concatenate([c.s for c in cols])
            q = cols[0].q if one else np.concatenate([c.q for c in cols])
            w = _lwr(kernels.activations(s), q, f)
            # Refitted with the end rows: the last kernel's weight, the tails' and p's.
            refit = np.r_[np.argmin(kernels.centers), N : phi.shape[1]]
            w[refit[0]] = 0.0
            w = np.concatenate([w, np.zeros((phi.shape[1] - N, f.shape[1]))])
            w[refit] = _ridge(
                phi[:, refit],
                norms[refit],
                f - phi[:, :N] @ w[:N],
                None if A is None else A[:, refit],
                None if A is None else B - A[:, :N] @ w[:N],
                ridge,
            )
        return w[:N], w[-1], (w[N : N + m] if m else None)


_SCRATCH = threading.local()
#: The largest scratch array kept between calls (elements: 8 MB).
SCRATCH_LIMIT = 2**20


def scratch(shape: tuple[int, int]) -> np.ndarray:
    """An uninitialized ``shape`` array that this thread reuses from call to call.

    For a temporary that never leaves its caller: a fresh one of a few hundred kB per fit
    would be returned to the system when freed and cost its page faults again on the next
    fit (measured: 0.5 ms of a 1.3 ms learn, 1000 x 7), where the array's own arithmetic
    costs 0.1 ms. Above :data:`SCRATCH_LIMIT` elements a fresh array.
    """
    size = shape[0] * shape[1]
    if size > SCRATCH_LIMIT:
        return np.empty(shape)
    buf = getattr(_SCRATCH, "buf", None)
    if buf is None or buf.size < size:
        buf = _SCRATCH.buf = np.empty(max(size, 2**16))
    return buf[:size].reshape(shape)


def _ridge(phi, norms, f, A, B, ridge: float, stacked=None) -> np.ndarray:
    """``argmin |phi w - f|^2 + |A w - B|^2 + ridge |S w|^2`` (module docstring), (c, d);
    ``norms`` (c,): S's diagonal, the ungated columns' norms. ``stacked``: phi's array with
    A's rows to spare below it (:class:`Columns`), filled instead of a new ``[phi; A]``."""
    if A is None:
        return NormalizedGram(phi, ridge, scale=norms).solve(phi.T @ f)
    if stacked is not None and stacked.shape[0] == phi.shape[0] + A.shape[0]:
        stacked[phi.shape[0] :] = A
    else:
        stacked = np.concatenate([phi, A])
    gram = NormalizedGram(stacked, ridge, scale=norms)
    return gram.solve(phi.T @ f + A.T @ B)


def _lwr(psi: np.ndarray, q: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Locally weighted regression of each kernel on the gate (Schaal 2006, gated):
    ``w_i = sum_k psi_i(s_k) q_k f_k / sum_k psi_i(s_k) q_k^2``, psi (n, N)."""
    num = psi.T @ (q[:, None] * f)
    den = psi.T @ (q * q)
    return num / np.maximum(den, np.finfo(float).tiny)[:, None]
