"""Learning a rhythmic DMP from demonstrations of several cycles each.

The period T comes from :func:`~dmpctl.core.rhythmic.period.estimate_period` unless given;
the anchor g is the mean over whole cycles and the learned amplitude
``r0 = sqrt(2) rms(y - g)`` per dimension (:mod:`dmpctl.core.rhythmic.measure`). The limit
cycle is linear in the weights, ``L = sum_i w_i R_i`` with ``R_i`` the periodic response to
the i-th normalized basis function, so the weights are the least-squares fit of ``R w`` to
``(y - g) / r0`` at the phases ``2 pi (t - t_0) / T`` of every sample of every cycle of every
demonstration: a fit in position space, with no numerical derivatives (the classical fit of
``f_target = (tau^2 y'' + D tau y' + K (y - g)) / r0`` by locally weighted regression is
available as ``regression="lwr"``).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

from dmpctl.core.defaults import DEFAULT_K, DEFAULT_RIDGE
from dmpctl.core.demo import Demo
from dmpctl.core.derivatives import velocity_acceleration
from dmpctl.core.rhythmic.defaults import (
    DEFAULT_KERNELS,
    DEFAULT_RHYTHMIC_OVERLAP,
    REGRESSIONS,
    TWO_PI,
)
from dmpctl.core.rhythmic.fourier import fourier, phase_shift
from dmpctl.core.rhythmic.kernels import VonMisesKernels, place_von_mises
from dmpctl.core.rhythmic.measure import DemoCycle, demo_phases, harmonics, measure_cycle
from dmpctl.core.rhythmic.model import RhythmicDMP
from dmpctl.core.rhythmic.periodic import periodic_hermite, periodic_response, table_size
from dmpctl.core.validation import check_demos, check_parameter, check_positive
from dmpctl.errors import DmpctlWarning, UsageError

#: Samples left out of the regression at each end of a demonstration (``lwr`` only).
EDGE = 2


def learn_rhythmic(
    demos: Demo | Sequence[Demo],
    n_kernels: int = DEFAULT_KERNELS,
    *,
    period: float | None = None,
    K: float = DEFAULT_K,
    D: float | None = None,
    overlap: float = DEFAULT_RHYTHMIC_OVERLAP,
    regression: str = "ridge",
    ridge: float = DEFAULT_RIDGE,
) -> RhythmicDMP:
    """Learn a rhythmic DMP from demonstrations of several cycles each.

    Parameters
    ----------
    demos : Demo or sequence of Demo
        Same dimension names. Each is fitted with its own period, anchor, amplitude and
        phase: the phases of later demos are aligned to the first's (circular
        cross-correlation of their Fourier series). The primitive's period, anchor,
        amplitude and cycles are the means.
    n_kernels : int
        Von Mises kernels per period.
    period : float, optional
        Period in seconds for every demo; when not given, estimated per demo
        (:func:`~dmpctl.core.rhythmic.period.estimate_period`).
    K, D : float
        Stiffness and damping (in phase units); D defaults to ``2 sqrt(K)``.
    overlap : float
        Height at which neighbouring kernels cross.
    regression : {"ridge", "lwr"}
        Global least squares with a tiny ridge on column-normalized regressors, or locally
        weighted regression per kernel (``w_i = sum psi_i f / sum psi_i``).
    ridge : float
        Ridge factor (``ridge`` regression only).

    Returns
    -------
    RhythmicDMP
    """
    demos = [demos] if isinstance(demos, Demo) else list(demos)
    names = check_demos(demos)
    if regression not in REGRESSIONS:
        raise UsageError(f"unknown regression {regression!r} (known: {', '.join(REGRESSIONS)})")
    K = check_parameter(K, "K")
    D = check_parameter(2.0 * np.sqrt(K) if D is None else D, "D")
    if period is not None:
        period = check_positive(period, "period")
    kernels = place_von_mises(n_kernels, overlap)

    cycles = [measure_cycle(d, period) for d in demos]
    phi, target = _regression_data(demos, cycles, regression, K, D)
    _warn_phase_gaps(phi, kernels, demos)
    if regression == "lwr":
        psi = kernels.activations(phi)
        weights = (psi.T @ target) / np.maximum(psi.sum(axis=0), np.finfo(float).tiny)[:, None]
    else:
        weights = _ridge(_limit_cycle_regressors(kernels, K, D, phi), target, ridge)
    return RhythmicDMP(
        weights=weights,
        kernels=kernels,
        K=K,
        D=D,
        period=float(np.mean([c.period for c in cycles])),
        anchor=np.mean([c.anchor for c in cycles], axis=0),
        amplitude=np.mean([c.amplitude for c in cycles], axis=0),
        cycles=float(np.mean([c.cycles for c in cycles])),
        dt=float(np.median([c.dt for c in cycles])),
        names=names,
        units=demos[0].units,
        regression=regression,
    )


def _regression_data(
    demos: Sequence[Demo], cycles: Sequence[DemoCycle], regression: str, K: float, D: float
) -> tuple[np.ndarray, np.ndarray]:
    """Phases in [0, 2 pi) (n,) and targets (n, n_dims) of every sample of every demo.

    Each demo is centred on its anchor and divided by its amplitude; later demos are
    phase-aligned to the first. The target is that shape (``ridge``: a fit of the limit
    cycle) or ``f_target = (tau^2 y'' + D tau y' + K (y - g)) / r0`` (``lwr``).
    """
    phis, targets = [], []
    ref = None
    for d, cyc in zip(demos, cycles, strict=True):
        phi = demo_phases(d, cyc)
        shape = (d.y - cyc.anchor) / cyc.amplitude
        if ref is None:
            ref = fourier(phi, shape, harmonics(d, cyc))
        else:
            phi = phi + phase_shift(ref, fourier(phi, shape, ref.shape[0] - 1))
        if regression == "lwr":
            tau = cyc.period / TWO_PI
            xd, xdd = velocity_acceleration(d.t, d.y)
            target = (tau * tau * xdd + D * tau * xd + K * (d.y - cyc.anchor)) / cyc.amplitude
            # One-sided differences at the ends are far less accurate than the central
            # ones (and cycles repeat anyway): the EDGE samples at each end are left out.
            keep = slice(EDGE, d.n_steps - EDGE) if d.n_steps > 4 * EDGE + 8 else slice(None)
            phi, target = phi[keep], target[keep]
        else:
            target = shape
        phis.append(np.mod(phi, TWO_PI))
        targets.append(target)
    return np.concatenate(phis), np.concatenate(targets)


def _warn_phase_gaps(phi: np.ndarray, kernels: VonMisesKernels, demos: Sequence[Demo]) -> None:
    """Warn if the samples leave a gap in the phase wider than the kernel spacing.

    There the cycle is not determined by the data (e.g. 100 samples at 10 Hz of a 0.85 s
    period fall on only 17 distinct phases); fewer kernels or more samples fix it.
    """
    n = kernels.n_kernels
    if n < 2:
        return
    p = np.sort(phi)
    gaps = np.diff(np.append(p, p[0] + TWO_PI))
    k = int(np.argmax(gaps))
    spacing = TWO_PI / n
    if gaps[k] > spacing:
        where = demos[0].source or "demonstration"
        warnings.warn(
            f"{where}: the samples leave a gap of {gaps[k]:.3g} rad in the phase (at "
            f"{p[k]:.3g} rad), wider than the spacing of the {n} kernels ({spacing:.3g} rad): "
            "the cycle is not determined there; use fewer kernels or more samples",
            DmpctlWarning,
            stacklevel=3,
        )


def _limit_cycle_regressors(kernels: VonMisesKernels, K: float, D: float, phi) -> np.ndarray:
    """``R_i(phi)`` (n, n_kernels): the limit cycle of ``x'' + D x' + K x = b_i(phi)``.

    ``b_i = psi_i / sum_j psi_j`` is the i-th normalized basis function; the limit cycle of
    the rhythmic DMP with weights w is ``L(phi) = sum_i w_i R_i(phi)``, so least squares on
    R fits the demonstrated positions directly (no numerical derivatives). With equally
    spaced centers of equal width ``b_i(phi) = b_0(phi - c_i)``, so one response ``R_0`` is
    computed (:func:`~dmpctl.core.rhythmic.periodic.periodic_response`) and read at
    ``phi - c_i`` by quintic Hermite interpolation.
    """
    M = table_size(kernels.phase_width())
    grid = TWO_PI * np.arange(M) / M
    b0 = kernels.features(grid)[:, :1]
    R0 = periodic_response(b0, K, D, 2)
    return periodic_hermite(R0[:, :, 0], phi[:, None] - kernels.centers[None, :])


def _ridge(A: np.ndarray, target: np.ndarray, ridge: float) -> np.ndarray:
    """``argmin ||A w - target||^2 + ridge ||S w||^2`` on column-normalized regressors."""
    scale = np.sqrt((A * A).sum(axis=0))
    scale[scale == 0] = 1.0  # a kernel no sample reaches gets weight 0
    An = A / scale
    gram = An.T @ An
    gram[np.diag_indices_from(gram)] += ridge
    rhs = An.T @ target
    try:
        L = np.linalg.cholesky(gram)
        u = np.linalg.solve(L.T, np.linalg.solve(L, rhs))
    except np.linalg.LinAlgError:
        u = np.linalg.lstsq(gram, rhs, rcond=None)[0]
    return u / scale[:, None]
