"""Learning a discrete DMP from one or more demonstrations.

For each demonstration (duration T, ``u = (t - t_0) / T``, ``s = exp(-alpha u)``, the
gates p(u) and q(u) of :mod:`dmpctl.core.gating`) the forcing term that reproduces it is
(review, eq. 4 and its Pastor analogue, see :mod:`dmpctl.core.formulation`)

    ijspeert: f_target = (T^2 x'' + D T x' - K (g - x)) / (g - x0)
    pastor:   f_target = (T^2 x'' + D T x') / K - (g - x) + (g - x0) p

and the weights minimize ``J = sum (f_target - f)^2``, ``f = q (sum w_i psi_i(s) / sum
psi_i(s) + sum_j c_j u^k_j) + w_p p``, over every sample of every demonstration (each with
its own start, goal and duration), by ridge or locally weighted regression: the ungated
form through :mod:`dmpctl.core.regression`, a gated one through
:mod:`dmpctl.core.discrete.gated_fit` (one solve with the rows that make a reproduction end
at rest at its goal, :mod:`dmpctl.core.discrete.endpoint`). Where the gate is small the
regressors are, and the ridge penalty is taken relative to the ungated regressors there,
so that those weights stay bounded.

Kernels come from a placement strategy (:data:`dmpctl.core.basis.PLACEMENTS`);
``optimized`` (:mod:`dmpctl.core.discrete.placement_opt`) registers itself when it is
first asked for (:data:`LAZY_PLACEMENTS`), so learning with the others does not pay
for its import.
A strategy that fits the kernels to the data names a baseline: its kernels are
kept only if the primitive reproduces the demonstrations no worse than with the
baseline's kernels (:func:`~dmpctl.core.discrete.quality.pooled_rmse`).
"""

from __future__ import annotations

import importlib
import statistics
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core.basis import (
    DEFAULT_OVERLAP,
    PLACEMENTS,
    Kernels,
    kernel_width_in_time,
    place_kernels,
)
from dmpctl.core.canonical import DEFAULT_ALPHA
from dmpctl.core.columns import column_any
from dmpctl.core.defaults import DEFAULT_GATE, DEFAULT_K, DEFAULT_RIDGE
from dmpctl.core.demo import Demo
from dmpctl.core.derivatives import velocity_acceleration
from dmpctl.core.discrete.endpoint import ends_at_rest
from dmpctl.core.discrete.gated_fit import GatedFit
from dmpctl.core.discrete.model import DMP
from dmpctl.core.discrete.quality import pooled_rmse
from dmpctl.core.formulation import formulation as get_formulation
from dmpctl.core.gating import Signals, check_gate, gate_signals
from dmpctl.core.regression import REGRESSIONS, densify, solve_weights
from dmpctl.core.validation import check_demos, check_parameter
from dmpctl.errors import DmpctlWarning, UsageError


@dataclass(frozen=True)
class FitSample:
    """Regression data of one demonstration: phase ``s``, forcing gate ``z`` and normalized
    time ``u`` (n,) each, ``f_target (n, d)``, scalars; ``at_rest``: whether it ends at rest
    (:func:`~dmpctl.core.discrete.endpoint.ends_at_rest`)."""

    s: np.ndarray
    z: np.ndarray
    f_target: np.ndarray
    x0: np.ndarray
    goal: np.ndarray
    v0: np.ndarray
    tau: float
    dt: float
    at_rest: bool = True
    #: ``c (d,)``: the target's share of the Pastor signal, ``f_target = rest + c p``.
    pastor: np.ndarray | None = None
    u: np.ndarray | None = None
    #: The gate's signals at ``u`` (:func:`~dmpctl.core.gating.gate_signals`; None ungated).
    signals: Signals | None = None
    #: ``(d,)`` bool: the dimensions whose targets are not all 0 (the forcing term drives
    #: them, :meth:`~dmpctl.core.formulation.Formulation.forcing_target`); None: not known.
    driven: np.ndarray | None = None


