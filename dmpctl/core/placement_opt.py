"""Optimized kernel placement (``placement="optimized"``, after Lauretti et al. 2017).

For a given number of kernels N, the centers and widths are chosen to minimize how badly
the demonstrations' forcing terms are fitted, instead of being spread evenly in time.

Parametrization
---------------
In normalized time ``u = t / tau`` the first and last centers stay at ``u = 0`` and
``u = 1`` (as with ``time`` placement) and the ``N - 1`` gaps between them are
``exp(a_k) / sum_m exp(a_m)``: the centers stay ordered and span the movement whatever
``a`` is. The widths are those of :func:`~dmpctl.core.basis.widths_from_overlap` for the
current centers, times ``exp(-2 b_j)`` (a kernel's spread in time scales by ``exp(b_j)``).
``a = b = 0`` is exactly the equally spaced ``time`` placement. Both are bounded:
``|a_k| <= GAP_BOUND`` (any two gaps within a factor ``exp(2 GAP_BOUND)``) and
``|b_j| <= WIDTH_BOUND`` (with the default overlap 0.5, neighbours cross between
``0.5**4 = 0.06`` and ``0.5**0.25 = 0.84`` of their peak). The bounds are what keeps the
kernels from shrinking onto single samples and fitting noise.

Criterion
---------
For given kernels the weights are a linear least-squares fit (as in
:func:`dmpctl.core.fit.solve_weights`), so only the nonlinear parameters are optimized
(variable projection): the criterion is the fit residual of the pooled ``f_target`` of
every demonstration, ``J(a, b) = min_w sum (gain_d (f_target - Phi(a, b) w))^2``, each
dimension weighted by the factor ``gain_d`` with which its forcing term drives the
position (1 for ``pastor``, ``|g - x0|`` for ``ijspeert``), so that dimensions count as
they do in the reproduction error.

The residual is passed through the transformation system itself: a forcing-term error
``r(u)`` moves the position by ``x_err = L r``, where ``L`` is the critically damped
second-order low-pass ``dv/du = -K x - D v + K r`` (zero initial state, per
demonstration). Minimizing ``|L r|^2`` rather than ``|r|^2`` targets what the
reproduction error measures, and does not waste kernels on wiggles of ``f_target`` that
the system filters out anyway.

Method
------
1. Candidates for the start: the equally spaced placement and placements whose density
   (via the inverse cumulative distribution) follows ``|d f_target / du|`` and its
   curvature, mixed with a uniform floor; the start is the one with the lowest criterion.
2. :func:`scipy.optimize.least_squares` (trust region reflective, within the bounds) with
   the Kaufman variable-projection Jacobian (the weights held at their least-squares
   value; exact up to a term that vanishes with the residual), a bounded number of
   evaluations: the run time is bounded and the result deterministic (no wall-clock cut).
3. The result is kept only if it is no worse than the equally spaced placement on both the
   regression criterion with the weights :func:`~dmpctl.core.fit.solve_weights` computes
   and the reproduction RMSE over the demonstrations (the definition of
   :func:`dmpctl.core.kernel_search.pooled_rmse`); otherwise the equally spaced kernels
   are returned (still labelled ``optimized``, the strategy that chose them).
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
#: Bound on the log-width factors: a kernel's spread in time is 1/2 to 2 times the
#: spread that gives the requested overlap with its neighbour.
WIDTH_BOUND = float(np.log(2.0))
#: Jacobians of the criterion the optimizer may evaluate (its run time bound).
MAX_JACOBIANS = 20
#: Share of the uniform floor in the initial density.
DENSITY_FLOOR = 0.3
#: Ratios of activations below exp(-_CUT) are 0, as in :class:`Kernels`.
_CUT = 36.0


@dataclass
class _Problem:
    """The pooled regression data of the demonstrations, weighted per dimension."""

    s: np.ndarray  # (n,) phases
    F: np.ndarray  # (n, d) gain-weighted f_target
    segments: list[slice]  # one per demonstration, into the rows
    steps: list[float]  # per demonstration: its sample interval in u
    alpha: float
    overlap: float
    K: float
    D: float
    n_kernels: int
    gamma: np.ndarray  # (d,) the gains the rows of F are weighted with
    ridge: float
    filtered: bool = True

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

    def _design(self, c: np.ndarray, h: np.ndarray):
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
        """Least-squares weights ``(N, d)`` as :func:`~dmpctl.core.fit.solve_weights` has them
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

    def residual(self, theta: np.ndarray) -> np.ndarray:
        c, h = self.kernels(theta)
        _, phi = self._design(c, h)
        _, _, resid = self._solve(phi)
        return self.filter(resid).ravel()

    def residual_and_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual ``(n d,)`` and its Kaufman variable-projection Jacobian ``(n d, 2N - 1)``."""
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
        # dpsi_h_im dh_m/dtheta_p; every product with the chain rule is taken in kernel
        # space first (N columns, not 2N - 1), and the filter too (it acts on rows).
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
        z = self.chain(theta, pte[:, :, :n_k], pte[:, :, n_k:])
        P = z.shape[-1]
        z = gram.solve(z.reshape(n_k, d * P))
        jac = self.chain(theta, self.filter(ec), self.filter(eh)).reshape(n, d * P)
        jac -= self.filter(phi) @ z
        jac = jac.reshape(n * d, P)
        np.negative(jac, out=jac)
        return self.filter(resid).ravel(), jac


class _Gram:
    """Solves with ``Phi^T Phi`` regularized as :func:`~dmpctl.core.fit.solve_weights` does:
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

    The system is the cascade ``K / ((s - p1)(s - p2))`` of two first-order lags at the
    roots of ``s^2 + D s + K`` (complex for an underdamped system), each integrated by
    the rectangle rule ``y_k = sum_{j <= k} exp(p (k - j) h) h x_j``: a cumulative sum,
    restarted in blocks that keep ``exp(-p j h)`` below ``e^30``. First order in h; this
    is a criterion, not a rollout.
    """
    disc = np.sqrt(complex(0.25 * D * D - K))
    poles = (-0.5 * D + disc, -0.5 * D - disc)
    real = all(abs(p.imag) == 0.0 for p in poles)
    y = x.astype(float if real else complex)
    for p in poles:
        p = p.real if real else p
        y = _first_order(y, p, h)
    if not real:
        y = y.real
    y *= K
    return y


def _first_order(x: np.ndarray, p: complex, h: float) -> np.ndarray:
    """``y_k = sum_{j <= k} exp(p (k - j) h) h x_j`` along the rows."""
    n = x.shape[0]
    rate = max(-float(np.real(p)), 1e-12) * h
    block = max(1, min(n, int(30.0 / rate)))
    out = np.empty_like(x)
    shape = (-1,) + (1,) * (x.ndim - 1)
    carry = None
    for k0 in range(0, n, block):
        k1 = min(n, k0 + block)
        j = np.arange(k1 - k0) * h
        grow = np.exp(-p * j).reshape(shape)
        decay = np.exp(p * j).reshape(shape)
        acc = np.cumsum(x[k0:k1] * (h * grow), axis=0)
        if carry is not None:
            acc += np.exp(p * h) * carry
        acc *= decay
        out[k0:k1] = acc
        carry = acc[-1]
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
    filtered: bool = True,
) -> _Problem:
    """Pool the demonstrations' ``f_target``, each dimension weighted by its gain."""
    from dmpctl.core.formulation import formulation as get_formulation

    system = get_formulation(formulation, K)
    gains = []
    for x in samples:
        gain = x.goal * system.goal[2] + x.x0 * system.start[2] + system.free[2]
        gains.append(np.abs(np.broadcast_to(gain, x.goal.shape)))
    gamma = np.sqrt(np.mean(np.square(gains), axis=0))
    top = gamma.max()
    gamma = gamma / top if top > 0 else np.ones_like(gamma)
    s = np.concatenate([x.s for x in samples])
    F = np.concatenate([x.f_target for x in samples]) * gamma[None, :]
    segments, steps, start = [], [], 0
    for x in samples:
        n = x.s.shape[0]
        segments.append(slice(start, start + n))
        steps.append(float(np.median(np.diff(-np.log(x.s) / alpha))))
        start += n
    return _Problem(s, F, segments, steps, alpha, overlap, K, D, n_kernels, gamma, ridge, filtered)


