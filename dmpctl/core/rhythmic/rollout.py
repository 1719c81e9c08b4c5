"""Exact rollout of a rhythmic DMP: the limit cycle plus the homogeneous response.

In the phase ``u = t / tau`` the transformation system is the linear system
``x'' = -K (x - g) - D x' + r f`` with a known 2 pi-periodic input, so it has exactly one
periodic solution, the limit cycle ``x*(phi) = g + r L(phi)``, and every other solution
converges to it: a start ``z_0`` off the cycle adds the exact homogeneous response

    z(u) = z*(phi_0 + u) + exp(A u) (z_0 - z*(phi_0))      (:func:`dmpctl.core.lti.expm_2x2`),

which decays like ``exp(-D u / 2)`` (for the default D = 25 by a factor 1e-34 per cycle).
``L`` and its derivatives are read from the primitive's cycle table by quintic Hermite
interpolation, so a rollout costs a few operations per output sample whatever the kernels,
exact up to interpolation at ~1e-13. A new amplitude scales ``x* - g``, a new period
stretches ``x*(t)`` in time, a new anchor shifts it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.lti import expm_2x2
from dmpctl.core.rhythmic.defaults import TWO_PI
from dmpctl.core.rhythmic.periodic import periodic_hermite
from dmpctl.core.rhythmic.system import RhythmicSystem
from dmpctl.core.timegrid import time_grid
from dmpctl.core.trajectory import BatchTrajectory, Trajectory
from dmpctl.core.validation import check_batch, check_positive, check_vector
from dmpctl.errors import UsageError


@dataclass(frozen=True)
class _UnitCycle:
    """The unit-amplitude limit cycle (anchor 0, r = 1) and homogeneous responses on a grid.

    ``x, v, a`` (n_steps, n_dims): position, velocity per s and acceleration per s^2 of the
    limit cycle ``L``. ``hom`` (3, n_steps, 2): x, v, a responses to a unit deviation in
    position (column 0) and in physical velocity (column 1) from it.
    """

    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    hom: np.ndarray


def _unit_cycle(dmp: RhythmicSystem, tau: float, t: np.ndarray, phase: float) -> _UnitCycle:
    """The limit cycle from ``phase`` at times t for time constant tau, and the homogeneous
    responses ``exp(A u)`` (:func:`dmpctl.core.lti.expm_2x2`), ``u = t / tau``."""
    table = dmp.cycle_table()
    u = t / tau
    phi = phase + u
    x = periodic_hermite(table[0:3], phi)
    v = periodic_hermite(table[1:4], phi)
    a = periodic_hermite(table[2:5], phi)
    K, D = dmp.K, dmp.D
    P = expm_2x2(K, D, u)  # (n, 2, 2): columns respond to x(0) = 1, v(0) = 1
    hom = np.empty((3, t.shape[0], 2))
    hom[0] = P[:, 0, :]
    hom[1] = P[:, 1, :] / tau
    hom[2] = (-K * P[:, 0, :] - D * P[:, 1, :]) / tau**2
    hom[:, :, 1] *= tau  # a physical velocity v0 is the phase-unit velocity tau v0
    return _UnitCycle(x, v / tau, a / tau**2, hom)


def timing(
    dmp: RhythmicSystem,
    duration: float | None,
    n_cycles: float | None,
    period: float | None,
    dt: float | None,
    t_end: float | None = None,
) -> tuple[float, np.ndarray]:
    """The period used and the time grid (n_steps,): ``n_cycles`` periods or ``duration``
    seconds (default: the demonstration's cycles) at step ``dt``, until ``t_end`` if later."""
    period = dmp.period if period is None else check_positive(period, "period")
    if duration is not None and n_cycles is not None:
        raise UsageError("give duration or n_cycles, not both")
    if duration is None:
        n_cycles = dmp.cycles if n_cycles is None else check_positive(n_cycles, "n_cycles")
        duration = n_cycles * period
    duration = check_positive(duration, "duration")
    dt = dmp.dt if dt is None else check_positive(dt, "dt")
    return period, time_grid(duration, dt, t_end)


def scaled_amplitudes(dmp: RhythmicSystem, amplitude, what: str) -> np.ndarray:
    """Per-run amplitude factors (n_runs, n_dims) times the learned amplitude."""
    if amplitude is None:
        return dmp.amplitude[None]
    a = np.asarray(amplitude, dtype=float)
    if a.ndim == 0:
        a = np.full((1, dmp.n_dims), float(a))
    elif a.ndim == 1 and what == "amplitudes":
        a = a[:, None] * np.ones(dmp.n_dims)  # one factor per run
    a = check_batch(a, dmp.n_dims, what)
    return a * dmp.amplitude


def _combine(dmp: RhythmicSystem, uc: _UnitCycle, anchors, amps, x0, v0) -> np.ndarray:
    """States (3, n_runs, n_steps, n_dims) for per-run anchors, amplitudes and starts."""
    R = max(anchors.shape[0], amps.shape[0], 1 if x0 is None else x0.shape[0])
    R = max(R, 1 if v0 is None else v0.shape[0])
    out = np.empty((3, R, uc.x.shape[0], dmp.n_dims))
    for k, L in enumerate((uc.x, uc.v, uc.a)):
        out[k] = amps[:, None, :] * L[None]
    out[0] += anchors[:, None, :]
    if x0 is not None or v0 is not None:
        # Deviation of the start from the (scaled) limit cycle at t = 0.
        start_x = anchors + amps * uc.x[0]
        start_v = amps * uc.v[0]
        dx = np.zeros((R, dmp.n_dims)) if x0 is None else x0 - start_x
        if v0 is None:
            v0 = np.zeros((R, dmp.n_dims)) if x0 is not None else start_v
        dv = v0 - start_v
        for k in range(3):
            out[k] += uc.hom[k, None, :, 0, None] * dx[:, None, :]
            out[k] += uc.hom[k, None, :, 1, None] * dv[:, None, :]
    return out


def states(
    dmp: RhythmicSystem,
    t: np.ndarray,
    period: float,
    phase: float,
    anchors: np.ndarray,
    amps: np.ndarray,
    x0: np.ndarray | None,
    v0: np.ndarray | None,
) -> np.ndarray:
    """x, v, a (3, n_runs, n_steps, n_dims) of ``z(u)`` at times ``t (n_steps,)``.

    ``anchors``, ``amps`` (amplitudes, r0 included) and the starts ``x0``, ``v0`` are
    (n_runs, n_dims) or (1, n_dims); without a start the rollout is on the limit cycle, with
    ``x0`` alone it starts at rest there, with ``v0`` alone at the cycle's position.
    """
    uc = _unit_cycle(dmp, period / TWO_PI, t, float(phase))
    return _combine(dmp, uc, anchors, amps, x0, v0)


def rollout_rhythmic(
    dmp: RhythmicSystem,
    *,
    duration: float | None = None,
    n_cycles: float | None = None,
    amplitude=None,
    period: float | None = None,
    anchor=None,
    x0=None,
    v0=None,
    phase: float = 0.0,
    dt: float | None = None,
) -> Trajectory:
    """Roll out a rhythmic DMP exactly, with a new amplitude, period or anchor if given.

    Parameters
    ----------
    duration : float, optional
        Seconds to roll out; or
    n_cycles : float, optional
        Number of periods to roll out (default: as many as the demonstration had).
    amplitude : float or array, shape (n_dims,), optional
        Factor on the learned amplitude (1, the default, is the demonstrated size); the
        limit cycle about the anchor scales by exactly this factor.
    period : float, optional
        New period, seconds (default: the learned one); the limit cycle is stretched in time.
    anchor : array, shape (n_dims,), optional
        New centre of oscillation (default: the learned one).
    x0, v0 : array, shape (n_dims,), optional
        Start position and velocity (per second). Without either the rollout starts on the
        limit cycle; ``x0`` without ``v0`` starts at rest at x0; ``v0`` alone starts at
        the limit cycle's position. The motion converges onto the limit cycle.
    phase : float
        Phase at t = 0, radians (0: where the demonstration started).
    dt : float, optional
        Output step, seconds (default: the demonstration's; adjusted to land on the
        duration).

    Returns
    -------
    Trajectory
        x, v, a of shape (n_steps, n_dims).
    """
    n_d = dmp.n_dims
    anchors = dmp.anchor[None] if anchor is None else check_vector(anchor, n_d, "anchor")[None]
    amps = scaled_amplitudes(dmp, amplitude, "amplitude")
    x0 = None if x0 is None else check_vector(x0, n_d, "x0")[None]
    v0 = None if v0 is None else check_vector(v0, n_d, "v0")[None]
    period, t = timing(dmp, duration, n_cycles, period, dt)
    st = states(dmp, t, period, phase, anchors, amps, x0, v0)
    return Trajectory(t, st[0, 0], st[1, 0], st[2, 0], dmp.names)


def rollout_rhythmic_batch(
    dmp: RhythmicSystem,
    *,
    anchors=None,
    amplitudes=None,
    x0=None,
    v0=None,
    duration: float | None = None,
    n_cycles: float | None = None,
    period: float | None = None,
    phase: float = 0.0,
    dt: float | None = None,
) -> BatchTrajectory:
    """Many rollouts at one period: per-run anchors, amplitudes and starts.

    Parameters
    ----------
    anchors : array, shape (n_runs, n_dims) or (n_dims,), optional
    amplitudes : array, shape (n_runs,) or (n_runs, n_dims), optional
        Factors on the learned amplitude, one per run or per run and dimension.
    x0, v0 : array, shape (n_runs, n_dims) or (n_dims,), optional
        As in :func:`rollout_rhythmic`.
    duration, n_cycles, period, phase, dt
        As in :func:`rollout_rhythmic`, shared by every run.

    Returns
    -------
    BatchTrajectory
        x, v, a of shape (n_runs, n_steps, n_dims).
    """
    n_d = dmp.n_dims
    anc = dmp.anchor[None] if anchors is None else check_batch(anchors, n_d, "anchors")
    amps = scaled_amplitudes(dmp, amplitudes, "amplitudes")
    x0 = None if x0 is None else check_batch(x0, n_d, "x0")
    v0 = None if v0 is None else check_batch(v0, n_d, "v0")
    sizes = {a.shape[0] for a in (anc, amps, x0, v0) if a is not None and a.shape[0] != 1}
    if len(sizes) > 1:
        raise UsageError(f"anchors, amplitudes, x0 and v0 have different numbers of runs: {sizes}")
    R = sizes.pop() if sizes else 1
    anc = np.broadcast_to(anc, (R, n_d))
    amps = np.broadcast_to(amps, (R, n_d))
    x0 = None if x0 is None else np.broadcast_to(x0, (R, n_d))
    v0 = None if v0 is None else np.broadcast_to(v0, (R, n_d))
    period, t = timing(dmp, duration, n_cycles, period, dt)
    st = states(dmp, t, period, phase, anc, amps, x0, v0)
    return BatchTrajectory(t, st[0], st[1], st[2], dmp.names)
