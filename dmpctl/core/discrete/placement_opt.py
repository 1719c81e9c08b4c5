"""Optimized kernel placement (``placement="optimized"``, after Lauretti et al. 2017).

For a given number of kernels N, the centers and widths are chosen to fit the
demonstrations' forcing terms as well as possible, instead of being spread evenly in time.
The chosen centers and widths are stored with the primitive like any others, so rollout,
saving and reloading do not depend on how they were found.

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
:func:`dmpctl.core.discrete.fit.solve_weights`, ridge included), so only the nonlinear parameters
are optimized (variable projection): the weights are eliminated and the criterion is a
function of ``(a, b)`` alone, the demonstrations' reproduction error:

* a forcing-term residual ``r = f_target - Phi w`` moves the position by ``L (gain r)``:
  ``L`` is the response from rest of ``y'' + D y' + K y = K x`` in normalized time (per
  demonstration, exact for inputs linear between samples) and ``gain`` the factor of the
  forcing term in the formulation over K (1 for ``pastor``, ``(g - x0) / K`` for
  ``ijspeert``). Unlike ``|r|^2``, ``|L (gain r)|^2`` does not spend kernels on wiggles of
  ``f_target`` that the system filters out anyway;
* the rest of the reproduction error (finite differences, sampling: what no forcing term
  changes) is ``e = (y - x) - L (gain r)`` for the equally spaced primitive, rolled out
  exactly; the criterion ``J = sum |e + L (gain r(a, b))|^2`` is then the squared
  reproduction error, exactly at the start and to the accuracy of ``L`` elsewhere.
  Without the demonstrations (``demos`` not given) ``e`` is unknown and left out.

bench/bench_placement.py compares the three criteria (``|r|^2``, ``|L (gain r)|^2`` and
the anchored one; :data:`_CRITERION` selects one for that comparison).

Method
------
1. Start: the best, on the criterion, of the equally spaced placement and three placements
   whose center density (through the inverse cumulative distribution) follows
   ``|d f/du|``, ``|d f/du|^(1/2)`` and ``|d^2 f/du^2|^(1/3)`` of the forcing targets,
   smoothed and mixed with a uniform floor.
2. Projected Levenberg-Marquardt on the criterion with its exact variable-projection
   Jacobian (Golub and Pereyra 1973), at most ``MAX_JACOBIANS`` Jacobians: the run time is
   bounded by the work, not a clock, so the result is deterministic (bit for bit for the
   same inputs and BLAS thread count; OpenBLAS orders some sums by its thread count, which
   moves the kernels by rounding, about 1e-13). A long demonstration
   is decimated for this step to about ``ROWS_PER_KERNEL`` samples per kernel.
   (:func:`scipy.optimize.least_squares` was tried first: its trust-region step costs an
   SVD or an iterative solve of the full Jacobian, 0.1 to 2 s per iteration for a 7-D
   1000-sample demo on the 2-core development machine; here a step is the normal
   equations of ``2N - 1`` unknowns.)
3. The result is kept only if it is no worse than the equally spaced placement, with the
   weights :func:`~dmpctl.core.discrete.fit.learn` computes for each: on the reproduction RMSE over
   the demonstrations (:func:`dmpctl.core.discrete.kernel_search.pooled_rmse`, the RMSE ``learn``
   reports), or without the demonstrations on the criterion over every sample; otherwise
   the equally spaced kernels are returned (labelled ``optimized``, the strategy that
   chose them).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from dmpctl.core.basis import (
    DEFAULT_OVERLAP,
    Kernels,
    place_equal_time,
    register_placement,
    widths_from_overlap,
)
from dmpctl.errors import UsageError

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
#: Jacobians of the criterion the optimizer may evaluate (its run-time bound).
MAX_JACOBIANS = 20
#: Samples per kernel kept when a long demonstration is decimated for the optimizer.
ROWS_PER_KERNEL = 10
#: Share of the uniform floor in the initial densities.
DENSITY_FLOOR = 0.3
#: The criterion: "reproduction" (the anchored filtered residual, see the module
#: docstring), "filtered" (``|L (gain r)|^2``) or "forcing" (``|gain r|^2``). Only
#: benchmarks change it.
_CRITERION = "reproduction"
#: Ratios of activations below exp(-_CUT) are 0, as in :class:`Kernels`.
_CUT = 36.0


@dataclass
class _Problem:
    """The pooled regression data of the demonstrations and the parametrization."""

    s: np.ndarray  # (n,) phases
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
    offset: np.ndarray | None = None  # (n, d) the anchor (see anchor())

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

    def _design(self, c: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``s - c`` and the regressors ``phi``, both (n, N), as :meth:`Kernels.features`."""
        s = self.s
        diff = s[:, None] - c[None, :]
        e = diff * diff
        e *= h[None, :]
        e -= e.min(axis=1, keepdims=True)
        np.minimum(e, _CUT, out=e)
        psi = np.exp(-e)
        psi -= np.exp(-_CUT)
        np.maximum(psi, 0.0, out=psi)
        phi = psi * (s / psi.sum(axis=1))[:, None]
        return diff, phi

    def _solve(self, phi: np.ndarray) -> tuple[_Gram, np.ndarray, np.ndarray]:
        """Least-squares weights ``(N, d)`` as :func:`~dmpctl.core.discrete.fit.solve_weights` has them
        (ridge on the column-normalized regressors) and the residual ``F - phi w``."""
        gram = _Gram(phi, self.ridge)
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

    def anchor(self, kernels: Kernels, weights: np.ndarray, errors: Sequence[np.ndarray]) -> None:
        """Make the criterion the reproduction error, exactly so at ``kernels``.

        ``errors``: per demonstration, ``y - x`` of the primitive with these kernels and
        weights, on its samples. The rollout's error is ``L (gain r) + e``, where ``e``
        (the part no forcing term changes: finite differences, sampling) is found here as
        ``errors - L (gain r)``; the criterion is then ``|e + L (gain r(theta))|^2``.
        """
        self.offset = None
        base = self.position_error(self.F - kernels.forcing(self.s, weights))
        base = base.reshape(self.F.shape)
        offset = np.empty_like(self.F)
        for seg, rows, wr, err in zip(
            self.segments, self.rows, self.row_weights, errors, strict=True
        ):
            offset[seg] = wr * err[rows] - base[seg]
        self.offset = offset

    def residual(self, theta: np.ndarray) -> np.ndarray:
        c, h = self.kernels(theta)
        _, phi = self._design(c, h)
        _, _, resid = self._solve(phi)
        return self.position_error(resid)

    def residual_and_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual ``(n d,)`` and its exact variable-projection Jacobian ``(n d, 2N - 1)``."""
        c, h = self.kernels(theta)
        diff, phi = self._design(c, h)
        gram, w, resid = self._solve(phi)
        n, d = self.F.shape
        # f = s sum_j psi_j w_j / sum_j psi_j; d f / d psi_j = s / S (w_j - fbar), fbar = f / s.
        fbar = (phi @ w) / self.s[:, None]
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
        # dPhi_imp = M_imp - (Phi_im / s_i) sum_j M_ijp, M_imp = dpsi_c_im dc_m/dtheta_p +
        # dpsi_h_im dh_m/dtheta_p. The products over the samples are taken in kernel space
        # (c and h, 2N columns) and mapped to theta by the chain-rule matrix afterwards.
        both = np.concatenate([ec, eh], axis=2).reshape(n, d * 2 * n_k)
        pte = (phi.T @ both).reshape(n_k, d, 2 * n_k)
        rc = np.concatenate(
            [resid[:, :, None] * dpsi_c[:, None, :], resid[:, :, None] * dpsi_h[:, None, :]],
            axis=2,
        ).reshape(n, d * 2 * n_k)
        x = ((phi / self.s[:, None]).T @ rc).reshape(n_k, d, 2 * n_k)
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


class _Gram:
    """Solves with ``Phi^T Phi`` regularized as :func:`~dmpctl.core.discrete.fit.solve_weights` does:
    ``diag(1/scale) (Phin^T Phin + ridge I)^-1 diag(1/scale)``, ``Phin = Phi / scale``."""

    def __init__(self, phi: np.ndarray, ridge: float) -> None:
        gram = phi.T @ phi
        scale = np.sqrt(np.diag(gram))
        scale[scale == 0] = 1.0
        gram /= scale[:, None]
        gram /= scale[None, :]
        gram[np.diag_indices_from(gram)] += ridge
        self.scale = scale
        self.gram = gram

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``(Phi^T Phi)^-1 rhs`` for ``rhs (N, m)``."""
        z = rhs / self.scale[:, None]
        try:
            z = np.linalg.solve(self.gram, z)
        except np.linalg.LinAlgError:
            z = np.linalg.lstsq(self.gram, z, rcond=None)[0]
        return z / self.scale[:, None]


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
    M[:2, :2] = [[0.0, 1.0], [-K, -D]]
    M[1, 2] = K
    M[2, 3] = 1.0
    E = _expm2(M * h)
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