def _density_start(problem: _Problem, power: float, order: int) -> np.ndarray:
    """Log-gaps placing the centers with density ``|d^order f / du^order|^power`` (+ floor).

    The density is evaluated per demonstration on a common grid of normalized time,
    smoothed over about one equal kernel spacing, pooled, mixed with a uniform floor
    (share :data:`DENSITY_FLOOR`) and inverted through its cumulative distribution.
    """
    n_k = problem.n_kernels
    grid = np.linspace(0.0, 1.0, 513)
    dens = np.zeros_like(grid)
    for seg in problem.segments:
        u = -np.log(problem.s[seg]) / problem.alpha
        f = problem.F[seg]
        for _ in range(order):
            f = np.gradient(f, u, axis=0, edge_order=1)
        mag = np.sqrt((f * f).sum(axis=1)) ** power
        dens += np.interp(grid, u, mag)
    width = 0.5 / (n_k - 1)
    kern = np.exp(-0.5 * ((grid[:, None] - grid[None, :]) / width) ** 2)
    dens = kern @ dens / kern.sum(axis=1)
    mean = np.trapezoid(dens, grid)
    if not np.isfinite(mean) or mean <= 0:
        return np.zeros(2 * n_k - 1)
    dens = (1.0 - DENSITY_FLOOR) * dens / mean + DENSITY_FLOOR
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(grid))])
    cdf /= cdf[-1]
    u = np.interp(np.linspace(0.0, 1.0, n_k), cdf, grid)
    a = np.log(np.maximum(np.diff(u), 1e-12))
    a = np.clip(a - a.mean(), -GAP_BOUND, GAP_BOUND)
    return np.concatenate([a, np.zeros(n_k)])


