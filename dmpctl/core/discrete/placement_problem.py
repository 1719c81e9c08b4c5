"""The criterion of optimized kernel placement: parametrization, residual, exact Jacobian.

Parametrization
---------------
In normalized time ``u = t / tau`` the first and last centers stay at ``u = 0`` and
``u = 1`` (as with ``time`` placement) and the ``N - 1`` gaps between them are
``exp(a_k) / sum_m exp(a_m)``: the centers stay ordered and span the movement whatever
``a`` is. The widths are those of :func:`~dmpctl.core.basis.widths_from_overlap` for the
current centers (the requested overlap with the next kernel) times ``exp(-2 b_j)``: a
kernel's spread in time scales by ``exp(b_j)``. ``a = b = 0`` is exactly the equally
spaced ``time`` placement. The parameters are bounded, which is what keeps the kernels
from collapsing onto a few samples and fitting noise:

* ``|a_k| <= GAP_BOUND``: any two gaps stay within a factor ``exp(2 GAP_BOUND)`` = 9;
* ``-NARROW_BOUND <= b_j <= WIDE_BOUND``: a kernel is at most 2 times narrower than the
  requested overlap makes it (neighbours still cross at ``overlap**4`` of their peak or
  more: 0.41 for the default 0.8, 0.06 for 0.5) and at most 4 times wider;
* every kernel's standard deviation in time is at least ``MIN_SPREAD_SAMPLES`` times the
  longest sample interval of the demonstrations (raised if needed after every step), so
  that samples constrain every kernel (``learn`` need not densify them).

Criterion
---------
For given kernels the weights are a linear least-squares problem (as in
:func:`dmpctl.core.regression.solve_weights`, ridge included), so only the nonlinear
parameters are optimized (variable projection): the weights are eliminated and the
criterion is a function of ``(a, b)`` alone, the demonstrations' reproduction error:

* a forcing-term residual ``r = f_target - Phi w`` moves the position by ``L (gain r)``:
  ``L`` is the response from rest of ``y'' + D y' + K y = K x`` in normalized time (per
  demonstration, exact for inputs linear between samples) and ``gain`` the factor of the
  forcing term in the formulation over K (1 for ``pastor``, ``(g - x0) / K`` for
  ``ijspeert``). Unlike ``|r|^2``, ``|L (gain r)|^2`` does not spend kernels on wiggles of
  ``f_target`` that the system filters out anyway;
* the rest of the reproduction error (finite differences, sampling: what no forcing term
  changes) is ``e = (y - x) - L (gain r)`` for a reference primitive learned from the
  same demonstrations, rolled out exactly; the criterion ``J = sum |e + L (gain r(a, b))|^2``
  is then the squared reproduction error, exactly at the reference's kernels and to the
  accuracy of ``L`` elsewhere. Without the demonstrations ``e`` is unknown and left out.

:data:`CRITERIA` names these three (``forcing``: ``|gain r|^2``, ``filtered``:
``|L (gain r)|^2``, ``reproduction``: the anchored one, the default);
bench/bench_placement.py compares them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from dmpctl.core.basis import Kernels, widths_from_overlap
from dmpctl.core.formulation import formulation as get_formulation
from dmpctl.core.gating import gates_of_phase, tail_signals
from dmpctl.core.lti import expm_small, system_matrix
from dmpctl.core.regression import NormalizedGram

#: Bound on the log-gaps: any two center gaps stay within a factor exp(2 GAP_BOUND) = 9.
GAP_BOUND = float(np.log(3.0))
#: A kernel's spread in time is at least exp(-NARROW_BOUND) = 1/2 of the spread the
#: requested overlap gives it ...
NARROW_BOUND = float(np.log(2.0))
#: ... and at most exp(WIDE_BOUND) = 4 times that spread.
WIDE_BOUND = float(np.log(4.0))
#: Smallest standard deviation of a kernel in time, in (the longest) sample intervals of
#: the demonstrations: learn then never needs to densify the regression points.
MIN_SPREAD_SAMPLES = 1.5
#: Samples per kernel kept when a long demonstration is decimated for the optimizer.
ROWS_PER_KERNEL = 10
#: The criteria (see the module docstring); the first is the default.
CRITERIA = ("reproduction", "filtered", "forcing")
#: Ratios of activations below exp(-_CUT) are 0, as in :class:`Kernels`.
_CUT = 36.0


@dataclass(frozen=True)
class Problem:
    """The pooled regression data of the demonstrations and the parametrization.

    Built by :func:`build_problem`; ``offset`` is the anchor (:meth:`anchored`).
    """

    s: np.ndarray  # (n,) phases
    z: np.ndarray  # (n,) the gate (dmpctl.core.gating; s itself for the ungated form)
    F: np.ndarray  # (n, d) f_target
    gain: np.ndarray  # (n, d) how much a forcing error moves the position, per row
    segments: list[slice]  # one per demonstration, into the rows
    rows: list[np.ndarray]  # per demonstration: its samples kept as rows
    row_weights: list[float]  # per demonstration: sqrt(samples per row)
    steps: list[float]  # per demonstration: its (median) row interval in u
    alpha: float
    overlap: float
    K: float
    D: float
    n_kernels: int
    ridge: float
    min_spread: float  # smallest kernel standard deviation in u
    filtered: bool = True
    offset: np.ndarray | None = None  # (n, d) the anchor (see anchored())
    gated: bool = False  # the ridge scaled by the ungated regressors (solve_weights)

    # -- kernels from the parameters ------------------------------------------------------

    def kernels(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centers and widths for ``theta = (a (N-1,), b (N,))``."""
        n = self.n_kernels
        a, b = theta[: n - 1], theta[n - 1 :]
        g = np.exp(a)
        u = np.concatenate([[0.0], np.cumsum(g)]) / g.sum()
        u[-1] = 1.0
        c = np.exp(-self.alpha * u)
        h = widths_from_overlap(c, self.overlap) * np.exp(-2.0 * b)
        return c, h

    def chain_matrix(self, theta: np.ndarray) -> np.ndarray:
        """``[dc/dtheta; dh/dtheta]``, shape (2N, 2N - 1): :meth:`chain` as a matrix."""
        n = self.n_kernels
        eye = np.eye(n)
        return np.concatenate([self.chain(theta, eye, 0 * eye), self.chain(theta, 0 * eye, eye)])

    def chain(self, theta: np.ndarray, dc: np.ndarray, dh: np.ndarray) -> np.ndarray:
        """Derivatives with respect to ``theta`` from those with respect to c and h.

        ``dc, dh (..., N)``: derivatives of some quantities with respect to each center and
        width. Returns ``(..., 2N - 1)``: ``sum_j dc_j dc_j/dtheta_p + dh_j dh_j/dtheta_p``,
        in O(N) per quantity (the centers depend on every gap only through a cumulative
        sum and a normalization).
        """
        n = self.n_kernels
        a = theta[: n - 1]
        c, h = self.kernels(theta)
        g = np.exp(a)
        total = g.sum()
        u = -np.log(c) / self.alpha
        gap = c[:-1] - c[1:]  # c decreases
        gap = np.append(gap, gap[-1])
        out = np.empty(dc.shape[:-1] + (2 * n - 1,))
        # h_j = H exp(-2 b_j) / gap_j^2: dh_j/db_j = -2 h_j.
        out[..., n - 1 :] = dh * (-2.0 * h)
        # dh_j = -2 h_j / gap_j d(gap_j), gap_j = c_j - c_{j+1} (the last kernel uses the
        # previous gap): the coefficient of each d(c_k).
        beta = dh * (-2.0 * h / gap)
        coef = dc.copy()
        coef[..., :-1] += beta[..., :-1]
        coef[..., 1:] -= beta[..., :-1]
        coef[..., -2] += beta[..., -1]
        coef[..., -1] -= beta[..., -1]
        # dc_k/da_m = -alpha c_k g_m (1[m < k] - u_k) / total
        coef *= -self.alpha * c
        # sum over k > m of coef_k, minus sum over k of coef_k u_k
        upto = np.cumsum(coef, axis=-1)
        rest = upto[..., -1:] - upto[..., :-1]
        rest -= (coef * u).sum(axis=-1, keepdims=True)
        out[..., : n - 1] = rest * (g / total)
        return out

    # -- the criterion --------------------------------------------------------------------

    def _design(self, c: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, ...]:
        """``s - c``, the regressors ``phi = z m`` and the kernels' shares ``m = psi / sum
        psi``, each (n, N), as :meth:`Kernels.means`."""
        s = self.s
        diff = s[:, None] - c[None, :]
        e = diff * diff
        e *= h[None, :]
        e -= e.min(axis=1, keepdims=True)
        np.minimum(e, _CUT, out=e)
        psi = np.exp(-e)
        psi -= np.exp(-_CUT)
        np.maximum(psi, 0.0, out=psi)
        psi /= psi.sum(axis=1, keepdims=True)
        return diff, psi * self.z[:, None], psi

    def _solve(self, phi: np.ndarray, means: np.ndarray):
        """Least-squares weights ``(N, d)`` as ridge regression has them
        (:func:`~dmpctl.core.regression.solve_weights`) and the residual ``F - phi w``."""
        gram = NormalizedGram(phi, self.ridge, means if self.gated else None)
        w = gram.solve(phi.T @ self.F)
        return gram, w, self.F - phi @ w

    def filter(self, x: np.ndarray) -> np.ndarray:
        """``L x`` along the rows, per demonstration (x is (n, ...)); identity if unfiltered."""
        if not self.filtered:
            return x
        out = np.empty_like(x)
        for seg, step in zip(self.segments, self.steps, strict=True):
            out[seg] = _system_response(x[seg], self.K, self.D, step)
        return out

    def position_error(self, resid: np.ndarray) -> np.ndarray:
        """The criterion's residual ``(n d,)`` for a forcing-term residual ``(n, d)``."""
        out = self.filter(self.gain * resid)
        if self.offset is not None:
            out += self.offset
        return out.ravel()

    def anchored(
        self, kernels: Kernels, weights: np.ndarray, errors: Sequence[np.ndarray]
    ) -> Problem:
        """This criterion made the reproduction error, exactly so at ``kernels``.

        ``errors``: per demonstration, ``y - x`` of the primitive with these kernels and
        weights, on its samples. The rollout's error is ``L (gain r) + e``, where ``e``
        (the part no forcing term changes: finite differences, sampling) is found here as
        ``errors - L (gain r)``; the criterion is then ``|e + L (gain r(theta))|^2``.
        """
        plain = replace(self, offset=None)
        forcing = self.z[:, None] * (kernels.means(self.s) @ weights)
        base = plain.position_error(self.F - forcing)
        base = base.reshape(self.F.shape)
        offset = np.empty_like(self.F)
        for seg, rows, wr, err in zip(
            self.segments, self.rows, self.row_weights, errors, strict=True
        ):
            offset[seg] = wr * err[rows] - base[seg]
        return replace(self, offset=offset)

    def residual(self, theta: np.ndarray) -> np.ndarray:
        c, h = self.kernels(theta)
        _, phi, means = self._design(c, h)
        _, _, resid = self._solve(phi, means)
        return self.position_error(resid)

    def residual_and_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual ``(n d,)`` and its exact variable-projection Jacobian ``(n d, 2N - 1)``."""
        c, h = self.kernels(theta)
        diff, phi, means = self._design(c, h)
        gram, w, resid = self._solve(phi, means)
        n, d = self.F.shape
        # f = z sum_j psi_j w_j / sum_j psi_j; d f / d psi_j = z / S (w_j - fbar), fbar = f / z.
        fbar = means @ w
        dpsi_c = 2.0 * h[None, :] * diff * phi  # (d psi_j / d c_j) s / (S psi_j) psi_j
        dpsi_h = -(diff * diff) * phi
        # d f_id / d c_j = dpsi_c_ij (w_jd - fbar_id), likewise for h; laid out (i, d, j):
        # T = chain(E) is d f / d theta with the weights held.
        n_k = c.shape[0]
        spread = w.T[None, :, :] - fbar[:, :, None]
        ec = dpsi_c[:, None, :] * spread
        eh = dpsi_h[:, None, :] * spread
        # Golub-Pereyra: dr/dtheta_p = -(I - Pr) T_p - pinv(Phi)^T dPhi_p^T r, with
        # Pr = Phi pinv(Phi) the projection onto the regressors (the ridge is neglected) and
        # pinv(Phi)^T = Phi (Phi^T Phi)^-1, so that
        #     -dr/dtheta = T - Phi (Phi^T Phi)^-1 (Phi^T T - G),  G_p = dPhi_p^T r.
        # dPhi_imp = M_imp - (Phi_im / z_i) sum_j M_ijp, M_imp = dpsi_c_im dc_m/dtheta_p +
        # dpsi_h_im dh_m/dtheta_p. The products over the samples are taken in kernel space
        # (c and h, 2N columns) and mapped to theta by the chain-rule matrix afterwards.
        both = np.concatenate([ec, eh], axis=2).reshape(n, d * 2 * n_k)
        pte = (phi.T @ both).reshape(n_k, d, 2 * n_k)
        rc = np.concatenate(
            [resid[:, :, None] * dpsi_c[:, None, :], resid[:, :, None] * dpsi_h[:, None, :]],
            axis=2,
        ).reshape(n, d * 2 * n_k)
        x = (means.T @ rc).reshape(n_k, d, 2 * n_k)
        eye = np.eye(n_k)
        ar = dpsi_c.T @ resid  # (N, d)
        br = dpsi_h.T @ resid
        x[:, :, :n_k] -= ar[:, :, None] * eye[:, None, :]
        x[:, :, n_k:] -= br[:, :, None] * eye[:, None, :]
        # Phi^T T - G = chain(Phi^T E) + chain(x)
        pte += x
        chain = self.chain_matrix(theta)  # (2N, P)
        P = chain.shape[1]
        z = (pte.reshape(n_k * d, 2 * n_k) @ chain).reshape(n_k, d * P)
        z = gram.solve(z)
        jac = (both.reshape(n * d, 2 * n_k) @ chain).reshape(n, d, P)
        jac -= (phi @ z).reshape(n, d, P)
        jac *= -self.gain[:, :, None]
        jac = self.filter(jac).reshape(n * d, P)
        return self.position_error(resid), jac

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of theta."""
        n = self.n_kernels
        lo = np.concatenate([np.full(n - 1, -GAP_BOUND), np.full(n, -NARROW_BOUND)])
        hi = np.concatenate([np.full(n - 1, GAP_BOUND), np.full(n, WIDE_BOUND)])
        return lo, hi

    def project(self, theta: np.ndarray) -> np.ndarray:
        """Into the feasible set: log-gaps centered (which does not change the kernels) and
        clipped, log-width factors clipped and raised to the minimum spread."""
        n = self.n_kernels
        lo, hi = self.bounds()
        theta = theta.copy()
        theta[: n - 1] -= theta[: n - 1].mean()
        theta = np.clip(theta, lo, hi)
        zero = theta.copy()
        zero[n - 1 :] = 0.0
        c, h0 = self.kernels(zero)
        spread0 = 1.0 / (self.alpha * c * np.sqrt(2.0 * h0))  # std in u at b = 0
        floor = np.minimum(np.log(self.min_spread / spread0), WIDE_BOUND)
        theta[n - 1 :] = np.maximum(theta[n - 1 :], floor)
        return theta


