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
#: Evaluations of the criterion allowed to the optimizer (its run time bound).
MAX_EVALUATIONS = 30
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

    def kernels_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``dc / dtheta`` and ``dh / dtheta``, both (N, 2N - 1)."""
        n = self.n_kernels
        a = theta[: n - 1]
        c, h = self.kernels(theta)
        g = np.exp(a)
        total = g.sum()
        u = -np.log(c) / self.alpha
        # du_k / da_m = g_m (1[m < k] - u_k) / total
        below = (np.arange(n - 1)[None, :] < np.arange(n)[:, None]).astype(float)
        du_da = g[None, :] * (below - u[:, None]) / total
        dc_da = (-self.alpha * c)[:, None] * du_da  # (N, N-1)
        # h_j = H / dc_j^2 exp(-2 b_j), dc_j = c_j - c_{j+1} (the last uses the previous gap)
        dgap = np.empty((n, n - 1))
        dgap[:-1] = dc_da[:-1] - dc_da[1:]
        dgap[-1] = dgap[-2]
        gap = np.abs(np.diff(c))
        gap = np.append(gap, gap[-1])
        # c decreases, so |c_j - c_{j+1}| = c_j - c_{j+1}
        dh_da = (-2.0 * h / gap)[:, None] * dgap
        C = np.zeros((n, 2 * n - 1))
        H = np.zeros((n, 2 * n - 1))
        C[:, : n - 1] = dc_da
        H[:, : n - 1] = dh_da
        H[np.arange(n), n - 1 + np.arange(n)] = -2.0 * h
        return C, H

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

    def _solve(self, phi: np.ndarray):
        scale = np.sqrt((phi * phi).sum(axis=0))
        scale[scale == 0] = 1.0
        q, rmat = np.linalg.qr(phi / scale)
        coef = q.T @ self.F
        w = np.linalg.solve(rmat, coef) / scale[:, None]
        resid = self.F - q @ coef
        return q, rmat, scale, w, resid

    def filter(self, x: np.ndarray) -> np.ndarray:
        """``L x`` along the rows, per demonstration (x is (n, ...)); identity if unfiltered."""
        if not self.filtered:
            return x
        from scipy.signal import lfilter

        out = np.empty_like(x)
        for seg, step in zip(self.segments, self.steps, strict=True):
            bz, az = _filter_coefficients(self.K, self.D, step)
            out[seg] = lfilter(bz, az, x[seg], axis=0)
        return out

    def residual(self, theta: np.ndarray) -> np.ndarray:
        c, h = self.kernels(theta)
        _, phi = self._design(c, h)
        *_, resid = self._solve(phi)
        return self.filter(resid).ravel()

    def residual_and_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual ``(n d,)`` and its Kaufman variable-projection Jacobian ``(n d, 2N - 1)``."""
        c, h = self.kernels(theta)
        diff, phi = self._design(c, h)
        q, rmat, scale, w, resid = self._solve(phi)
        n, d = self.F.shape
        # f = s sum_j psi_j w_j / sum_j psi_j; d f / d psi_j = s / S (w_j - fbar), fbar = f / s.
        fbar = (phi @ w) / self.s[:, None]
        dpsi_c = 2.0 * h[None, :] * diff * phi  # (d psi_j / d c_j) s / (S psi_j) psi_j
        dpsi_h = -(diff * diff) * phi
        C, H = self.kernels_jacobian(theta)
        # d f_i / d theta_p = sum_j (dpsi_c_ij C_jp + dpsi_h_ij H_jp) (w_j - fbar_i)
        #                   = sum_j M_ijp w_j - fbar_i sum_j M_ijp,  M_ijp = dpsi_c C + dpsi_h H
        P = C.shape[1]
        n_k = c.shape[0]
        # sum_j M_ijp (w_jd - fbar_id), M_ijp = dpsi_c_ij C_jp + dpsi_h_ij H_jp,
        # as matrix products laid out (i, d, p) like the residual's (i, d).
        CW = (w[:, :, None] * C[:, None, :]).reshape(n_k, d * P)
        HW = (w[:, :, None] * H[:, None, :]).reshape(n_k, d * P)
        flat = dpsi_c @ CW
        flat += dpsi_h @ HW
        msum = dpsi_c @ C + dpsi_h @ H  # (n, P)
        flat = flat.reshape(n, d, P)
        flat -= fbar[:, :, None] * msum[:, None, :]
        # Golub-Pereyra: dr/dtheta_p = -(I - Q Q^T) dPhi_p w - pinv(Phi)^T dPhi_p^T r
        flat = flat.reshape(n, d * P)
        flat -= q @ (q.T @ flat)
        # dPhi_p^T r, (N, d, P): dPhi_imp = M_imp - (Phi_im / s_i) msum_ip
        ar = dpsi_c.T @ resid  # (N, d)
        br = dpsi_h.T @ resid
        g = ar[:, :, None] * C[:, None, :] + br[:, :, None] * H[:, None, :]
        rm = (resid[:, :, None] * msum[:, None, :]).reshape(n, d * P)
        g -= ((phi / self.s[:, None]).T @ rm).reshape(n_k, d, P)
        # pinv(Phi)^T = Q R^-T diag(1 / scale)
        g /= scale[:, None, None]
        g = np.linalg.solve(rmat.T, g.reshape(n_k, d * P))
        flat += q @ g
        jac = self.filter(flat.reshape(n, d, P)).reshape(n * d, P)
        np.negative(jac, out=jac)
        return self.filter(resid).ravel(), jac


