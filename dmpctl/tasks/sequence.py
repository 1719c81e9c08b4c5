"""Rolling a task out: steps in sequence, handed over state to state, optionally blended.

Timing. Step k's movement lasts ``T_k`` (its ``duration``, ``tau`` times the
learned duration, or the learned duration); then its DMP keeps running for
``hold_k`` seconds (plus the next step's ``wait``), resting at its goal. The
next step's rollout starts ``blend`` seconds before that span ends, from the
state (position and velocity) of the previous step's rollout at that instant,
so its start velocity is the previous step's velocity there. The task starts
at rest at its start (default: the first primitive's learned start), after the
first step's ``wait``. Total time: ``wait_1 + sum(T_k + hold_k + wait_k+1) -
(n - 1) blend``.

The output lies on one uniform grid of step ``dt`` (default: the smallest
learned dt of the primitives), adjusted by less than half a step over the whole
task so that it lands on the end; every hand-over is on a grid sample (holds
and the blend are rounded to the grid, the movements' time constants are not).

Hand-over. Without blending, sample ``t_k`` belongs to the new step: the
position and the velocity are continuous (the new rollout starts from the old
state), the acceleration jumps by the difference of the two systems'
accelerations. With ``blend = B > 0`` the two rollouts are cross-faded over
``[t_k, t_k + B]`` with the quintic smoothstep ``w(r) = 10 r^3 - 15 r^4 + 6
r^5`` (w, w' and w'' are 0 at r = 0 and w = 1, w' = w'' = 0 at r = 1)::

    x = (1 - w) x_old + w x_new
    v = (1 - w) v_old + w v_new + w' (x_new - x_old)
    a = (1 - w) a_old + w a_new + 2 w' (v_new - v_old) + w'' (x_new - x_old)

so position, velocity and acceleration are continuous across the window (the
written v and a are the exact derivatives of the written x). The jumps
reported per boundary are measured between the one-sided states at the
hand-over (and, with blending, at both edges of the window).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from dmpctl.core.discrete.model import DMP
from dmpctl.core.trajectory import Trajectory
from dmpctl.errors import DataError, UsageError
from dmpctl.tasks.model import Step, Task

#: Builds the coupling terms of a step with obstacles: (step, names, where) -> terms.
CouplingFactory = Callable[[Step, Sequence[str], str], Sequence[Any]]


@dataclass(frozen=True)
class StepResult:
    """What one step did (times in seconds from the task's start)."""

    index: int  # 0-based
    primitive: str
    t_start: float  # its rollout starts (the hand-over into it)
    t_move_end: float  # t_start + duration
    t_end: float  # the next step takes over (or the task ends)
    duration: float
    start: np.ndarray
    goal: np.ndarray
    final_error: float  # max |x(t_end) - goal|
    min_clearance: float | None = None  # to the step's obstacles' surfaces

    def to_json(self, names: Sequence[str]) -> dict[str, Any]:
        out = {
            "step": self.index + 1,
            "primitive": self.primitive,
            "t_start": self.t_start,
            "t_move_end": self.t_move_end,
            "t_end": self.t_end,
            "duration": self.duration,
            "start": dict(zip(names, self.start.tolist(), strict=True)),
            "goal": dict(zip(names, self.goal.tolist(), strict=True)),
            "final_error": self.final_error,
        }
        if self.min_clearance is not None:
            out["min_clearance"] = self.min_clearance
        return out


@dataclass(frozen=True)
class Boundary:
    """The hand-over from step ``after`` to the next (1-based), and its jumps.

    Jumps are the largest absolute difference over the dimensions between the
    states on either side (position, velocity per s, acceleration per s^2).
    """

    after: int
    t: float
    blend: float
    jump_pos: float
    jump_vel: float
    jump_acc: float

    def to_json(self) -> dict[str, Any]:
        return {
            "after_step": self.after,
            "t": self.t,
            "blend": self.blend,
            "jump_pos": self.jump_pos,
            "jump_vel": self.jump_vel,
            "jump_acc": self.jump_acc,
        }


@dataclass(frozen=True)
class Composition:
    """A task rolled out: one continuous trajectory, per-step results, boundaries."""

    trajectory: Trajectory
    steps: tuple[StepResult, ...]
    boundaries: tuple[Boundary, ...]
    blend: float
    dt: float

    @property
    def names(self) -> tuple[str, ...]:
        return self.trajectory.names

    def max_jumps(self) -> dict[str, float]:
        """The largest jump over all boundaries (0 when there is one step)."""
        b = self.boundaries
        return {
            "position": max((x.jump_pos for x in b), default=0.0),
            "velocity": max((x.jump_vel for x in b), default=0.0),
            "acceleration": max((x.jump_acc for x in b), default=0.0),
        }

    def summary(self, name: str | None = None) -> dict[str, Any]:
        """A JSON-ready summary (like ``dmpctl rollout --json``, plus steps and boundaries)."""
        from dmpctl.core.batch import peak

        traj, names = self.trajectory, self.names
        last = self.steps[-1]
        err = np.abs(traj.x[-1] - last.goal)
        return {
            "task": name,
            "duration": float(traj.t[-1]),
            "dt": self.dt,
            "n_steps": int(traj.n_steps),
            "blend": self.blend,
            "start": dict(zip(names, traj.x[0].tolist(), strict=True)),
            "end": dict(zip(names, traj.x[-1].tolist(), strict=True)),
            "goal": dict(zip(names, last.goal.tolist(), strict=True)),
            "final_error": float(err.max()),
            "peak_vel": dict(zip(names, peak(np.abs(traj.v)).tolist(), strict=True)),
            "peak_acc": dict(zip(names, peak(np.abs(traj.a)).tolist(), strict=True)),
            "steps": [s.to_json(names) for s in self.steps],
            "boundaries": [b.to_json() for b in self.boundaries],
            "max_jump": self.max_jumps(),
        }


def smoothstep(r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic smoothstep ``w(r)`` and its first two derivatives in r, for r in [0, 1]."""
    r = np.clip(r, 0.0, 1.0)
    w = r * r * r * (10.0 + r * (-15.0 + 6.0 * r))
    dw = 30.0 * r * r * (1.0 - r) ** 2
    ddw = 60.0 * r * (1.0 - r) * (1.0 - 2.0 * r)
    return w, dw, ddw


def step_duration(step: Step, dmp: DMP) -> float:
    """The movement's duration in seconds: ``duration``, ``tau`` x learned, or learned."""
    if step.duration is not None:
        return float(step.duration)
    if step.tau is not None:
        return float(dmp.tau * step.tau)
    return float(dmp.tau)


def check_dimensions(task: Task, prims: Mapping[str, DMP]) -> tuple[str, ...]:
    """The steps' common dimension names; DataError at the first step that differs."""
    names = prims[task.steps[0].primitive].names
    for i in range(1, len(task.steps)):
        prev, cur = task.steps[i - 1].primitive, task.steps[i].primitive
        a, b = prims[prev].names, prims[cur].names
        if a != b:
            raise DataError(
                f"{task.where(i)}primitive {cur!r} has dimensions {', '.join(b)}, but step "
                f"{i} ({prev!r}) has {', '.join(a)}: consecutive steps must share "
                "dimension names"
            )
    return tuple(names)


def compose(
    task: Task,
    prims: Mapping[str, DMP],
    *,
    couplings: CouplingFactory | None = None,
) -> Composition:
    """Roll ``task`` out with the primitives ``prims`` (name -> DMP) into one trajectory.

    Parameters
    ----------
    task : Task
        Its steps' primitives must all be in ``prims`` and share dimension names.
    prims : mapping of str to DMP
    couplings : callable, optional
        ``couplings(step, names, where) -> terms`` for steps with obstacles (the
        terms are added to the transformation system, :mod:`dmpctl.core.coupling`).
        Default: :func:`obstacle_couplings`.

    Returns
    -------
    Composition

    Raises
    ------
    DataError
        Dimension mismatches, goals of the wrong length, a blend or dt that does
        not fit the steps.
    UsageError
        Obstacles when obstacle avoidance is not available.
    """
    if not task.steps:
        raise DataError(f"{task.where()}the task has no steps")
    missing = [p for p in task.primitives if p not in prims]
    if missing:
        raise DataError(f"{task.where()}no primitive {missing[0]!r} given")
    names = check_dimensions(task, prims)
    task = task.resolved(names)
    steps = task.steps
    n, d = len(steps), len(names)
    dmps = [prims[s.primitive] for s in steps]
    T = [step_duration(s, m) for s, m in zip(steps, dmps, strict=True)]
    terms: list[Sequence[Any]] = []
    for i, s in enumerate(steps):
        if s.obstacles:
            for j, o in enumerate(s.obstacles):
                if len(o) != d + 1:
                    raise DataError(
                        f"{task.where(i)}obstacles[{j}] has {len(o)} numbers, but primitive "
                        f"{s.primitive!r} has {d} dimensions ({', '.join(names)}): give "
                        f"[{', '.join(names)}, r]"
                    )
            where = task.where(i)
            if couplings is None:
                terms.append(obstacle_couplings(s, names, where, prims[s.primitive]))
            else:
                terms.append(couplings(s, names, where))
        else:
            terms.append(())

    # Spans: the movement, its hold, and the next step's wait.
    span = [T[i] + steps[i].hold + (steps[i + 1].wait if i + 1 < n else 0.0) for i in range(n)]
    blend = float(task.blend) if n > 1 else 0.0
    for i in range(n):
        need = blend * ((i > 0) + (i < n - 1))
        if need > span[i] * (1 + 1e-12):
            raise DataError(
                f"{task.where()}blend {blend:g} s does not fit step {i + 1} "
                f"({steps[i].primitive!r}): its duration plus hold is {span[i]:g} s, and a step "
                "must last at least as long as the blends into and out of it"
            )
    dt = task.dt if task.dt is not None else min(m.dt for m in dmps)
    for i in range(n):
        if dt > T[i]:
            raise DataError(
                f"{task.where(i)}dt ({dt:g} s) is longer than the duration ({T[i]:g} s)"
            )
    starts = [steps[0].wait]
    for i in range(n - 1):
        starts.append(starts[-1] + span[i] - blend)
    total = starts[-1] + span[-1]
    N = max(2, int(round(total / dt)) + 1)
    h = total / (N - 1)
    idx = [int(round(s / h)) for s in starts]
    nb = int(round(blend / h))
    ends = [idx[i + 1] + nb for i in range(n - 1)] + [N - 1]
    for i in range(n):
        fade_in = nb if i > 0 else 0
        if ends[i] - idx[i] < 1 or (i + 1 < n and idx[i] + fade_in > idx[i + 1]):
            raise DataError(
                f"{task.where(i)}the step is too short for the time step ({h:g} s) and the blend"
            )
    t = np.arange(N) * h
    X = np.empty((N, d))
    V = np.empty((N, d))
    A = np.empty((N, d))

    start = dmps[0].x0.copy()
    if task.start is not None:
        given = np.array(task.start.values, dtype=float)
        start = np.where(np.isnan(given), start, given)
    X[: idx[0]] = start
    V[: idx[0]] = 0.0
    A[: idx[0]] = 0.0

    results: list[StepResult] = []
    bounds: list[Boundary] = []
    prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    x0, v0 = start, np.zeros(d)
    for i, (s, dmp) in enumerate(zip(steps, dmps, strict=True)):
        if prev is not None:
            j = idx[i] - idx[i - 1]
            x0, v0 = prev[0][j].copy(), prev[1][j].copy()
        goal = _goal(s, dmp, x0)
        m = ends[i] - idx[i] + 1
        Xk, Vk, Ak = _roll(dmp, x0, goal, v0, T[i], np.arange(m) * h, terms[i])
        lo = idx[i]
        if prev is None:
            X[lo : lo + m], V[lo : lo + m], A[lo : lo + m] = Xk, Vk, Ak
        else:
            j0 = idx[i] - idx[i - 1]
            Xp, Vp, Ap = (a[j0 : j0 + nb + 1] for a in prev)
            if nb == 0:
                X[lo : lo + m], V[lo : lo + m], A[lo : lo + m] = Xk, Vk, Ak
                jumps = (Xk[0] - Xp[0], Vk[0] - Vp[0], Ak[0] - Ap[0])
                jp, jv, ja = (float(np.abs(q).max()) for q in jumps)
            else:
                B = nb * h
                w, dw, ddw = smoothstep(np.arange(nb + 1) / nb)
                w, dw, ddw = w[:, None], (dw / B)[:, None], (ddw / (B * B))[:, None]
                Xn, Vn, An = Xk[: nb + 1], Vk[: nb + 1], Ak[: nb + 1]
                dx, dv = Xn - Xp, Vn - Vp
                Xc = (1.0 - w) * Xp + w * Xn
                Vc = (1.0 - w) * Vp + w * Vn + dw * dx
                Ac = (1.0 - w) * Ap + w * An + 2.0 * dw * dv + ddw * dx
                X[lo : lo + nb + 1], V[lo : lo + nb + 1], A[lo : lo + nb + 1] = Xc, Vc, Ac
                X[lo + nb + 1 : lo + m] = Xk[nb + 1 :]
                V[lo + nb + 1 : lo + m] = Vk[nb + 1 :]
                A[lo + nb + 1 : lo + m] = Ak[nb + 1 :]
                # one-sided states at both edges of the window
                left = (Xc[0] - Xp[0], Vc[0] - Vp[0], Ac[0] - Ap[0])
                right = (Xc[-1] - Xn[-1], Vc[-1] - Vn[-1], Ac[-1] - An[-1])
                jp, jv, ja = (
                    float(max(np.abs(a).max(), np.abs(b).max()))
                    for a, b in zip(left, right, strict=True)
                )
            bounds.append(Boundary(i, float(t[lo]), float(nb * h), jp, jv, ja))
        hand = (idx[i + 1] if i + 1 < n else N - 1) - lo
        results.append(
            StepResult(
                index=i,
                primitive=s.primitive,
                t_start=float(t[lo]),
                t_move_end=float(t[lo] + T[i]),
                t_end=float(t[lo + hand]),
                duration=T[i],
                start=x0,
                goal=goal,
                final_error=float(np.abs(Xk[hand] - goal).max()),
            )
        )
        prev = (Xk, Vk, Ak)
    traj = Trajectory(t, X, V, A, names)
    results = [
        replace(r, min_clearance=step_clearance(s, r, traj)) if s.obstacles else r
        for s, r in zip(steps, results, strict=True)
    ]
    return Composition(traj, tuple(results), tuple(bounds), float(nb * h), float(h))


def _goal(step: Step, dmp: DMP, x0: np.ndarray) -> np.ndarray:
    mode = step.goal.mode
    if mode == "learned":
        return dmp.goal.copy()
    values = np.array(step.goal.values, dtype=float)
    if mode == "absolute":
        return np.where(np.isnan(values), dmp.goal, values)
    return x0 + np.nan_to_num(values, nan=0.0)


def _roll(dmp: DMP, x0, goal, v0, duration: float, t: np.ndarray, terms: Sequence[Any]):
    """x, v, a (n, d) of ``dmp`` on the uniform grid ``t`` (from 0), time constant ``duration``."""
    if not terms:
        from dmpctl.core.discrete.rollout import responses

        st = responses(dmp, duration, t).combine(x0, goal, v0)
        return st[0], st[1], st[2]
    from dmpctl.core.coupling.stepper import DMPStepper

    st = DMPStepper(dmp, x0=x0, goal=goal, v0=v0, duration=duration, couplings=terms)
    n = t.shape[0]
    X, V, A = (np.empty((n, dmp.n_dims)) for _ in range(3))
    X[0], V[0], A[0] = st.x[0], st.xd[0], st.acceleration()[0]
    h = float(t[1] - t[0])
    for k in range(1, n):
        st.step(h)
        X[k], V[k], A[k] = st.x[0], st.xd[0], st.acceleration()[0]
    return X, V, A


def obstacle_couplings(step: Step, names: Sequence[str], where: str, dmp) -> Sequence[Any]:
    """The coupling terms that steer a step around its obstacles.

    The Park field's lambda is relative to the primitive's movement size, as on
    the command line (:func:`dmpctl.core.coupling.obstacles.relative_lambda`).
    """
    from dmpctl.core.coupling.obstacles import Obstacles, avoidance, relative_lambda

    o = np.array(step.obstacles, dtype=float)
    lam = relative_lambda(dmp) if step.avoidance == "park" else None
    try:
        return [avoidance(Obstacles(o[:, :-1], o[:, -1]), step.avoidance, lam=lam)]
    except (DataError, UsageError) as e:
        raise type(e)(f"{where}{e}") from None


def step_clearance(step: Step, result: StepResult, traj: Trajectory) -> float | None:
    """Smallest distance to an obstacle's surface while ``step`` runs (None without any)."""
    if not step.obstacles:
        return None
    o = np.array(step.obstacles, dtype=float)
    sel = (traj.t >= result.t_start - 1e-12) & (traj.t <= result.t_end + 1e-12)
    x = traj.x[sel]
    d = np.sqrt(((x[:, None, :] - o[None, :, :-1]) ** 2).sum(axis=2)) - o[None, :, -1]
    return float(d.min())