def _expm2(M: np.ndarray) -> np.ndarray:
    """``exp(M)`` of a small matrix: scaling and squaring with a Taylor series."""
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


def _problem(
    samples: Sequence,
    n_kernels: int,
    alpha: float,
    overlap: float,
    formulation: str,
    K: float,
    D: float,
    ridge: float,
    *,
    decimate: bool,
    filtered: bool = True,
) -> _Problem:
    """Pool the demonstrations' ``f_target`` with the gain of each row.

    The gain is ``(g.goal[2] + x0.start[2] + free[2]) / K`` of the formulation (1 for
    ``pastor``, ``(g - x0) / K`` for ``ijspeert``): a forcing-term error r moves the
    position by ``L (gain r)``. With ``decimate``, every q-th sample of a demonstration is
    kept (q the largest that leaves :data:`ROWS_PER_KERNEL` samples per kernel) and its
    rows weigh ``sqrt(q)``, so that each sample counts as much as before.
    """
    from dmpctl.core.formulation import formulation as get_formulation

    system = get_formulation(formulation, K)
    s_parts, f_parts, g_parts, segments, rows, row_weights, steps = [], [], [], [], [], [], []
    start, sample_step = 0, 0.0
    for x in samples:
        u = -np.log(x.s) / alpha
        sample_step = max(sample_step, float(np.diff(u).max()))
        q = max(1, x.s.shape[0] // (ROWS_PER_KERNEL * n_kernels)) if decimate else 1
        idx = np.arange(0, x.s.shape[0], q)
        gain = (x.goal * system.goal[2] + x.x0 * system.start[2] + system.free[2]) / K
        s_parts.append(x.s[idx])
        f_parts.append(x.f_target[idx])
        g_parts.append(np.broadcast_to(np.sqrt(q) * gain, (idx.shape[0], x.goal.shape[0])))
        segments.append(slice(start, start + idx.shape[0]))
        rows.append(idx)
        row_weights.append(float(np.sqrt(q)))
        steps.append(float(np.median(np.diff(u[idx]))))
        start += idx.shape[0]
    return _Problem(
        s=np.concatenate(s_parts),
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
    )


def _density_start(problem: _Problem, power: float, order: int) -> np.ndarray:
    """Log-gaps placing the centers with density ``|d^order f / du^order|^power`` (+ floor).

    The density is evaluated per demonstration on a common grid of normalized time,
    smoothed over half an equal kernel spacing, pooled, mixed with a uniform floor
    (share :data:`DENSITY_FLOOR`) and inverted through its cumulative distribution.
    """
    n_k = problem.n_kernels
    grid = np.linspace(0.0, 1.0, 257)
    dens = np.zeros_like(grid)
    for seg in problem.segments:
        u = -np.log(problem.s[seg]) / problem.alpha
        f = problem.F[seg] * problem.gain[seg]
        for _ in range(order):
            f = np.gradient(f, u, axis=0)
        mag = np.sqrt((f * f).sum(axis=1)) ** power
        dens += np.interp(grid, u, mag)
    width = 0.5 / (n_k - 1)
    kern = np.exp(-0.5 * ((grid[:, None] - grid[None, :]) / width) ** 2)
    dens = kern @ dens / kern.sum(axis=1)
    mean = float(np.mean(dens))
    if not np.isfinite(mean) or mean <= 0:
        return np.zeros(2 * n_k - 1)
    dens = (1.0 - DENSITY_FLOOR) * dens / mean + DENSITY_FLOOR
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]))])
    cdf /= cdf[-1]
    u = np.interp(np.linspace(0.0, 1.0, n_k), cdf, grid)
    a = np.log(np.maximum(np.diff(u), 1e-12))
    return problem.project(np.concatenate([a, np.zeros(n_k)]))


