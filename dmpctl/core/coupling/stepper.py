"""Step-wise integration for online use and for coupling terms.

The state ``(x, v, s, g)`` of every run is advanced with classical RK4 in
normalized time ``u = t / tau``:

    dx/du = v
    dv/du = -K x - D v + F(s, f(s), x0, g) + sum phi(x, v)      (coupling terms)
    ds/du = -alpha s / (1 + alpha_c ||x_actual - x||^2)          (phase stopping)
    dg/du = alpha_g (g_target - g)                               (goal filter)

Without phase stopping ``s`` is the closed form ``exp(-alpha u)`` and the
forcing term at the RK4 stage times is looked up from a table computed once
for all runs. Without a goal filter the goal jumps to a new target at once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dmpctl.core.coupling import CouplingTerm, total_coupling
from dmpctl.core.discrete.rollout import time_grid
from dmpctl.core.discrete.model import DMP
from dmpctl.core.trajectory import BatchTrajectory, Trajectory
from dmpctl.core.validation import check_batch, check_positive
from dmpctl.errors import UsageError


class DMPStepper:
    """Integrate a DMP one step at a time, for one run or many at once.

    Parameters
    ----------
    dmp : DMP
    x0, goal, v0 : array, shape (n_dims,) or (n_runs, n_dims), optional
        Start, goal and initial velocity (per second); default the learned ones.
    duration : float, optional
        The time constant tau in seconds (default: the learned duration).
    couplings : sequence of CouplingTerm
        Terms added to ``tau dv/dt`` (see :mod:`dmpctl.core.coupling`).
    goal_alpha : float, optional
        Goal filter constant alpha_g; None moves the goal at once.
    phase_stop : float, optional
        alpha_c of the phase stopping term; None lets the phase run freely.
    """

    def __init__(
        self,
        dmp: DMP,
        *,
        x0=None,
        goal=None,
        v0=None,
        duration: float | None = None,
        couplings: Sequence[CouplingTerm] = (),
        goal_alpha: float | None = None,
        phase_stop: float | None = None,
    ) -> None:
        d = dmp.n_dims
        self.dmp = dmp
        self.tau = dmp.tau if duration is None else check_positive(duration, "duration")
        x0 = dmp.x0[None] if x0 is None else check_batch(x0, d, "start")
        goal = dmp.goal[None] if goal is None else check_batch(goal, d, "goal")
        v0 = (dmp.v0 * (dmp.tau / self.tau))[None] if v0 is None else check_batch(v0, d, "v0")
        try:
            x0, goal, v0 = (np.array(a) for a in np.broadcast_arrays(x0, goal, v0))
        except ValueError:
            raise UsageError("start, goal and v0 have different numbers of runs") from None
        self.n_runs = x0.shape[0]
        self.x0 = x0
        self.x = x0.copy()
        self.v = v0 * self.tau  # scaled velocity
        self.g = goal.copy()
        self.g_target = goal.copy()
        self.s = np.ones(self.n_runs)
        self.u = 0.0
        self.couplings = tuple(couplings)
        self.goal_alpha = None if goal_alpha is None else check_positive(goal_alpha, "goal_alpha")
        self.phase_stop = None if phase_stop is None else float(phase_stop)
        self._system = dmp.system

    @property
    def t(self) -> float:
        """Time since the start, seconds."""
        return self.u * self.tau

    @property
    def xd(self) -> np.ndarray:
        """Velocity per second, (n_runs, n_dims)."""
        return self.v / self.tau

    def set_goal(self, goal) -> None:
        """New goal target; with a goal filter the goal moves there smoothly."""
        self.g_target = np.array(check_batch(goal, self.dmp.n_dims, "goal"), copy=True)
        self.g_target = np.broadcast_to(self.g_target, self.x.shape).copy()
        if self.goal_alpha is None:
            self.g = self.g_target.copy()

    def perturb(self, dx=None, dxd=None) -> None:
        """Add a position offset and/or a velocity offset (per second) to the state."""
        if dx is not None:
            self.x = self.x + np.asarray(dx, dtype=float)
        if dxd is not None:
            self.v = self.v + self.tau * np.asarray(dxd, dtype=float)

    def _derivs(self, x, v, s, g, u, f, err2):
        sysf, K, D = self._system, self.dmp.K, self.dmp.D
        if f is None:
            f = self.dmp.kernels.forcing(s, self.dmp.weights)
        F = sysf.input(s[:, None], f, self.x0, g)
        dv = -K * x - D * v + F
        if self.couplings:
            dv = dv + total_coupling(self.couplings, x, v, u * self.tau)
        ds = -self.dmp.alpha * s
        if self.phase_stop is not None:
            ds = ds / (1.0 + self.phase_stop * err2)
        dg = 0.0 if self.goal_alpha is None else self.goal_alpha * (self.g_target - g)
        return v, dv, ds, dg

    def acceleration(self) -> np.ndarray:
        """Current acceleration per second squared, (n_runs, n_dims)."""
        _, dv, _, _ = self._derivs(self.x, self.v, self.s, self.g, self.u, None, 0.0)
        return dv / self.tau**2

    def step(self, dt: float, x_actual=None, _forcing=None) -> None:
        """Advance every run by ``dt`` seconds with RK4.

        ``x_actual (n_runs, n_dims)`` is the measured position for phase stopping.
        """
        h = dt / self.tau
        err2 = 0.0
        if x_actual is not None and self.phase_stop is not None:
            diff = np.asarray(x_actual, dtype=float) - self.x
            err2 = (diff * diff).sum(axis=-1)
        if _forcing is None:
            f0 = fm = f1 = None
        else:
            f0, fm, f1 = _forcing
        y = (self.x, self.v, self.s, self.g)
        k1 = self._derivs(*y, self.u, f0, err2)
        y2 = tuple(a + 0.5 * h * k for a, k in zip(y, k1, strict=True))
        k2 = self._derivs(*y2, self.u + 0.5 * h, fm, err2)
        y3 = tuple(a + 0.5 * h * k for a, k in zip(y, k2, strict=True))
        k3 = self._derivs(*y3, self.u + 0.5 * h, fm, err2)
        y4 = tuple(a + h * k for a, k in zip(y, k3, strict=True))
        k4 = self._derivs(*y4, self.u + h, f1, err2)
        self.x, self.v, self.s, self.g = (
            a + (h / 6.0) * (p + 2 * q + 2 * r + w)
            for a, p, q, r, w in zip(y, k1, k2, k3, k4, strict=True)
        )
        if self.phase_stop is None:
            self.s = np.full(self.n_runs, np.exp(-self.dmp.alpha * (self.u + h)))
        self.u += h


def rollout_coupled(
    dmp: DMP,
    *,
    x0=None,
    goals=None,
    v0=None,
    duration: float | None = None,
    dt: float | None = None,
    t_end: float | None = None,
    couplings: Sequence[CouplingTerm] = (),
    goal_alpha: float | None = None,
) -> BatchTrajectory:
    """Roll out many runs with coupling terms, vectorized across runs.

    The loop runs over time steps only. Returns a BatchTrajectory
    (x, v, a of shape (n_runs, n_steps, n_dims)).

    The goal of every run is fixed for the whole rollout (its target is the goal
    itself, so a goal filter has nothing to do), and the phase is the closed form
    ``exp(-alpha u)``: the integrator advances ``(x, v)`` only, with the input ``F``
    at the RK4 stage times tabulated in blocks for all runs
    (:func:`_rk4_fixed_goal`).
    """
    st = DMPStepper(
        dmp,
        x0=x0,
        goal=goals,
        v0=v0,
        duration=duration,
        couplings=couplings,
        goal_alpha=goal_alpha,
    )
    dt = dmp.dt if dt is None else check_positive(dt, "dt")
    t = time_grid(st.tau, dt, t_end)
    X, V, A = _rk4_fixed_goal(dmp, st.x0, st.g, st.v, st.tau, t, st.couplings)
    return BatchTrajectory(t, X, V, A, dmp.names)


_BLOCK = 64  # steps of the input table computed at once


def _rk4_fixed_goal(
    dmp: DMP,
    x0: np.ndarray,
    g: np.ndarray,
    v: np.ndarray,
    tau: float,
    t: np.ndarray,
    couplings: Sequence[CouplingTerm],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Classical RK4 of ``dx/du = v, dv/du = F(u) - K x - D v + sum phi`` on the grid ``t``.

    ``x0, g, v (n_runs, n_dims)`` are the starts (also the initial positions), goals and
    initial scaled velocities. ``F(u)`` is exact at the stage times: the phase
    ``s = exp(-alpha u)`` and the forcing term are evaluated there, for blocks of
    ``_BLOCK`` steps and all runs at once. The first stage of each step is the
    derivative at the state the previous step produced, so it is also that sample's
    acceleration: four evaluations of the coupling terms per step.

    Returns x, v (per s), a (per s^2), each (n_runs, n_steps, n_dims).
    """
    n = t.shape[0]
    R, d = x0.shape
    h = (t[1] - t[0]) / tau
    hh, h6 = 0.5 * h, h / 6.0
    K, D = dmp.K, dmp.D
    (a1, a_s, a_f), (b1, b_s, b_f), (c1, c_s, c_f) = (
        dmp.system.goal,
        dmp.system.start,
        dmp.system.free,
    )

    def inputs(u: np.ndarray) -> np.ndarray:
        """``F (len(u), n_runs, n_dims)`` at normalized times u."""
        s = np.exp(-dmp.alpha * u)
        f = dmp.forcing(s)
        s = s[:, None]
        Fg = a1 + a_s * s + a_f * f
        Fx = b1 + b_s * s + b_f * f
        Fc = c1 + c_s * s + c_f * f
        return g * Fg[:, None] + x0 * Fx[:, None] + Fc[:, None]

    X = np.empty((R, n, d))
    Vs = np.empty((R, n, d))
    Acc = np.empty((R, n, d))
    x = np.array(x0, dtype=float)
    v = np.array(v, dtype=float)
    terms = tuple(couplings)

    def deriv(F: np.ndarray, x: np.ndarray, v: np.ndarray, time: float) -> np.ndarray:
        dv = F - K * x
        dv -= D * v
        if terms:
            dv += total_coupling(terms, x, v, time)
        return dv

    k_idx = np.arange(n)
    F_grid = F_mid = None
    base = -_BLOCK
    acc = deriv(inputs(np.zeros(1))[0], x, v, 0.0)
    X[:, 0], Vs[:, 0], Acc[:, 0] = x, v, acc
    for k in range(n - 1):
        j = k - base
        if j >= _BLOCK:
            base = k
            j = 0
            stop = min(k + _BLOCK, n - 1)
            F_grid = inputs(k_idx[k + 1 : stop + 1] * h)  # F at the ends of the steps
            F_mid = inputs((k_idx[k:stop] + 0.5) * h)
        tm = (k + 0.5) * h * tau
        t1 = (k + 1) * h * tau
        Fm, F1 = F_mid[j], F_grid[j]
        x2 = x + hh * v
        v2 = v + hh * acc
        a2 = deriv(Fm, x2, v2, tm)
        x3 = x + hh * v2
        v3 = v + hh * a2
        a3 = deriv(Fm, x3, v3, tm)
        x4 = x + h * v3
        v4 = v + h * a3
        a4 = deriv(F1, x4, v4, t1)
        v2 += v3
        v2 *= 2.0
        v2 += v
        v2 += v4
        a2 += a3
        a2 *= 2.0
        a2 += acc
        a2 += a4
        x = x + h6 * v2
        v = v + h6 * a2
        acc = deriv(F1, x, v, t1)
        X[:, k + 1], Vs[:, k + 1], Acc[:, k + 1] = x, v, acc
    Vs /= tau
    Acc /= tau * tau
    return X, Vs, Acc


def rollout_online(dmp: DMP, **kwargs) -> Trajectory:
    """:func:`rollout_coupled` for one run, as a Trajectory."""
    return rollout_coupled(dmp, **kwargs).run(0)
