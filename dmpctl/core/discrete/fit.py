"""Learning a discrete DMP from one or more demonstrations.

For each demonstration (duration T, ``u = (t - t_0) / T``, ``s = exp(-alpha u)``)
the forcing term that reproduces it exactly is (review, eq. 4 and its Pastor
analogue, see :mod:`dmpctl.core.formulation`)

    ijspeert: f_target = (T^2 x'' + D T x' - K (g - x)) / (g - x0)
    pastor:   f_target = (T^2 x'' + D T x') / K - (g - x) + (g - x0) s

and the weights minimize ``J = sum (f_target(s) - f(s))^2`` over every sample of
every demonstration (each with its own start, goal and duration):

* ``ridge`` (default): global least squares with a tiny ridge term on
  column-normalized regressors (the late kernels' regressors are scaled by
  ``s``, which is small, so normalizing keeps the ridge from biasing them);
* ``lwr``: locally weighted regression per kernel (Schaal 2006),
  ``w_i = sum psi_i s f_target / sum psi_i s^2``.
"""

from __future__ import annotations

import statistics
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core.basis import DEFAULT_OVERLAP, place_kernels
from dmpctl.core.canonical import DEFAULT_ALPHA
from dmpctl.core.demo import Demo
from dmpctl.core.derivatives import velocity_acceleration
from dmpctl.core.formulation import formulation as get_formulation
from dmpctl.core.discrete.model import DMP
from dmpctl.errors import DataError, DmpctlWarning, UsageError

DEFAULT_K = 156.25
DEFAULT_RIDGE = 1e-9
REGRESSIONS = ("ridge", "lwr")


@dataclass(frozen=True)
class FitSample:
    """Regression data of one demonstration: ``s (n,)``, ``f_target (n, d)``, scalars."""

    s: np.ndarray
    f_target: np.ndarray
    x0: np.ndarray
    goal: np.ndarray
    v0: np.ndarray
    tau: float
    dt: float


def fit_samples(demo: Demo, formulation: str, K: float, D: float, alpha: float) -> FitSample:
    """``f_target`` of one demonstration (see module docstring)."""
    t = demo.t - demo.t[0]
    T = float(t[-1])
    xd, xdd = velocity_acceleration(t, demo.y)
    u = t / T
    s = np.exp(-alpha * u)
    x0 = demo.y[0].copy()
    g = demo.y[-1].copy()
    system = get_formulation(formulation, K)
    f = system.forcing_target(demo.y, T * xd, T * T * xdd, s, x0, g, K, D)
    d = np.diff(t)
    # The median interval; a uniform grid (the usual case) needs no sort.
    dt = float(d.mean()) if np.ptp(d) <= 1e-9 * d.mean() else float(np.median(d))
    return FitSample(s, f, x0, g, xd[0].copy(), T, dt)


def _warn_ijspeert(demo: Demo) -> None:
    """The ijspeert forcing term is scaled by (g - x0): warn where that is ~0."""
    delta = np.abs(demo.y[-1] - demo.y[0])
    extent = np.ptp(demo.y, axis=0)
    for name, dl, ex in zip(demo.names, delta, extent, strict=True):
        if ex > 0 and dl < 0.01 * ex:
            where = f"{demo.source}: " if demo.source else ""
            warnings.warn(
                f"{where}dimension {name!r}: start and goal nearly coincide "
                f"(g - x0 = {dl:.3g}, {100 * dl / ex:.2g}% of its extent); the ijspeert forcing "
                "term is scaled by g - x0, so this dimension cannot be reproduced or "
                "generalized (use the pastor formulation)",
                DmpctlWarning,
                stacklevel=3,
            )