def _filter_coefficients(K: float, D: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Discrete ``x / r`` of ``x'' = -K x - D x' + K r`` with step h (zero-order hold)."""
    from scipy.signal import cont2discrete

    num, den, _ = cont2discrete(([K], [1.0, D, K]), h, method="zoh")
    return np.ravel(num), np.ravel(den)


def _problem(
    samples: Sequence,
    n_kernels: int,
    alpha: float,
    overlap: float,
    formulation: str,
    K: float,
    D: float,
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
    return _Problem(s, F, segments, steps, alpha, overlap, K, D, n_kernels, gamma, filtered)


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


def _optimize(problem: _Problem, theta0: np.ndarray, max_evaluations: int) -> np.ndarray:
    """Refine ``theta0`` within the bounds by trust-region least squares."""
    from scipy.optimize import least_squares

    n_k = problem.n_kernels
    P = theta0.shape[0]
    lo = np.concatenate([np.full(n_k - 1, -GAP_BOUND), np.full(n_k, -WIDTH_BOUND)])
    hi = -lo
    theta0 = np.clip(theta0, lo, hi)
    r0 = problem.residual(theta0)
    # The criterion does not change when every log-gap moves by the same amount; one extra
    # residual pins their mean to 0 so that the problem is well posed.
    pin = max(float(np.linalg.norm(r0)), 1e-300) / np.sqrt(n_k - 1)
    cache: dict = {}

    def evaluate(theta):
        key = theta.tobytes()
        if key not in cache:
            cache.clear()
            r, J = problem.residual_and_jacobian(theta)
            rows = np.zeros(P)
            rows[: n_k - 1] = pin / (n_k - 1)
            cache[key] = (
                np.append(r, pin * theta[: n_k - 1].mean()),
                np.vstack([J, rows[None, :]]),
            )
        return cache[key]

    result = least_squares(
        lambda th: evaluate(th)[0],
        theta0,
        jac=lambda th: evaluate(th)[1],
        bounds=(lo, hi),
        method="trf",
        x_scale=1.0,
        ftol=1e-6,
        xtol=1e-6,
        gtol=1e-8,
        max_nfev=max_evaluations,
    )
    return result.x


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
    max_evaluations: int = MAX_EVALUATIONS,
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
    max_evaluations : int
        Criterion evaluations allowed to the optimizer.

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
    problem = _problem(samples, n_kernels, alpha, overlap, formulation, K, D)
    starts = [np.zeros(2 * n_kernels - 1)]
    starts += [_density_start(problem, p, o) for p, o in ((1.0, 1), (0.5, 1), (1.0 / 3.0, 2))]
    costs = [float(np.sum(problem.residual(th) ** 2)) for th in starts]
    theta = _optimize(problem, starts[int(np.argmin(costs))], max_evaluations)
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
