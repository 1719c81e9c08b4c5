"""One interface over dmpctl and its peers, for the side-by-side benchmark.

Each adapter learns from raw arrays and rolls out on the demo's own time grid::

    a = ADAPTERS["movement_primitives"]()
    a.learn(t, y, n_kernels=50)     # t (n,), y (n, d): from raw arrays, setup included
    x = a.rollout(n)                # (n, d): the demo's start, goal, duration and grid
    x = a.rollout_to(goal)          # (n, d): same, to a new goal (d,)
    X = a.rollout_many(goals)       # (R, n, d): one call (dmpctl) or a Python loop (peers)

The peers are used as installed (movement-primitives 0.9.1, pydmps 0.2), unpatched, with their
documented entry points; the choices needed to put them on the demo's grid are commented
below and in bench/README.md. ``quirks`` collects what an adapter had to work around.
"""

from __future__ import annotations

import numpy as np


class Adapter:
    """Common interface; subclasses implement learn and _run."""

    name = ""
    label = ""
    batched = False  # rollout_many is one vectorized call, not a loop

    def __init__(self) -> None:
        self.quirks: list[str] = []
        self.n = 0
        self.goal = np.zeros(0)

    def learn(self, t: np.ndarray, y: np.ndarray, n_kernels: int = 50) -> None:
        raise NotImplementedError

    def _run(self, goal: np.ndarray | None) -> np.ndarray:
        raise NotImplementedError

    def rollout(self, n_steps: int) -> np.ndarray:
        """Reproduce the demo: its start, goal and duration, on its own grid of n_steps."""
        if n_steps != self.n:
            raise ValueError(f"{self.name}: rollout on the demo grid of {self.n} samples only")
        return self._run(None)

    def rollout_to(self, goal: np.ndarray) -> np.ndarray:
        """Roll out to a new goal (d,), same start, duration and grid."""
        return self._run(np.asarray(goal, dtype=float))

    def rollout_many(self, goals: np.ndarray) -> np.ndarray:
        """Roll out to each goal in goals (R, d): a loop for libraries without a batch call."""
        return np.stack([self._run(np.asarray(g, dtype=float)) for g in goals])


class DmpctlAdapter(Adapter):
    """dmpctl: ``learn(Demo(t, y))``, ``rollout``, and ``rollout_batch`` for many goals."""

    name = "dmpctl"
    batched = True

    def __init__(self) -> None:
        super().__init__()
        import dmpctl

        self._dmpctl = dmpctl
        self.label = f"dmpctl {dmpctl.__version__}"

    def learn(self, t: np.ndarray, y: np.ndarray, n_kernels: int = 50) -> None:
        dmpctl = self._dmpctl
        self.n = len(t)
        self.goal = np.array(y[-1], dtype=float)
        self.dmp = dmpctl.learn(dmpctl.Demo(t, y), n_kernels=n_kernels)

    def _run(self, goal: np.ndarray | None) -> np.ndarray:
        if goal is None:
            traj = self._dmpctl.rollout(self.dmp)
        else:
            traj = self._dmpctl.rollout(self.dmp, goal=goal)
        return traj.x

    def rollout_many(self, goals: np.ndarray) -> np.ndarray:
        return self._dmpctl.rollout_batch(self.dmp, goals=np.asarray(goals, dtype=float)).x