def fit_samples(
    demo: Demo, formulation: str, K: float, D: float, alpha: float, gate: str = "phase"
) -> FitSample:
    """``f_target`` of one demonstration (see module docstring)."""
    t = demo.t - demo.t[0]
    T = float(t[-1])
    xd, xdd = velocity_acceleration(t, demo.y)
    u = t / T
    sig = None
    if gate == "phase":
        s = p = q = np.exp(-alpha * u)
    else:
        sig = gate_signals(gate, alpha, u)
        s, p, q = sig.s, sig.p, sig.q
    x0 = demo.y[0].copy()
    g = demo.y[-1].copy()
    system = get_formulation(formulation, K)
    f = system.forcing_target(demo.y, T * xd, T * T * xdd, p, x0, g, K, D)
    d = t[1:] - t[:-1]
    # The median interval; a uniform grid (the usual case) needs no sort.
    dt = float(d.mean()) if d.max() - d.min() <= 1e-9 * d.mean() else float(np.median(d))
    a_s, b_s, c_s = system.goal[1], system.start[1], system.free[1]
    gain = g * system.goal[2] + x0 * system.start[2] + system.free[2]
    driven = column_any(f)
    if driven.all() and gain.all():
        share = -(g * a_s + x0 * b_s + c_s) / gain
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            share = np.where(driven, -(g * a_s + x0 * b_s + c_s) / gain, 0.0)
    return FitSample(s, q, f, x0, g, xd[0].copy(), T, dt, ends_at_rest(xd), share, u, sig, driven)


#: The ijspeert formulation warns where a goal change moves the rollout more than this
#: many times as far (max |x - x0| over |g - x0| in the demonstration).
IJSPEERT_GAIN = 10.0


