"""One RK4 scheme for DMPs with coupling terms: step by step, or a whole rollout.

The classical RK4 step (:func:`rk4_step`) advances ``dy/du = f(u, y)`` by ``h``
in normalized time ``u = t / tau`` (``f`` is given a stage, whatever identifies u):

    k1 = f(u, y)             k2 = f(u + h/2, y + h/2 k1)
    k3 = f(u + h/2, y + h/2 k2)    k4 = f(u + h, y + h k3)
    y(u + h) = y + h/6 (k1 + 2 (k2 + k3) + k4)

Every integration of this module is that step.

* :class:`DMPStepper`, one step at a time (online use), on ``y = (x, v, s, g)``::

    dx/du = v
    dv/du = F(s, f(s), x0, g) - K x - D v + sum phi(x, v)      (coupling terms)
    ds/du = -alpha s / (1 + alpha_c ||x_actual - x||^2)          (phase stopping)
    dg/du = alpha_g (g_target - g)                               (goal filter)

  Without phase stopping ``s`` is reset to its closed form ``exp(-alpha u)``
  after each step; without a goal filter the goal jumps to a new target at once.

* :func:`rollout_coupled`, a whole rollout to fixed goals, on ``y = (x, v)``:
  the phase is ``exp(-alpha u)``, so the input ``F(u)`` is exact at the stage
  times, and :func:`integrate` reuses each sample's derivative as the next
  step's ``k1`` (it is also the sample's acceleration). When every term offers
  ``compiled()`` (see :mod:`dmpctl.core.coupling`) the whole loop runs compiled
  (:func:`dmpctl.core.coupling.compiled.rk4_runs`, numba): the same stages and the
  same arithmetic, the terms' kernels called at each stage. Otherwise (any plain
  callable) it is vectorized across runs in numpy, the terms' ``__call__`` at each
  stage.

Coupling terms are bound to the primitive and the rollout's ``tau`` once
(:func:`dmpctl.core.coupling.bind`).
``dmp`` is a discrete DMP (:class:`dmpctl.core.discrete.model.DMP`: ``K, D,
alpha, system, forcing, kernels, weights, x0, goal, v0, tau, dt, names``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from itertools import count
from typing import Any

import numpy as np

from dmpctl.core.coupling import (
    CouplingTerm,
    PointTerm,
    bind,
    kernel_arrays,
    point_table,
    total_coupling,
)
from dmpctl.core.coupling.links import prepare
from dmpctl.core.timegrid import check_grid, time_grid
from dmpctl.core.trajectory import BatchTrajectory
from dmpctl.core.validation import check_batch, check_positive
from dmpctl.errors import UsageError

#: f(stage, y) -> dy/du, y and dy lists of components (arrays or floats).
Derivative = Callable[[Any, list], list]

_BLOCK = 64  # steps of the input table computed at once (vectorized system)


def rk4_step(f: Derivative, y: list, k1: list, mid: Any, end: Any, h: float) -> list:
    """One classical RK4 step of ``dy/du = f(stage, y)`` from ``y`` with ``k1 = f(start, y)``.

    ``y`` and ``k1`` are lists of components (arrays or floats, anything with ``+``
    and a product by a float); ``mid`` and ``end`` are the stages ``f`` is given at
    ``u + h/2`` and ``u + h``. Returns ``y(u + h)``.
    """
    # zip without strict: the lengths match by construction, and strict costs ~3% of a
    # single run in floats.
    hh = 0.5 * h
    k2 = f(mid, [a + hh * k for a, k in zip(y, k1)])  # noqa: B905
    k3 = f(mid, [a + hh * k for a, k in zip(y, k2)])  # noqa: B905
    k4 = f(end, [a + h * k for a, k in zip(y, k3)])  # noqa: B905
    h6 = h / 6.0
    return [a + h6 * (p + 2.0 * (q + r) + w) for a, p, q, r, w in zip(y, k1, k2, k3, k4)]  # noqa: B905


def integrate(
    f: Derivative,
    y: list,
    first: Any,
    steps: Iterator[tuple[Any, Any]],
    h: float,
    record: Callable[[list, list], None],
) -> None:
    """RK4 on a uniform grid of step ``h``, each sample's derivative reused as ``k1``.

    ``first`` is the stage at the start and ``steps`` yields each step's stages
    ``(mid, end)``; ``record(y, dy)`` receives every sample, the start included,
    with its derivative.
    """
    dy = f(first, y)
    record(y, dy)
    for mid, end in steps:
        y = rk4_step(f, y, dy, mid, end, h)
        dy = f(end, y)
        record(y, dy)


def _acceleration(
    F: np.ndarray, x: np.ndarray, v: np.ndarray, K: float, D: float, terms: tuple, t: float
) -> np.ndarray:
    """``dv/du = F - K x - D v + sum phi(x, v, t)``, arrays (n_runs, n_dims)."""
    dv = F - K * x
    dv -= D * v
    if terms:
        dv += total_coupling(terms, x, v, t)
    return dv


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
        Terms added to ``tau dv/dt`` (see :mod:`dmpctl.core.coupling`), bound to tau.
    goal_alpha : float, optional
        Goal filter constant alpha_g; None moves the goal at once.
    phase_stop : float, optional
        alpha_c of the phase stopping term; None lets the phase run freely.
    """

    def __init__(
        self,
        dmp,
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
        self.couplings = bind(couplings, self.tau, dmp)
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

    def _derivs(self, u: float, y: list, err2) -> list:
        """``d(x, v, s, g)/du`` at normalized time u; err2 the squared tracking error."""
        dmp = self.dmp
        x, v, s, g = y
        z, f = dmp.drive(s)  # the gate stops with the phase
        F = self._system.input(z[:, None], f, self.x0, g)
        dv = _acceleration(F, x, v, dmp.K, dmp.D, self.couplings, u * self.tau)
        ds = -dmp.alpha * s
        if self.phase_stop is not None:
            ds = ds / (1.0 + self.phase_stop * err2)
        dg = 0.0 if self.goal_alpha is None else self.goal_alpha * (self.g_target - g)
        return [v, dv, ds, dg]

    def acceleration(self) -> np.ndarray:
        """Current acceleration per second squared, (n_runs, n_dims)."""
        dv = self._derivs(self.u, [self.x, self.v, self.s, self.g], 0.0)[1]
        return dv / self.tau**2

    def step(self, dt: float, x_actual=None) -> None:
        """Advance every run by ``dt`` seconds with RK4.

        ``x_actual (n_runs, n_dims)`` is the measured position for phase stopping.
        """
        h = dt / self.tau
        err2 = 0.0
        if x_actual is not None and self.phase_stop is not None:
            diff = np.asarray(x_actual, dtype=float) - self.x
            err2 = (diff * diff).sum(axis=-1)

        def f(u: float, y: list) -> list:
            return self._derivs(u, y, err2)

        y = [self.x, self.v, self.s, self.g]
        self.x, self.v, self.s, self.g = rk4_step(
            f, y, f(self.u, y), self.u + 0.5 * h, self.u + h, h
        )
        if self.phase_stop is None:
            self.s = np.full(self.n_runs, np.exp(-self.dmp.alpha * (self.u + h)))
        self.u += h


def rollout_coupled(
    dmp,
    *,
    x0=None,
    goals=None,
    v0=None,
    duration: float | None = None,
    dt: float | None = None,
    t_end: float | None = None,
    couplings: Sequence[CouplingTerm] = (),
    grid: np.ndarray | None = None,
) -> BatchTrajectory:
    """Roll out many runs with coupling terms to fixed goals.

    ``x0, goals, v0 (n_dims,) or (n_runs, n_dims)`` broadcast against each other
    (defaults as in :class:`DMPStepper`); ``duration`` is tau in seconds, ``dt`` the
    output step (default the learned one), ``t_end`` the end of the grid (default
    the duration); or ``grid``, uniform times from 0 (a task's shared grid), in place
    of ``dt`` and ``t_end``. Compiled where every term allows, else vectorized across
    runs in numpy (module docstring).

    Returns a BatchTrajectory (x, v, a of shape (n_runs, n_steps, n_dims)).
    """
    st = DMPStepper(dmp, x0=x0, goal=goals, v0=v0, duration=duration, couplings=couplings)
    if grid is None:
        t = time_grid(st.tau, dmp.dt if dt is None else check_positive(dt, "dt"), t_end)
    else:
        t = check_grid(grid)
    n, h = t.shape[0], float(t[1] - t[0]) / st.tau
    fine: list = []  # the reference's stage drive, if a term asks for the reference

    def unperturbed() -> tuple:
        fine.append(stage_drive(dmp, h, n, 4))
        return _unperturbed(dmp, st, t, fine[0])

    st.couplings = prepare(st.couplings, unperturbed)
    # the rollout's stages are every other stage of the reference's (u = (j / 4) h, j even)
    drive = tuple(a[::2] for a in fine[0]) if fine else stage_drive(dmp, h, n, 2)
    # No terms: numpy (the same bits), so that numba is not imported for a plain rollout.
    specs = _compiled_specs(st.couplings, dmp.n_dims) if st.couplings else None
    if specs is None:
        X, V, A = _vectorized(dmp, st, n, h, drive)
    else:
        X, V, A = _compiled(dmp, st, n, h, specs, drive)
    return BatchTrajectory(t, X, V, A, dmp.names)


def _unperturbed(dmp, st: DMPStepper, t: np.ndarray, drive: tuple) -> tuple:
    """The rollout without coupling terms at every RK4 stage time (``t`` halved, step
    ``h / 2``; ``drive`` its stage drive, :func:`stage_drive` with ``sub = 4``): times, x
    and v per second (see :func:`dmpctl.core.coupling.links.prepare`)."""
    half = np.linspace(t[0], t[-1], 2 * t.shape[0] - 1)
    bare = DMPStepper(dmp, x0=st.x0, goal=st.g, v0=st.v / st.tau, duration=st.tau)
    h = float(t[1] - t[0]) / st.tau
    X, V, _ = _compiled(dmp, bare, half.shape[0], 0.5 * h, _compiled_specs((), dmp.n_dims), drive)
    return half, X, V


#: OpenBLAS keeps a product of up to 2^18 multiply-adds on one thread.
_ONE_THREAD_MADDS = 2**18


def stage_drive(dmp, h: float, n: int, sub: int) -> tuple[np.ndarray, np.ndarray]:
    """``dmp.drive`` (z (m,), f (m, n_dims)) at ``u_j = (j / sub) h``, ``j = 0 .. sub (n -
    1)``, phase ``exp(-alpha u)``: every RK4 stage time of ``n`` samples of step ``h``
    (``sub = 2``: the start, then each step's midpoint and end) or of step ``h / 2`` (``sub
    = 4``), whose even rows are those of ``sub = 2`` (the same values of u: ``j / 4`` and
    ``j / 2`` are exact).

    Computed once for every run and both loops, so they take the same bits; in chunks of
    rows whose product ``means @ weights`` OpenBLAS keeps on one thread: a threaded one
    left its threads spinning through the compiled loop after it (twice the CPU time of
    one run on 2 cores, and under load 10 times the product's wall time).
    """
    u = np.arange(sub * (n - 1) + 1) * (1.0 / sub) * h
    rows = max(8, _ONE_THREAD_MADDS // max(dmp.weights.size, 1) // 8 * 8)
    z, f = np.empty(u.shape[0]), np.empty((u.shape[0], dmp.n_dims))
    for lo in range(0, u.shape[0], rows):
        z[lo : lo + rows], f[lo : lo + rows] = dmp.drive(np.exp(-dmp.alpha * u[lo : lo + rows]))
    return z, f


def _inputs(dmp, drive: tuple, x0: np.ndarray, g: np.ndarray) -> Callable[[Any], np.ndarray]:
    """``F (len(rows), n_runs, n_dims)`` at rows (an index or slice) of the stage drive."""
    z, f = drive

    def inputs(rows) -> np.ndarray:
        return dmp.system.input(z[rows, None, None], f[rows, None, :], x0, g)

    return inputs


def _vectorized(dmp, st: DMPStepper, n: int, h: float, drive: tuple):
    """x, v (per s), a (per s^2), each (n_runs, n_steps, n_dims), numpy across runs, for
    ``n`` samples of step ``h`` (normalized time) with the stage ``drive``."""
    tau = st.tau
    R, d = st.x0.shape
    K, D, terms = dmp.K, dmp.D, st.couplings
    inputs = _inputs(dmp, drive, st.x0, st.g)

    def f(stage: tuple, y: list) -> list:
        F, time = stage
        x, v = y
        return [v, _acceleration(F, x, v, K, D, terms, time)]

    def steps() -> Iterator[tuple[tuple, tuple]]:
        for base in range(0, n - 1, _BLOCK):
            ks = np.arange(base, min(base + _BLOCK, n - 1))
            F_mid, F_end = inputs(2 * ks + 1), inputs(2 * ks + 2)
            for j, k in enumerate(ks.tolist()):
                yield (F_mid[j], (k + 0.5) * h * tau), (F_end[j], (k + 1) * h * tau)

    X, V, A = (np.empty((R, n, d)) for _ in range(3))
    sample = count()

    def record(y: list, dy: list) -> None:
        k = next(sample)
        X[:, k], V[:, k], A[:, k] = y[0], y[1], dy[1]

    integrate(f, [st.x, st.v], (inputs(slice(0, 1))[0], 0.0), steps(), h, record)
    V /= tau
    A /= tau * tau
    return X, V, A


def _compiled_specs(terms: Sequence[CouplingTerm], n_dims: int) -> tuple | None:
    """The terms' ``compiled(n_dims)`` as the point-field table and the arm tuple of
    :func:`dmpctl.core.coupling.compiled.rk4_runs`, or None if a term has none (a plain
    callable) or there are several arm terms."""
    points, arms = [], []
    for term in terms:
        compiled = getattr(term, "compiled", None)
        if compiled is None:
            return None
        spec = compiled(n_dims)
        (points if isinstance(spec, PointTerm) else arms).append(spec)
    if len(arms) > 1:
        return None
    # no arm: None, for which the loop is compiled without the arm's kernels (seconds less)
    arm = kernel_arrays(arms[0]) if arms else None
    return kernel_arrays(point_table(points, n_dims)), arm


def _compiled(dmp, st: DMPStepper, n: int, h: float, specs: tuple, drive: tuple):
    """:func:`_vectorized` in one compiled loop, ``_BLOCK`` runs at a time (the inputs of
    a block at every stage, (n_steps, runs, n_dims), are computed in numpy first)."""
    from dmpctl.core.coupling.compiled import rk4_runs

    tau = float(st.tau)
    R, d = st.x0.shape
    table, arm = specs
    X, V, A = (np.empty((R, n, d)) for _ in range(3))
    x, v, g = (np.broadcast_to(a, (R, d)) for a in (st.x, st.v, st.g))
    for lo in range(0, R, _BLOCK):
        sl = slice(lo, min(lo + _BLOCK, R))
        inputs = _inputs(dmp, drive, st.x0[sl], g[sl])
        F0, Fmid, Fend = (
            np.ascontiguousarray(inputs(rows))
            for rows in (slice(0, 1), slice(1, None, 2), slice(2, None, 2))
        )
        rk4_runs(
            F0[0], Fmid, Fend, np.ascontiguousarray(x[sl]), np.ascontiguousarray(v[sl]),
            float(dmp.K), float(dmp.D), h, tau, table, arm, lo, X[sl], V[sl], A[sl],
        )  # fmt: skip
    V /= tau
    A /= tau * tau
    return X, V, A