def _optimize(problem: _Problem, theta0: np.ndarray, max_jacobians: int) -> np.ndarray:
    """Refine ``theta0`` in the feasible set: projected Levenberg-Marquardt.

    Each iteration solves ``(J^T J + lambda diag(J^T J)) step = -J^T r`` for the
    parameters that the gradient does not push against a bound, projects the result
    (:meth:`_Problem.project`) and keeps it only if the criterion decreases (else lambda
    grows by 4 and the step is retried). At most ``max_jacobians`` Jacobians and
    ``4 max_jacobians`` extra residuals; it stops early when an accepted step gains less
    than 1e-5 of the criterion.
    """
    lo, hi = problem.bounds()
    theta = problem.project(theta0)
    r, J = problem.residual_and_jacobian(theta)
    cost = float(r @ r)
    lam = 1e-3
    n_jac, n_res = 1, 0
    while n_jac < max_jacobians and n_res < 4 * max_jacobians and cost > 0:
        g = J.T @ r
        A = J.T @ J
        free = ~(((theta <= lo) & (g > 0)) | ((theta >= hi) & (g < 0)))
        Af, gf = A[np.ix_(free, free)], g[free]
        diag = np.diag(Af) + 1e-12 * max(float(np.diag(Af).max(initial=0.0)), 1e-300)
        accepted = None
        while n_res < 4 * max_jacobians and lam < 1e12:
            try:
                step = np.linalg.solve(Af + lam * np.diag(diag), -gf)
            except np.linalg.LinAlgError:
                lam *= 4.0
                continue
            trial = theta.copy()
            trial[free] += step
            trial = problem.project(trial)
            r_t = problem.residual(trial)
            n_res += 1
            cost_t = float(r_t @ r_t)
            if cost_t < cost:
                accepted = trial
                break
            lam *= 4.0
        if accepted is None:
            break
        gain = (cost - cost_t) / cost
        theta, cost = accepted, cost_t
        lam = max(lam / 3.0, 1e-9)
        if gain < 1e-5:
            break
        r, J = problem.residual_and_jacobian(theta)
        n_jac += 1
    return theta


