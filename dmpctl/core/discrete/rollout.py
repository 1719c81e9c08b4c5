"""Exact rollout of a discrete DMP without coupling terms, single and batched.

With no coupling term the transformation system is linear with an input known
in advance, ``F = g.(goal) + x0.(start) + (free)`` over the basis ``(1, s, f)``
(:mod:`dmpctl.core.formulation`). The state is therefore a superposition

    x(t) = g R_g(t) + x0 R_x0(t) + v0 R_v0(t) + R_c(t)

of responses that depend only on the primitive and the time grid. They are
computed once with the exact discretization of :mod:`dmpctl.core.lti`; any
number of starts and goals at one duration then costs a few multiply-adds per
sample.

``dmp`` is a :class:`~dmpctl.core.discrete.model.DMP` throughout; it is not
imported here, since the DMP's own ``rollout`` methods call into this module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import dmpctl.core.discrete.responses as kr
from dmpctl.core import lti
from dmpctl.core.basis import kernel_width_in_time
from dmpctl.core.gating import gate_signals, tail_signals
from dmpctl.core.timegrid import check_grid, time_grid
from dmpctl.core.trajectory import BatchTrajectory, Trajectory
from dmpctl.core.validation import check_batch, check_positive, check_vector
from dmpctl.errors import UsageError


@dataclass(frozen=True)
class Responses:
    """Unit responses on one grid, for x, v (per s) and a (per s^2).

    ``goal, start, free`` have shape (3, n_steps, n_dims) (x, v, a stacked);
    ``vel0`` has shape (3, n_steps, 1): the response to a unit initial velocity.
    """

    t: np.ndarray
    goal: np.ndarray
    start: np.ndarray
    vel0: np.ndarray
    free: np.ndarray

    def combine(self, x0: np.ndarray, goal: np.ndarray, v0: np.ndarray) -> np.ndarray:
        """States (3, n_steps, n_dims) for one start, goal and initial velocity (n_dims,)."""
        return goal * self.goal + x0 * self.start + v0 * self.vel0 + self.free

    def constant(self, k: int, x0: np.ndarray, v0: np.ndarray) -> np.ndarray:
        """``x0 R_x0 + R_c + v0 R_v0`` of output k (0: x, 1: v, 2: a).

        ``x0, v0`` of shape (n_dims,) give (n_steps, n_dims); (m, 1, n_dims) give
        (m, n_steps, n_dims). Always summed in this order, so that a run's bits
        do not depend on which other runs share its batch.
        """
        c = x0 * self.start[k]
        c += self.free[k]
        c += v0 * self.vel0[k]
        return c

    def combine_batch(self, x0: np.ndarray, goal: np.ndarray, v0: np.ndarray) -> np.ndarray:
        """States (3, n_runs, n_steps, n_dims) for (n_runs, n_dims) starts, goals, velocities.

        Each run is ``g R_g + (x0 R_x0 + R_c + v0 R_v0)``; a start and velocity
        shared by every run are combined once, and products are written in place.
        """
        shared = bool((x0 == x0[0]).all() and (v0 == v0[0]).all())
        out = np.empty((3, goal.shape[0]) + self.free.shape[1:])
        for k in range(3):
            o = out[k]
            np.multiply(goal[:, None, :], self.goal[k], out=o)
            if shared:
                o += self.constant(k, x0[0], v0[0])
            else:
                o += self.constant(k, x0[:, None, :], v0[:, None, :])
        return out


def _substeps(dmp, t: np.ndarray, tau: float) -> tuple[int, float, int]:
    """Sub-steps per output step, the integration step in u, and the fine grid size.

    The cubic Hermite input is accurate to ~1e-9 of the forcing term while a
    step is at most a quarter of the narrowest kernel's width in time; a
    coarser output grid is integrated on sub-steps and decimated.
    """
    n_out = t.shape[0]
    h_out = (t[1] - t[0]) / tau
    width = kernel_width_in_time(dmp.kernels, dmp.alpha)
    sub = max(1, min(int(np.ceil(h_out / (0.25 * width))), 200_000 // n_out))
    return sub, h_out / sub, (n_out - 1) * sub + 1


def _forcing_on_grid(dmp, h: float, n: int):
    """Pastor signal ``p``, ``dp/du``, ``f``, ``df/du`` and ``df/du`` from the left (None
    where it is the same) on the grid ``u = h k``, k < n.

    ``f = q r(s) + w_p p`` with ``r = sum w psi / sum psi`` (:mod:`dmpctl.core.gating`), so
    ``df/du = dq/du r + q dr/ds ds/du + w_p dp/du``; the ungated form (p = q = s, no
    w_p) as it always was.
    """
    alpha = dmp.alpha
    if dmp.gate == "phase":
        s = np.exp(-alpha * h * np.arange(n))
        f, df = dmp.kernels.forcing_and_derivative(s, dmp.weights)
        df *= (-alpha * s)[:, None]  # df/du = df/ds ds/du
        return s, -alpha * s, f, df, None
    return _forcing_at(dmp, h * np.arange(n))


def _forcing_at(dmp, u: np.ndarray):
    """:func:`_forcing_on_grid` of a gated primitive at normalized times ``u``."""
    alpha = dmp.alpha
    sig = gate_signals(dmp.gate, alpha, u)
    r, dr = dmp.kernels.weighted_mean_and_derivative(sig.s, dmp.weights)
    if dmp.tail_weights is None:
        dr *= (-alpha * sig.s * sig.q)[:, None]
    else:  # r's tail signals u^k (dmpctl.core.gating)
        tails, dtails = tail_signals(dmp.gate, u)
        r += tails @ dmp.tail_weights
        dr *= (-alpha * sig.s)[:, None]
        dr += dtails @ dmp.tail_weights
        dr *= sig.q[:, None]
    f = sig.q[:, None] * r
    left = dr + sig.dq_left[:, None] * r
    r *= sig.dq[:, None]
    dr += r
    wp = dmp.pastor_weights
    f += sig.p[:, None] * wp  # the Pastor signal's own weight
    pastor = sig.dp[:, None] * wp
    dr += pastor
    left += pastor
    return sig.p, sig.dp, f, dr, left


def _inputs(sysf, forcing, x0, goal):
    """``F``, ``dF/du`` and ``dF/du`` from the left (None: the same) from the forcing
    signals ``(z, dz/du, f, df/du, df/du from the left)`` of :func:`_forcing_on_grid`."""
    z, dz, f, df, df_left = forcing
    F = sysf.input(z[:, None], f, x0, goal)
    # dF/du: the same table applied to (0, dz/du, df/du).
    ds = dz[:, None]
    a1, a_s, a_f = sysf.goal
    b1, b_s, b_f = sysf.start
    c1, c_s, c_f = sysf.free
    dF = goal * (a_s * ds + a_f * df) + x0 * (b_s * ds + b_f * df) + (c_s * ds + c_f * df)
    dF_left = None
    if df_left is not None:
        dF_left = dF + (goal * a_f + x0 * b_f + c_f) * (df_left - df)
    return F, dF, dF_left


def integrate_one(dmp, t: np.ndarray, tau: float, x0, goal, v0) -> np.ndarray:
    """States (3, n_steps, n_dims) (x, v, a in physical units) of one rollout.

    The whole input ``F`` of each dimension is propagated at once: cheaper than
    the superposition of :func:`responses` when there is only one start and goal.
    """
    K, D = dmp.K, dmp.D
    sub, h, n = _substeps(dmp, t, tau)
    sysf = dmp.system
    F, dF, dF_left = _inputs(sysf, _forcing_on_grid(dmp, h, n), x0, goal)
    b = lti.step_inputs(lti.hermite_step(K, D, h), F, dF, dF_left)
    kink = None if dmp.gate == "phase" else lti.kink_step(h, n)
    if kink is not None:
        at, right, left = (a[0] for a in _inputs(sysf, _forcing_at(dmp, np.ones(1)), x0, goal))
        lti.split_step(b, K, D, h, kink, F, dF, (at, left, right))
    x, v = lti.propagate(K, D, h, x0, tau * v0, b)
    if sub > 1:
        x, v, F = x[::sub], v[::sub], F[::sub]
    out = np.empty((3,) + F.shape)
    out[0] = x
    np.multiply(v, 1.0 / tau, out=out[1])
    acc = out[2]
    np.multiply(x, -K, out=acc)
    acc -= D * v
    acc += F
    acc *= 1.0 / (tau * tau)
    return out


def responses(dmp, duration: float, t: np.ndarray) -> Responses:
    """Responses of ``dmp`` with time constant ``duration`` on a uniform grid ``t``.

    From the shared kernel responses (:mod:`dmpctl.core.discrete.responses`),
    or directly for this primitive's weights when the grid is too long to keep.
    """
    tau = duration
    K, D = dmp.K, dmp.D
    sub, h, n = _substeps(dmp, t, tau)
    if kr.fits(dmp.n_kernels, n, sub):
        basis = kr.get(dmp.kernels, K, D, dmp.alpha, h, n, sub, dmp.gate)
        rf = np.matmul(basis.kernels, dmp.basis_weights)  # (3, n, d)
        if dmp.pastor_weights is not None:
            rf += basis.phase[:, :, None] * dmp.pastor_weights
        R = (basis.one[:, :, None], basis.phase[:, :, None], rf)
        hom_x, hom_v = basis.hom_x, basis.hom_v
    else:
        # Input columns: 1, z, f_1..f_d.
        kink = None if dmp.gate == "phase" else _forcing_at(dmp, np.ones(1))
        x, v, F = kr.propagate_columns(K, D, h, _forcing_on_grid(dmp, h, n), kink)
        Z = np.stack([x, v, -K * x - D * v + F])[:, ::sub]  # x, dx/du, d2x/du2
        R = (Z[:, :, 0:1], Z[:, :, 1:2], Z[:, :, 2:])
        P = lti.matrix_powers(K, D, h, n - 1)[0][::sub]
        hom_x = np.stack([P[:, 0, 0], P[:, 1, 0], -K * P[:, 0, 0] - D * P[:, 1, 0]])
        hom_v = np.stack([P[:, 0, 1], P[:, 1, 1], -K * P[:, 0, 1] - D * P[:, 1, 1]])
    sysf = dmp.system
    # Physical units: dx/dt = (dx/du) / tau, d2x/dt2 = (d2x/du2) / tau^2.
    unit = np.array([1.0, 1.0 / tau, 1.0 / tau**2])[:, None, None]

    def mix(coef: tuple[float, float, float]) -> np.ndarray:
        c1, cs, cf = coef
        out = cf * R[2] if cf else np.zeros(R[2].shape)
        if c1:
            out = out + c1 * R[0]
        if cs:
            out = out + cs * R[1]
        return out * unit

    start = mix(sysf.start) + hom_x[:, :, None] * unit
    # A physical initial velocity v0 is a scaled velocity tau * v0.
    vel0 = tau * hom_v[:, :, None] * unit
    return Responses(t, mix(sysf.goal), start, vel0, mix(sysf.free))


def _defaults(dmp, x0, goal, duration, dt, v0):
    x0 = dmp.x0 if x0 is None else check_vector(x0, dmp.n_dims, "start")
    goal = dmp.goal if goal is None else check_vector(goal, dmp.n_dims, "goal")
    duration = dmp.tau if duration is None else check_positive(duration, "duration")
    dt = dmp.dt if dt is None else check_positive(dt, "dt")
    # The learned initial velocity scales with the duration like every velocity.
    v0 = dmp.v0 * (dmp.tau / duration) if v0 is None else check_vector(v0, dmp.n_dims, "v0")
    return x0, goal, duration, dt, v0


def rollout(
    dmp,
    *,
    x0=None,
    goal=None,
    duration: float | None = None,
    dt: float | None = None,
    v0=None,
    t_end: float | None = None,
    grid: np.ndarray | None = None,
) -> Trajectory:
    """Integrate ``dmp`` exactly from ``x0`` to ``goal`` over ``duration``.

    Parameters
    ----------
    x0, goal, v0 : array, shape (n_dims,), optional
        Start, goal and initial velocity (per second). Defaults: the learned
        ones (v0 scaled by learned duration / duration).
    duration : float, optional
        The movement's duration (the time constant tau), seconds.
    dt : float, optional
        Output step, seconds (adjusted to land on the duration).
    t_end : float, optional
        Roll out until this time (default: the duration).
    grid : array, shape (n_steps,), optional
        Sample exactly at these uniformly spaced times from 0 instead (a task's
        shared grid); ``dt`` and ``t_end`` are then not used.

    Returns
    -------
    Trajectory
    """
    x0, goal, duration, dt, v0 = _defaults(dmp, x0, goal, duration, dt, v0)
    t = time_grid(duration, dt, t_end) if grid is None else check_grid(grid)
    sub, h, n = _substeps(dmp, t, duration)
    if kr.fits(dmp.n_kernels, n, sub):
        basis = kr.get(dmp.kernels, dmp.K, dmp.D, dmp.alpha, h, n, sub, dmp.gate)
        st = kr.rollout_states(basis, dmp, duration, x0, goal, v0)
    else:
        st = integrate_one(dmp, t, duration, x0, goal, v0)
    return Trajectory(t, st[0], st[1], st[2], dmp.names)


def rollout_batch(
    dmp,
    *,
    x0=None,
    goals=None,
    duration: float | None = None,
    dt: float | None = None,
    v0=None,
    t_end: float | None = None,
) -> BatchTrajectory:
    """Many rollouts at one duration: starts and goals of shape (n_runs, n_dims).

    Either may be a single (n_dims,) vector, broadcast to every run.
    """
    n_d = dmp.n_dims
    x0 = dmp.x0[None] if x0 is None else check_batch(x0, n_d, "starts")
    goals = dmp.goal[None] if goals is None else check_batch(goals, n_d, "goals")
    duration = dmp.tau if duration is None else check_positive(duration, "duration")
    v0 = (dmp.v0 * (dmp.tau / duration))[None] if v0 is None else check_batch(v0, n_d, "v0")
    dt = dmp.dt if dt is None else check_positive(dt, "dt")
    try:
        x0, goals, v0 = np.broadcast_arrays(x0, goals, v0)
    except ValueError:
        raise UsageError(
            f"starts, goals and v0 have different numbers of runs: "
            f"{x0.shape[0]}, {goals.shape[0]}, {v0.shape[0]}"
        ) from None
    t = time_grid(duration, dt, t_end)
    st = responses(dmp, duration, t).combine_batch(x0, goals, v0)
    return BatchTrajectory(t, st[0], st[1], st[2], dmp.names)