class MovementPrimitivesAdapter(Adapter):
    """movement_primitives.dmp.DMP: imitate, then open_loop (its default rk4-cython step).

    ``execution_time`` is the demo's duration and ``dt`` its sample spacing, so open_loop runs
    on the demo's grid. open_loop builds its grid with ``np.arange(0, T + dt, dt)``, which for
    some durations holds one sample more (at T + dt): that sample is dropped and noted.
    """

    name = "movement_primitives"

    def __init__(self) -> None:
        super().__init__()
        import importlib.metadata

        from movement_primitives.dmp import DMP

        self._DMP = DMP
        self.label = f"movement-primitives {importlib.metadata.version('movement-primitives')}"

    def learn(self, t: np.ndarray, y: np.ndarray, n_kernels: int = 50) -> None:
        t = np.asarray(t, dtype=float)
        y = np.asarray(y, dtype=float)
        self.n = len(t)
        self.t = t - t[0]
        duration = float(self.t[-1])
        self.dmp = self._DMP(
            n_dims=y.shape[1],
            execution_time=duration,
            dt=duration / (self.n - 1),
            n_weights_per_dim=n_kernels,
        )
        self.dmp.imitate(self.t, y)
        self.goal = np.array(self.dmp.goal_y, dtype=float)

    def _run(self, goal: np.ndarray | None) -> np.ndarray:
        self.dmp.configure(goal_y=self.goal if goal is None else goal)
        t, x = self.dmp.open_loop()
        if len(t) != self.n:
            if len(t) == self.n + 1:
                note = "open_loop returned n + 1 samples (np.arange grid); the last is dropped"
            else:
                raise RuntimeError(f"movement_primitives returned {len(t)} samples for {self.n}")
            if note not in self.quirks:
                self.quirks.append(note)
            t, x = t[: self.n], x[: self.n]
        return x


def _pydmps_dt(n: int) -> float:
    """Largest dt <= 1/(n-1) for which pydmps' int(1.0 / dt) is exactly n - 1 steps."""
    dt = 1.0 / (n - 1)
    while int(1.0 / dt) < n - 1:
        dt = float(np.nextafter(dt, 0.0))
    return dt


class PydmpsAdapter(Adapter):
    """pydmps.dmp_discrete.DMPs_discrete: imitate_path, then rollout.

    pydmps has no duration: its discrete canonical system always runs over one time unit
    (``cs.run_time = 1.0``) with the default phase constant ``ax = 1`` (so the phase ends at
    exp(-1) = 0.37, not near 0). With ``dt = 1 / (n - 1)`` one pydmps time unit is the demo's
    duration (t_demo = T * t_pydmps); imitate_path then resamples the demo onto n - 1 points
    and ``rollout(timesteps=n - 1, tau=1.0)`` covers the whole duration. Its step records the
    state *after* each step, so the start state is prepended to put it on the demo's grid.
    """

    name = "pydmps"

    def __init__(self) -> None:
        super().__init__()
        import importlib.metadata

        from pydmps.dmp_discrete import DMPs_discrete

        self._cls = DMPs_discrete
        self.label = f"pydmps {importlib.metadata.version('pydmps')}"

    def learn(self, t: np.ndarray, y: np.ndarray, n_kernels: int = 50) -> None:
        y = np.asarray(y, dtype=float)
        self.n = len(t)
        dmp = self._cls(n_dmps=y.shape[1], n_bfs=n_kernels, dt=_pydmps_dt(self.n))
        if dmp.timesteps != self.n - 1:
            raise RuntimeError(f"pydmps has {dmp.timesteps} steps, expected {self.n - 1}")
        dmp.imitate_path(y_des=np.ascontiguousarray(y.T))
        self.dmp = dmp
        self.goal = np.array(dmp.goal, dtype=float)
        moved = np.flatnonzero(self.goal != y[-1])
        if moved.size:
            note = (
                f"imitate_path moved the goal of dims {moved.tolist()} by 1e-4 "
                "(check_offset: start == goal)"
            )
            if note not in self.quirks:
                self.quirks.append(note)

    def _run(self, goal: np.ndarray | None) -> np.ndarray:
        self.dmp.goal = (self.goal if goal is None else goal).copy()
        y_track, _, _ = self.dmp.rollout(timesteps=self.n - 1, tau=1.0)
        return np.vstack([self.dmp.y0[np.newaxis, :], y_track])

    def final_phase(self) -> float:
        """Phase value after a full rollout (the canonical system state at the end)."""
        return float(self.dmp.cs.x)


ADAPTERS: dict[str, type[Adapter]] = {
    "dmpctl": DmpctlAdapter,
    "movement_primitives": MovementPrimitivesAdapter,
    "pydmps": PydmpsAdapter,
}
