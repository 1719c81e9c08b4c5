"""Optimized kernel placement (``placement="optimized"``, after Lauretti et al. 2017).

For a given number of kernels N, the centers and widths are chosen to fit the
demonstrations' forcing terms as well as possible, instead of being spread evenly in time.
The chosen centers and widths are stored with the primitive like any others, so rollout,
saving and reloading do not depend on how they were found. The parametrization, its
bounds and the criterion (the demonstrations' reproduction error) are those of
:mod:`dmpctl.core.discrete.placement_problem`.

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
3. The strategy is registered with the baseline ``time``: :func:`~dmpctl.core.discrete.fit.learn`
   keeps the result only if it reproduces the demonstrations no worse than equally spaced
   kernels (:func:`~dmpctl.core.discrete.quality.pooled_rmse`, the RMSE ``learn``
   reports), and otherwise the equally spaced kernels (labelled ``optimized``, the
   strategy that chose them).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dmpctl.core.basis import Kernels, place_equal_time, register_placement
from dmpctl.core.defaults import DEFAULT_OVERLAP, DEFAULT_RIDGE
from dmpctl.core.discrete.placement_problem import CRITERIA, Problem, build_problem
from dmpctl.core.discrete.quality import reproduction_residual
from dmpctl.errors import UsageError

#: Jacobians of the criterion the optimizer may evaluate (its run-time bound).
MAX_JACOBIANS = 20
#: Share of the uniform floor in the initial densities.
DENSITY_FLOOR = 0.3


@register_placement("optimized", baseline="time")
def place_optimized(
    n_kernels: int,
    alpha: float,
    *,
    overlap: float = DEFAULT_OVERLAP,
    samples: Sequence | None = None,
    reference=None,
    demos: Sequence = (),
    ridge: float = DEFAULT_RIDGE,
    criterion: str = CRITERIA[0],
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
        The demonstrations' regression data (:func:`dmpctl.core.discrete.fit.learn` passes
        them).
    reference : DMP
        A primitive learned from ``samples`` (``learn`` passes the equally spaced one): the
        formulation, stiffness and damping the samples were computed with, and with
        ``demos`` the reproduction error the criterion is anchored to.
    demos : sequence of :class:`~dmpctl.core.demo.Demo`, optional
        The demonstrations themselves, one per sample (``learn`` passes them); without
        them the criterion is not anchored.
    ridge : float
        The ridge factor of the regression the optimizer assumes.
    criterion : {"reproduction", "filtered", "forcing"}
        See :mod:`dmpctl.core.discrete.placement_problem` (the default is the best measured,
        bench/bench_placement.py).

    Returns
    -------
    Kernels
        With ``placement="optimized"``; equally spaced for fewer than 3 kernels.
    """
    if not samples or reference is None:
        raise UsageError("optimized kernel placement needs the demonstrations (use learn)")
    if criterion not in CRITERIA:
        raise UsageError(f"unknown criterion {criterion!r} (known: {', '.join(CRITERIA)})")
    equal = place_equal_time(n_kernels, alpha, overlap=overlap)
    if n_kernels < 3:
        return Kernels(equal.centers, equal.widths, "optimized")
    args = (samples, reference, n_kernels, alpha, overlap, float(ridge))
    problem = build_problem(*args, decimate=True, filtered=criterion != "forcing")
    if criterion == "reproduction" and demos and len(demos) == len(samples):
        errors = [reproduction_residual(reference, d) for d in demos]
        problem = problem.anchored(reference.kernels, reference.weights, errors)
    starts = [problem.project(np.zeros(2 * n_kernels - 1))]
    starts += [_density_start(problem, p, o) for p, o in ((1.0, 1), (0.5, 1), (1.0 / 3.0, 2))]
    costs = [float(np.sum(problem.residual(th) ** 2)) for th in starts]
    theta = _optimize(problem, starts[int(np.argmin(costs))], MAX_JACOBIANS)
    c, h = problem.kernels(theta)
    return Kernels(c, h, "optimized")


def _density_start(problem: Problem, power: float, order: int) -> np.ndarray:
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


def _optimize(problem: Problem, theta0: np.ndarray, max_jacobians: int) -> np.ndarray:
    """Refine ``theta0`` in the feasible set: projected Levenberg-Marquardt.

    Each iteration solves ``(J^T J + lambda diag(J^T J)) step = -J^T r`` for the
    parameters that the gradient does not push against a bound, projects the result
    (:meth:`Problem.project`) and keeps it only if the criterion decreases (else lambda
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