def _warn_ijspeert(demo: Demo) -> None:
    """The ijspeert forcing term is scaled by (g - x0): warn where a goal change is amplified.

    The demonstrated motion of a dimension is ``x0 + (g - x0) shape(t)``, so a goal moved
    by dg moves the rollout by up to ``dg max|x - x0| / |g - x0|``: more than 10 times dg
    is warned about (a dimension that ends where it started cannot be moved at all).
    """
    delta = np.abs(demo.y[-1] - demo.y[0])
    reach = np.abs(demo.y - demo.y[0]).max(axis=0)
    extent = np.ptp(demo.y, axis=0)
    for name, dl, far, ex in zip(demo.names, delta, reach, extent, strict=True):
        if not (ex > 0 and far > IJSPEERT_GAIN * dl):
            continue
        if dl <= 1e-12 * ex:
            effect = "so this dimension cannot be reproduced or generalized"
        else:
            effect = f"so a change of goal moves this dimension up to {far / dl:.3g} times as far"
        where = f"{demo.source}: " if demo.source else ""
        warnings.warn(
            f"{where}dimension {name!r}: start and goal nearly coincide "
            f"(g - x0 = {dl:.3g}, {100 * dl / ex:.3g}% of its extent); the ijspeert forcing "
            f"term is scaled by g - x0, {effect} (use the pastor formulation)",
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
    gate: str = DEFAULT_GATE,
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
        (``time``: equally spaced in time, ``phase``: equally spaced in phase,
        ``optimized``: fitted to the demonstrations, never worse than ``time``).
    regression : {"ridge", "lwr"}
    K, D : float
        Stiffness and damping; D defaults to ``2 sqrt(K)`` (critically damped).
    alpha : float
        Phase constant of the kernels (``s(tau) = exp(-alpha)``).
    overlap : float
        Height at which neighbouring kernels cross.
    ridge : float
        Ridge factor on the normalized regressors (``ridge`` regression only).
    gate : str
        The forcing term's gate (:mod:`dmpctl.core.gating`); ``phase`` learns the
        ungated form of mapping version 1.

    Returns
    -------
    DMP
    """
    demos = [demos] if isinstance(demos, Demo) else list(demos)
    names = check_demos(demos)
    if regression not in REGRESSIONS:
        raise UsageError(f"unknown regression {regression!r} (known: {', '.join(REGRESSIONS)})")
    K, alpha = check_parameter(K, "K"), check_parameter(alpha, "alpha")
    D = check_parameter(2.0 * np.sqrt(K) if D is None else D, "D")
    get_formulation(formulation, K)  # validates the name
    check_gate(gate)
    if formulation == "ijspeert":
        for d in demos:
            _warn_ijspeert(d)

    fit = _Fit(
        [fit_samples(d, formulation, K, D, alpha, gate) for d in demos],
        names,
        demos[0].units,
        formulation,
        K,
        D,
        alpha,
        regression,
        ridge,
        gate,
    )
    context = {"samples": fit.samples, "demos": demos, "ridge": ridge}
    registered(placement)
    entry = PLACEMENTS.get(placement)
    reference = None
    if entry is not None and entry.baseline is not None:
        base = place_kernels(entry.baseline, n_kernels, alpha, overlap=overlap, **context)
        reference = fit.primitive(Kernels(base.centers, base.widths, placement))
        context["reference"] = reference
    dmp = fit.primitive(place_kernels(placement, n_kernels, alpha, overlap=overlap, **context))
    if reference is None or pooled_rmse(dmp, demos) <= pooled_rmse(reference, demos):
        return dmp
    return reference


#: Placements registered by a module imported when the placement is first asked for.
LAZY_PLACEMENTS = {"optimized": "dmpctl.core.discrete.placement_opt"}


def registered(placement: str) -> None:
    """Make sure ``placement`` is registered if a module of :data:`LAZY_PLACEMENTS` has it.

    An unknown name imports them all, so that the error lists every placement.
    """
    if placement in PLACEMENTS:
        return
    lazy = LAZY_PLACEMENTS.get(placement)
    for module in LAZY_PLACEMENTS.values() if lazy is None else (lazy,):
        importlib.import_module(module)


@dataclass(frozen=True)
class _Fit:
    """What learning fixes before the kernels: the regression data and the parameters."""

    samples: list[FitSample]
    names: tuple[str, ...]
    units: tuple[str, ...]
    formulation: str
    K: float
    D: float
    alpha: float
    regression: str
    ridge: float
    gate: str

    def primitive(self, kernels: Kernels) -> DMP:
        """The DMP with these kernels and the weights that fit the samples."""
        alpha, samples = self.alpha, self.samples
        width = kernel_width_in_time(kernels, alpha)
        if self.gate == "phase":
            dense = [densify(x.s, x.f_target, alpha, width) for x in samples]
            s = dense[0][0] if len(dense) == 1 else np.concatenate([x[0] for x in dense])
            f = dense[0][1] if len(dense) == 1 else np.concatenate([x[1] for x in dense])
            weights = solve_weights(kernels, s, f, self.regression, self.ridge)
            pastor = tails = None
        else:
            gated = GatedFit(self.gate, alpha, self.formulation, self.K, self.D)
            weights, pastor, tails = gated.weights(
                kernels, samples, width, self.regression, self.ridge
            )
        return DMP(
            weights=weights,
            kernels=kernels,
            formulation=self.formulation,
            K=self.K,
            D=self.D,
            alpha=alpha,
            x0=_mean([x.x0 for x in samples]),
            goal=_mean([x.goal for x in samples]),
            v0=_mean([x.v0 for x in samples]),
            tau=float(_mean([x.tau for x in samples])),
            dt=float(statistics.median(x.dt for x in samples)),
            names=self.names,
            units=self.units,
            regression=self.regression,
            gate=self.gate,
            pastor_weights=pastor,
            tail_weights=tails,
        )


def _mean(values: list):
    """Mean of a list of arrays or numbers (the one value itself for a single demo)."""
    return values[0] if len(values) == 1 else np.mean(values, axis=0)