def _bounds(n_kernels: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.concatenate([np.full(n_kernels - 1, -GAP_BOUND), np.full(n_kernels, -WIDTH_BOUND)])
    return lo, -lo


def _project(theta: np.ndarray, n_kernels: int) -> np.ndarray:
    """Into the bounds, the log-gaps centered first (which does not change the kernels)."""
    lo, hi = _bounds(n_kernels)
    theta = theta.copy()
    theta[: n_kernels - 1] -= theta[: n_kernels - 1].mean()
    return np.clip(theta, lo, hi)


def _optimize(problem: _Problem, theta0: np.ndarray, max_jacobians: int) -> np.ndarray:
    """Refine ``theta0`` within the bounds: projected Levenberg-Marquardt.

    Each iteration solves the damped normal equations ``(J^T J + lambda diag(J^T J)) step =
    -J^T r`` for the parameters not held at a bound by the gradient, and keeps the step only
    if the criterion decreases (else the damping grows). At most ``max_jacobians``
    Jacobians and ``4 max_jacobians`` residuals are evaluated; no wall-clock limit, so the
    result is deterministic.
    """
    n_k = problem.n_kernels
    lo, hi = _bounds(n_k)
    theta = _project(theta0, n_k)
    r, J = problem.residual_and_jacobian(theta)
    cost = float(r @ r)
    lam = 1e-3
    n_jac, n_res = 1, 0
    while n_jac < max_jacobians and n_res < 4 * max_jacobians:
        g = J.T @ r
        A = J.T @ J
        held = ((theta <= lo) & (g > 0)) | ((theta >= hi) & (g < 0))
        free = ~held
        Af, gf = A[np.ix_(free, free)], g[free]
        diag = np.diag(Af).copy()
        diag += 1e-12 * max(float(diag.max()), 1e-300)
        improved = False
        while n_res < 4 * max_jacobians:
            M = Af + lam * np.diag(diag)
            try:
                step = np.linalg.solve(M, -gf)
            except np.linalg.LinAlgError:
                lam *= 4.0
                continue
            trial = theta.copy()
            trial[free] += step
            trial = _project(trial, n_k)
            r_t = problem.residual(trial)
            n_res += 1
            cost_t = float(r_t @ r_t)
            if cost_t < cost:
                improved = True
                break
            lam *= 4.0
            if lam > 1e12:
                break
        if not improved:
            break
        decrease = (cost - cost_t) / cost
        theta = trial
        cost = cost_t
        lam = max(lam / 3.0, 1e-9)
        if decrease < 1e-5:
            break
        r, J = problem.residual_and_jacobian(theta)
        n_jac += 1
    return theta


def _criterion(problem: _Problem, kernels: Kernels, samples: Sequence, regression: str, ridge):
    """The criterion with the weights :func:`~dmpctl.core.fit.solve_weights` computes.

    Returns the criterion and the weights (unweighted by the gains, as ``learn`` has them).
    """
    from dmpctl.core.fit import solve_weights

    s = np.concatenate([x.s for x in samples])
    f = np.concatenate([x.f_target for x in samples])
    w = solve_weights(kernels, s, f, regression, ridge)
    r = problem.filter((f - kernels.forcing(s, w)) * problem.gamma[None, :])
    return float(np.sum(r * r)), w


def _reproduction_rmse(kernels, weights, demos, samples, formulation, alpha, K, D) -> float:
    """The pooled reproduction RMSE of the primitive these kernels and weights make."""
    from dmpctl.core.kernel_search import pooled_rmse
    from dmpctl.core.primitive import DMP

    d = weights.shape[1]
    dmp = DMP(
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
        names=tuple(demos[0].names) if demos else tuple(f"y{i}" for i in range(d)),
        units=tuple(demos[0].units) if demos else ("",) * d,
    )
    return pooled_rmse(dmp, demos)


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
    """Centers and widths that fit the demonstrations' forcing terms best (module docstring).

    Parameters
    ----------
    n_kernels : int
    alpha : float
        Phase constant.
    overlap : float
        Height at which neighbouring kernels cross at the start (and, bounded, after).
    samples : sequence of :class:`~dmpctl.core.fit.FitSample`
        The demonstrations' regression data (:func:`dmpctl.core.fit.learn` passes them).
    demos : sequence of Demo, optional
        The demonstrations, for the reproduction-RMSE check; without them only the
        regression criterion is checked.
    formulation : str
    K, D : float
        Stiffness and damping (defaults as in :func:`~dmpctl.core.fit.learn`).
    regression : {"ridge", "lwr"}
    ridge : float
        How the final weights are solved (for the comparison with equal spacing).
    max_jacobians : int
        Jacobians of the criterion the optimizer may evaluate.

    Returns
    -------
    Kernels
        With ``placement="optimized"``.
    """
    from dmpctl.core.fit import DEFAULT_K, DEFAULT_RIDGE

    if not samples:
        raise UsageError(
            "optimized kernel placement needs the demonstrations (use it through learn)"
        )
    K = DEFAULT_K if K is None else float(K)
    D = 2.0 * np.sqrt(K) if D is None else float(D)
    ridge = DEFAULT_RIDGE if ridge is None else float(ridge)
    equal = place_equal_time(n_kernels, alpha, overlap=overlap)
    equal = Kernels(equal.centers, equal.widths, "optimized")
    if n_kernels < 3:
        return equal
    problem = _problem(samples, n_kernels, alpha, overlap, formulation, K, D, ridge)
    starts = [np.zeros(2 * n_kernels - 1)]
    starts += [_density_start(problem, p, o) for p, o in ((1.0, 1), (0.5, 1), (1.0 / 3.0, 2))]
    costs = [float(np.sum(problem.residual(th) ** 2)) for th in starts]
    theta = _optimize(problem, starts[int(np.argmin(costs))], max_jacobians)
    c, h = problem.kernels(theta)
    best = Kernels(c, h, "optimized")
    err_best, w_best = _criterion(problem, best, samples, regression, ridge)
    err_equal, w_equal = _criterion(problem, equal, samples, regression, ridge)
    if not err_best <= err_equal:
        return equal
    if demos:
        context = (demos, samples, formulation, alpha, K, D)
        if not _reproduction_rmse(best, w_best, *context) <= _reproduction_rmse(
            equal, w_equal, *context
        ):
            return equal
    return best