def _learned_weights(
    kernels: Kernels, samples: Sequence, alpha: float, regression: str, ridge: float
) -> np.ndarray:
    """The weights :func:`dmpctl.core.discrete.fit.learn` computes for these kernels.

    Including its densification of the regression points where kernels are narrower than
    the sample spacing.
    """
    from dmpctl.core.discrete.fit import densify, kernel_width_in_time, solve_weights

    width = kernel_width_in_time(kernels, alpha)
    dense = [densify(x, alpha, width) for x in samples]
    s = np.concatenate([x[0] for x in dense])
    f = np.concatenate([x[1] for x in dense])
    return solve_weights(kernels, s, f, regression, ridge)


def _criterion(problem: _Problem, kernels: Kernels, weights: np.ndarray) -> float:
    """The criterion (``problem`` not decimated, not anchored) for given weights."""
    r = problem.position_error(problem.F - kernels.forcing(problem.s, weights))
    return float(r @ r)


def _primitive(
    kernels: Kernels,
    weights: np.ndarray,
    samples: Sequence,
    demos: Sequence,
    formulation: str,
    alpha: float,
    K: float,
    D: float,
):
    """The primitive ``learn`` makes with these kernels and weights."""
    from dmpctl.core.discrete.model import DMP

    return DMP(
        weights=weights,
        kernels=kernels,
        formulation=formulation,
        K=float(K),
        D=float(D),
        alpha=float(alpha),
        x0=np.mean([x.x0 for x in samples], axis=0),
        goal=np.mean([x.goal for x in samples], axis=0),
        v0=np.mean([x.v0 for x in samples], axis=0),
        tau=float(np.mean([x.tau for x in samples])),
        dt=float(np.median([x.dt for x in samples])),
        names=tuple(demos[0].names),
        units=tuple(demos[0].units),
    )


def _reproduction_residual(dmp, demo) -> np.ndarray:
    """``y - x`` on the demo's samples, ``x`` the rollout of
    :func:`dmpctl.core.quality.reproduction_error`."""
    from dmpctl.core.discrete.rollout import rollout

    t = demo.t - demo.t[0]
    T = float(t[-1])
    v0 = np.gradient(demo.y, t, axis=0, edge_order=2)[0]
    traj = rollout(dmp, x0=demo.y[0], goal=demo.y[-1], duration=T, dt=T / (demo.n_steps - 1), v0=v0)
    x = traj.x
    if traj.n_steps != demo.n_steps or not np.allclose(traj.t, t, rtol=0, atol=1e-9 * T):
        x = np.stack([np.interp(t, traj.t, traj.x[:, i]) for i in range(dmp.n_dims)], axis=1)
    return demo.y - x