def learn(
    demos: Demo | Sequence[Demo],
    n_kernels: int = 50,
    *,
    formulation: str = "pastor",
    placement: str = "time",
    regression: str = "ridge",
    K: float = DEFAULT_K,
    D: float | None = None,
    alpha: float = DEFAULT_ALPHA,
    overlap: float = DEFAULT_OVERLAP,
    ridge: float = DEFAULT_RIDGE,
) -> DMP:
    """Learn a DMP from one demonstration or several of the same movement.

    Parameters
    ----------
    demos : Demo or sequence of Demo
        All with the same dimension names. Several demos are pooled into one
        regression; the primitive's start, goal, initial velocity and duration
        are their means, its dt the median sample interval.
    n_kernels : int
        Number of Gaussian kernels per dimension.
    formulation : {"pastor", "ijspeert"}
    placement : str
        A strategy registered in :data:`dmpctl.core.basis.PLACEMENTS`
        (``time``: equally spaced in time, ``phase``: equally spaced in phase).
    regression : {"ridge", "lwr"}
    K, D : float
        Stiffness and damping; D defaults to ``2 sqrt(K)`` (critically damped).
    alpha : float
        Phase constant (``s(tau) = exp(-alpha)``).
    overlap : float
        Height at which neighbouring kernels cross.
    ridge : float
        Ridge factor on the normalized regressors (``ridge`` regression only).

    Returns
    -------
    DMP
    """
    demos = [demos] if isinstance(demos, Demo) else list(demos)
    if not demos:
        raise UsageError("no demonstrations to learn from")
    names = demos[0].names
    for d in demos[1:]:
        if d.names != names:
            raise DataError(
                f"{d.source or 'demonstration'}: dimensions {list(d.names)} differ from "
                f"{list(names)} of {demos[0].source or 'the first demonstration'}"
            )
    if regression not in REGRESSIONS:
        raise UsageError(f"unknown regression {regression!r} (known: {', '.join(REGRESSIONS)})")
    for what, value in (("K", K), ("alpha", alpha)):
        if not np.isfinite(value) or value <= 0:
            raise UsageError(f"{what} must be positive, got {value!r}")
    D = 2.0 * np.sqrt(K) if D is None else float(D)
    if not np.isfinite(D) or D <= 0:
        raise UsageError(f"D must be positive, got {D!r}")
    get_formulation(formulation, K)  # validates the name
    if formulation == "ijspeert":
        for d in demos:
            _warn_ijspeert(d)

    samples = [fit_samples(d, formulation, K, D, alpha) for d in demos]
    kernels = place_kernels(
        placement,
        n_kernels,
        alpha,
        overlap=overlap,
        demos=demos,
        samples=samples,
        formulation=formulation,
        K=K,
        D=D,
        regression=regression,
        ridge=ridge,
    )
    width = kernel_width_in_time(kernels, alpha)
    dense = [densify(x, alpha, width) for x in samples]
    s = dense[0][0] if len(dense) == 1 else np.concatenate([x[0] for x in dense])
    f = dense[0][1] if len(dense) == 1 else np.concatenate([x[1] for x in dense])
    weights = solve_weights(kernels, s, f, regression, ridge)
    return DMP(
        weights=weights,
        kernels=kernels,
        formulation=formulation,
        K=float(K),
        D=D,
        alpha=float(alpha),
        x0=_mean([x.x0 for x in samples]),
        goal=_mean([x.goal for x in samples]),
        v0=_mean([x.v0 for x in samples]),
        tau=float(_mean([x.tau for x in samples])),
        dt=float(statistics.median(x.dt for x in samples)),
        names=names,
        units=demos[0].units,
        regression=regression,
    )


def _mean(values: list):
    """Mean of a list of arrays or numbers (the one value itself for a single demo)."""
    return values[0] if len(values) == 1 else np.mean(values, axis=0)


def kernel_width_in_time(kernels, alpha: float) -> float:
    """Narrowest kernel's standard deviation in normalized time u = t / tau.

    A width ``1 / sqrt(2 h)`` in phase at center c spans ``1 / (alpha c sqrt(2 h))``
    in u, since ``ds/du = -alpha s``.
    """
    c, h = kernels.centers, kernels.widths
    with np.errstate(divide="ignore"):
        w = 1.0 / (alpha * np.abs(c) * np.sqrt(2.0 * h))
    w = w[np.isfinite(w) & (w > 0)]
    return float(w.min()) if w.size else 1.0


def densify(sample: FitSample, alpha: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Regression points ``(s, f_target)`` that constrain every kernel.

    Where kernels are narrower than the demonstration's sample spacing (many
    kernels on a short or coarsely sampled demo, or phase placement), samples
    alone leave kernels between them unconstrained and the fit oscillates
    between samples. The target is then interpolated (linearly, in normalized
    time) onto a grid four points per kernel width, so the least-squares
    criterion approximates the integral of the error, not just its samples.
    """
    u = -np.log(sample.s) / alpha
    spacing = float(np.diff(u).max())
    if spacing <= width:
        return sample.s, sample.f_target
    m = min(int(np.ceil(4.0 / width)) + 1, 200_000)
    ud = np.linspace(0.0, float(u[-1]), max(m, u.shape[0]))
    fd = np.stack([np.interp(ud, u, col) for col in sample.f_target.T], axis=1)
    return np.exp(-alpha * ud), fd


def solve_weights(kernels, s: np.ndarray, f: np.ndarray, regression: str, ridge: float):
    """Weights ``(n_kernels, n_dims)`` for targets ``f (n, d)`` at phases ``s (n,)``."""
    if regression == "lwr":
        psi = kernels.activations(s)
        num = psi.T @ (s[:, None] * f)
        den = psi.T @ (s * s)
        return num / np.maximum(den, np.finfo(float).tiny)[:, None]
    phi = kernels.features(s)
    # Ridge on column-normalized regressors, without forming them:
    # (Phi S)^T (Phi S) = S Phi^T Phi S with S = diag(1 / ||phi_i||).
    gram = phi.T @ phi
    scale = np.sqrt(np.diag(gram))
    scale[scale == 0] = 1.0  # a kernel no sample reaches gets weight 0
    gram /= scale[:, None]
    gram /= scale[None, :]
    gram[np.diag_indices_from(gram)] += ridge
    rhs = (phi.T @ f) / scale[:, None]
    try:
        u = np.linalg.solve(gram, rhs)
    except np.linalg.LinAlgError:
        u = np.linalg.lstsq(gram, rhs, rcond=None)[0]
    return u / scale[:, None]
