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
from dmpctl.core.integrate import time_grid
from dmpctl.core.primitive import DMP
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
    h = (t[1] - t[0]) / st.tau
    n = t.shape[0]
    # The phase is the same for every run: tabulate f at the RK4 stage times once.
    u = np.arange(n) * h
    f_grid = dmp.forcing(np.exp(-dmp.alpha * u))
    f_mid = dmp.forcing(np.exp(-dmp.alpha * (u[:-1] + 0.5 * h)))
    R, d = st.n_runs, dmp.n_dims
    X = np.empty((R, n, d))
    V = np.empty((R, n, d))
    A = np.empty((R, n, d))
    X[:, 0], V[:, 0], A[:, 0] = st.x, st.xd, st.acceleration()
    for k in range(n - 1):
        st.step(t[1] - t[0], _forcing=(f_grid[k], f_mid[k], f_grid[k + 1]))
        X[:, k + 1], V[:, k + 1], A[:, k + 1] = st.x, st.xd, st.acceleration()
    return BatchTrajectory(t, X, V, A, dmp.names)


def rollout_online(dmp: DMP, **kwargs) -> Trajectory:
    """:func:`rollout_coupled` for one run, as a Trajectory."""
    return rollout_coupled(dmp, **kwargs).run(0)