@register_placement("optimized")
def place_optimized(
    n_kernels: int,
    alpha: float,
    *,
    overlap: float = DEFAULT_OVERLAP,
    samples: Sequence | None = None,
    demos: Sequence | None = None,
    formulation: str = "pastor",
    K: float | None = None,
    D: float | None = None,
    regression: str = "ridge",
    ridge: float | None = None,
    max_jacobians: int = MAX_JACOBIANS,
    **_: object,
) -> Kernels:
    """Centers and widths fitted to the demonstrations (see the module docstring).

    Parameters
    ----------
    n_kernels : int
    alpha : float
        Phase constant.
    overlap : float
        Height at which neighbouring kernels cross in the starting placement; the widths
        then stay within the bounds around it.
    samples : sequence of :class:`~dmpctl.core.discrete.fit.FitSample`
        The demonstrations' regression data (:func:`dmpctl.core.discrete.fit.learn` passes them).
    demos : sequence of :class:`~dmpctl.core.demo.Demo`, optional
        The demonstrations, for the reproduction-RMSE check (``learn`` passes them);
        without them only the criterion is checked.
    formulation : {"pastor", "ijspeert"}
    K, D : float, optional
        Stiffness and damping (defaults as in :func:`~dmpctl.core.discrete.fit.learn`).
    regression : {"ridge", "lwr"}
    ridge : float, optional
        How the final weights are solved, for the comparison with equal spacing
        (default :data:`~dmpctl.core.discrete.fit.DEFAULT_RIDGE`). The optimizer itself always
        assumes ridge regression.
    max_jacobians : int
        Jacobians of the criterion the optimizer may evaluate.

    Returns
    -------
    Kernels
        With ``placement="optimized"``: the optimized kernels, or the equally spaced ones
        where those are at least as good.
    """
    from dmpctl.core.discrete.fit import DEFAULT_K, DEFAULT_RIDGE

    if not samples:
        raise UsageError("optimized kernel placement needs the demonstrations (use learn)")
    K = DEFAULT_K if K is None else float(K)
    D = 2.0 * np.sqrt(K) if D is None else float(D)
    ridge = DEFAULT_RIDGE if ridge is None else float(ridge)
    equal = place_equal_time(n_kernels, alpha, overlap=overlap)
    equal = Kernels(equal.centers, equal.widths, "optimized")
    if n_kernels < 3:
        return equal
    args = (samples, n_kernels, alpha, overlap, formulation, K, D, ridge)
    problem = _problem(*args, decimate=True, filtered=_CRITERION != "forcing")
    w_equal = _learned_weights(equal, samples, alpha, regression, ridge)
    checked = bool(demos) and len(demos) == len(samples)
    if checked:
        prim = (samples, demos, formulation, alpha, K, D)
        dmp_equal = _primitive(equal, w_equal, *prim)
    if checked and _CRITERION == "reproduction":
        problem.anchor(equal, w_equal, [_reproduction_residual(dmp_equal, d) for d in demos])
    starts = [problem.project(np.zeros(2 * n_kernels - 1))]
    starts += [_density_start(problem, p, o) for p, o in ((1.0, 1), (0.5, 1), (1.0 / 3.0, 2))]
    costs = [float(np.sum(problem.residual(th) ** 2)) for th in starts]
    theta = _optimize(problem, starts[int(np.argmin(costs))], max_jacobians)
    c, h = problem.kernels(theta)
    best = Kernels(c, h, "optimized")
    w_best = _learned_weights(best, samples, alpha, regression, ridge)
    if checked:
        from dmpctl.core.discrete.kernel_search import pooled_rmse

        rmse_best = pooled_rmse(_primitive(best, w_best, *prim), demos)
        better = rmse_best <= pooled_rmse(dmp_equal, demos)
    else:
        full = _problem(*args, decimate=False, filtered=_CRITERION != "forcing")
        better = _criterion(full, best, w_best) <= _criterion(full, equal, w_equal)
    return best if better else equal