def build_problem(
    samples: Sequence,
    reference,
    n_kernels: int,
    alpha: float,
    overlap: float,
    ridge: float,
    *,
    decimate: bool,
    filtered: bool = True,
) -> Problem:
    """Pool the demonstrations' ``f_target`` with the gain of each row.

    ``samples`` are the demonstrations' :class:`~dmpctl.core.discrete.fit.FitSample`;
    ``reference`` a primitive learned from them (a DMP), whose formulation, stiffness and
    damping they were computed with. ``filtered=False`` leaves ``L`` out (the
    ``forcing`` criterion).

    The gain is ``(g.goal[2] + x0.start[2] + free[2]) / K`` of the formulation (1 for
    ``pastor``, ``(g - x0) / K`` for ``ijspeert``): a forcing-term error r moves the
    position by ``L (gain r)``. With ``decimate``, every q-th sample of a demonstration is
    kept (q the largest that leaves :data:`ROWS_PER_KERNEL` samples per kernel) and its
    rows weigh ``sqrt(q)``, so that each sample counts as much as before.
    """
    K, D = reference.K, reference.D
    system = get_formulation(reference.formulation, K)
    s_parts, z_parts, f_parts, g_parts, segments, rows, row_weights, steps = ([] for _ in range(8))
    start, sample_step = 0, 0.0
    for x in samples:
        u = -np.log(x.s) / alpha
        sample_step = max(sample_step, float(np.diff(u).max()))
        q = max(1, x.s.shape[0] // (ROWS_PER_KERNEL * n_kernels)) if decimate else 1
        idx = np.arange(0, x.s.shape[0], q)
        gain = (x.goal * system.goal[2] + x.x0 * system.start[2] + system.free[2]) / K
        s_parts.append(x.s[idx])
        z_parts.append(x.z[idx])
        f_parts.append(x.f_target[idx])
        if reference.pastor_weights is not None:
            # The Pastor signal's share, as the reference fitted it: the kernels fit the rest.
            p = gates_of_phase(reference.gate, alpha, x.s[idx])[0]
            f_parts[-1] = f_parts[-1] - p[:, None] * reference.pastor_weights
        if reference.tail_weights is not None:  # and the tail signals' q u^k
            tails = tail_signals(reference.gate, u[idx])[0]
            f_parts[-1] = f_parts[-1] - x.z[idx, None] * (tails @ reference.tail_weights)
        g_parts.append(np.broadcast_to(np.sqrt(q) * gain, (idx.shape[0], x.goal.shape[0])))
        segments.append(slice(start, start + idx.shape[0]))
        rows.append(idx)
        row_weights.append(float(np.sqrt(q)))
        steps.append(float(np.median(np.diff(u[idx]))))
        start += idx.shape[0]
    return Problem(
        s=np.concatenate(s_parts),
        z=np.concatenate(z_parts),
        F=np.ascontiguousarray(np.concatenate(f_parts)),
        gain=np.ascontiguousarray(np.concatenate(g_parts)),
        segments=segments,
        rows=rows,
        row_weights=row_weights,
        steps=steps,
        alpha=alpha,
        overlap=overlap,
        K=K,
        D=D,
        n_kernels=n_kernels,
        ridge=ridge,
        min_spread=MIN_SPREAD_SAMPLES * sample_step,
        filtered=filtered,
        gated=reference.gate != "phase",
    )


def _system_response(x: np.ndarray, K: float, D: float, h: float) -> np.ndarray:
    """Response from rest of ``y'' + D y' + K y = K x`` to ``x`` sampled with step h (rows).

    Exact for the input interpolated linearly between samples (first-order hold; error
    O(h^2), no delay). Evaluated in blocks of rows: within a block a lower triangular
    matrix product, between blocks the 2-element state is carried over; no per-row loop.
    """
    T, O, first, A_B, ctrl, first_ctrl = _block_filter(float(K), float(D), float(h))
    B = T.shape[0]
    n = x.shape[0]
    flat = x.reshape(n, -1)
    out = np.empty_like(flat)
    # State z_k minus the contribution of the input x_k (added within the block).
    state = -np.outer(first_ctrl, flat[0])  # at rest: no input before the first sample
    for k0 in range(0, n, B):
        k1 = min(n, k0 + B)
        m = k1 - k0
        blk = flat[k0:k1]
        y = T[:m, :m] @ blk
        if k0:
            y += O[:m] @ state
        else:
            y -= np.outer(first[:m], blk[0])
        out[k0:k1] = y
        if k1 < n:
            state = A_B @ state + ctrl @ blk
    return out.reshape(x.shape)


#: Rows per block of :func:`_system_response`.
_BLOCK = 32


@lru_cache(maxsize=64)
def _block_filter(K: float, D: float, h: float) -> tuple[np.ndarray, ...]:
    """Block matrices of the first-order-hold discretization of ``y'' + D y' + K y = K x``.

    ``z = (y, y')``; over a step with the input linear from ``x_k`` to ``x_{k+1}``,
    ``z_{k+1} = A z_k + G0 x_k + G1 x_{k+1}`` (from the exponential of the system
    augmented with the input and its slope). Returns, for blocks of B rows:
    ``T (B, B)`` (``y`` from the block's inputs), ``O (B, 2)`` (``y`` from the carried
    state), ``first (B,)`` (the ``G1`` term of the very first input, which has no step
    before it), ``A^B``, ``ctrl (2, B)`` (the carried state from the block's inputs) and
    ``G1``.
    """
    M = np.zeros((4, 4))
    M[:2, :2] = system_matrix(K, D)
    M[1, 2] = K
    M[2, 3] = 1.0
    E = expm_small(M * h)
    A = E[:2, :2]
    e1, e2 = E[:2, 2], E[:2, 3] / h  # input x_k and slope (x_{k+1} - x_k) / h
    G0, G1 = e1 - e2, e2
    B = _BLOCK
    powers = [np.eye(2)]
    for _ in range(B):
        powers.append(A @ powers[-1])
    T = np.zeros((B, B))
    for m in range(B):
        for j in range(m + 1):
            v = powers[m - j] @ G1
            if j < m:
                v = v + powers[m - 1 - j] @ G0
            T[m, j] = v[0]
    O = np.array([powers[m][0] for m in range(B)])
    first = np.array([(powers[m] @ G1)[0] for m in range(B)])
    ctrl = np.stack([powers[B - 1 - j] @ G0 + powers[B - j] @ G1 for j in range(B)], axis=1)
    out = (T, O, first, powers[B], ctrl, G1)
    for a in out:
        a.setflags(write=False)
    return out
