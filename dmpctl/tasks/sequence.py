"""Rolling a task out: steps in sequence, handed over state to state, optionally blended.

Every step is rolled out through the primitive interface
(:mod:`dmpctl.core.primitive`), whatever its kind: ``prim.rollout(RolloutRequest(
state=<hand-over>, goal=..., duration=... or time_scale=tau, grid=<the step's samples>,
options=<its kind options>, couplings=<obstacle terms>))``, and the next step starts
from ``prim.handover(traj, k)``.

Timing. Step k's movement lasts ``T_k = prim.movement_duration(request)``: its
``duration``, or ``tau`` times the kind's own timing (a discrete or pose step:
the learned duration; a rhythmic one: its ``cycles`` times its period). Then its
primitive keeps running for ``hold_k`` seconds (plus the next step's ``wait``): a
discrete one rests at its goal, a rhythmic one goes on oscillating. The next
step's rollout starts ``blend`` seconds before that span ends, from the state of
the previous step's rollout at that instant. The task starts at rest at its
start (the first step's own start, or ``[task] start``), after the first step's
``wait``. Total time: ``wait_1 + sum(T_k + hold_k + wait_k+1) - (n - 1) blend``.

The output lies on one uniform grid of step ``dt`` exactly (default: the
smallest learned dt of the primitives), ``t_k = k dt``; the task ends at the
sample nearest its total time (within half a step); every hand-over is on a
grid sample (holds and the blend are rounded to the grid, the movements' time
constants are not).

Hand-over, per kind (the kinds implement it; nothing here asks which kind a step is):

* discrete: the new rollout starts exactly at the old position and velocity;
* rhythmic: it starts exactly at the old state; without ``anchor`` (or a goal) its
  anchor is shifted so that its cycle begins there, and it converges onto the cycle;
  the next step starts where it is when it hands over;
* pose: position and velocity as above; the orientation and its rate hand over as
  the quaternion columns q, dq/dt (the new rollout meets them to rounding, about
  1e-15). q and -q are one orientation: a step whose quaternion starts on the other
  sign has its quaternion columns negated.

Without blending, sample ``t_k`` belongs to the new step: position and velocity
are continuous, the acceleration jumps by the difference of the two systems'
accelerations. With ``blend = B > 0`` those jumps (and the jerk's) are spread
over ``[t_k, t_k + B]`` (:mod:`dmpctl.tasks.blend`: position, velocity,
acceleration and jerk continuous; a pose's quaternion renormalized). The jumps reported
per boundary are measured between the one-sided states at the hand-over (and,
with blending, at both edges of the window).

Consecutive steps must share their dimension names (and point coordinates):
:func:`check_steps` refuses a task whose steps cannot meet, before any rollout.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from dmpctl.core.caps import check_samples
from dmpctl.core.primitive import Primitive, Rollout, RolloutRequest, State
from dmpctl.core.trajectory import Trajectory
from dmpctl.errors import DataError, UsageError
from dmpctl.tasks.blend import jerk, jumps, smoothed
from dmpctl.tasks.model import GoalSpec, Step, Task
from dmpctl.tasks.result import Boundary, Composition, StepResult

__all__ = ["Composition", "check_dimensions", "check_steps", "compose", "step_clearance"]

#: Builds the coupling terms of a step with obstacles: (step, point names, where) -> terms.
CouplingFactory = Callable[[Step, Sequence[str], str], Sequence[Any]]


def check_dimensions(task: Task, prims: Mapping[str, Primitive]) -> tuple[str, ...]:
    """The steps' common dimension names; DataError at the first step that differs."""
    first = prims[task.steps[0].primitive]
    for i in range(1, len(task.steps)):
        prev, cur = task.steps[i - 1].primitive, task.steps[i].primitive
        for what in ("names", "point_names"):
            a, b = getattr(prims[prev], what), getattr(prims[cur], what)
            if a != b:
                dims = "dimensions" if what == "names" else "point coordinates"
                raise DataError(
                    f"{task.where(i)}primitive {cur!r} has {dims} {', '.join(b)}, but step "
                    f"{i} ({prev!r}) has {', '.join(a)}: consecutive steps must share "
                    "dimension names"
                )
    return tuple(first.names)


def check_steps(task: Task, prims: Mapping[str, Primitive]) -> tuple[str, ...]:
    """The steps' common dimension names, once every step is known to fit its primitive.

    Raises
    ------
    DataError
        A primitive not in ``prims``, steps that cannot meet
        (:func:`check_dimensions`), or a kind option that a step's primitive does not
        take (``t.toml: step 2: cycles does not apply to primitive 'o_1' (discrete;
        its kind options: none)``).
    """
    if not task.steps:
        raise DataError(f"{task.where()}the task has no steps")
    missing = [p for p in task.primitives if p not in prims]
    if missing:
        raise DataError(f"{task.where()}no primitive {missing[0]!r} given")
    names = check_dimensions(task, prims)
    for i, step in enumerate(task.steps):
        prim = prims[step.primitive]
        own = [o.name for o in prim.rollout_options]
        for key, _ in step.options:
            if key not in own:
                raise DataError(
                    f"{task.where(i)}{key} does not apply to primitive {step.primitive!r} "
                    f"({prim.kind}; its kind options: {', '.join(own) or 'none'})"
                )
    return names


@dataclass(frozen=True)
class _Plan:
    """A step ready to roll out: its primitive, its request without the state, goal and
    grid, and its movement's duration in seconds."""

    prim: Primitive
    request: RolloutRequest
    duration: float


@dataclass(frozen=True)
class _Layout:
    """The task's grid (``n`` samples of step ``h``) and each step's first and last sample
    (the last is inside the next step's blend window of ``nb`` samples)."""

    h: float
    n: int
    first: tuple[int, ...]
    last: tuple[int, ...]
    nb: int

    def refined(self, m: int) -> _Layout:
        """The same layout on a grid ``m`` times finer (the same hand-over instants)."""
        if m == 1:
            return self
        return _Layout(
            self.h / m,
            (self.n - 1) * m + 1,
            tuple(k * m for k in self.first),
            tuple(k * m for k in self.last),
            self.nb * m,
        )


def compose(
    task: Task,
    prims: Mapping[str, Primitive],
    *,
    couplings: CouplingFactory | None = None,
    every: tuple = (),
    oversampling: int = 1,
) -> Composition:
    """Roll ``task`` out with the primitives ``prims`` (name -> primitive) into one trajectory.

    Parameters
    ----------
    task : Task
        Its steps' primitives must all be in ``prims`` and share dimension names.
    prims : mapping of str to Primitive
    couplings : callable, optional
        ``couplings(step, point_names, where) -> terms`` for steps with obstacles (the
        terms are added to the transformation system, :mod:`dmpctl.core.coupling`).
        Default: :func:`obstacle_couplings`.
    every : tuple
        Coupling terms added to every step (a robot's link avoidance,
        :class:`dmpctl.core.coupling.links.LinkAvoidance`).
    oversampling : int
        Sample the task on a grid this many times finer than ``dt`` (the same layout:
        hand-overs, holds and blends at the same instants). The composition's peaks
        (:meth:`Composition.continuous_peaks`) compose it again so.

    Returns
    -------
    Composition

    Raises
    ------
    DataError
        Steps that cannot meet, goals of the wrong length, options a step's kind does
        not take or refuses, a blend or dt that does not fit the steps.
    """
    names = check_steps(task, prims)
    points = tuple(prims[task.steps[0].primitive].point_names)
    task = task.resolved(names, points)
    plans = [_plan(task, i, prims, couplings, every) for i in range(len(task.steps))]
    dt = task.dt if task.dt is not None else min(p.prim.dt for p in plans)
    lay = _layout(task, [p.duration for p in plans], dt).refined(oversampling)
    cols = [names.index(p) for p in points]
    out = np.empty((3, lay.n, len(names)))
    quat = None  # the orientation's columns, if a pose
    results: list[StepResult] = []
    bounds: list[Boundary] = []
    prev: tuple[Primitive, Trajectory, np.ndarray] | None = None  # as written
    for i, (step, plan) in enumerate(zip(task.steps, plans, strict=True)):
        lo = lay.first[i]
        if prev is None:
            state = _start(task, plan, lay.h)
        else:
            state = prev[0].handover(prev[1], lo - lay.first[i - 1])
        goal = _goal(step, plan.prim, state.x[cols])
        grid = np.arange(lay.last[i] - lo + 1) * lay.h
        with _located(task.where(i)):
            r = plan.prim.rollout(replace(plan.request, state=state, goal=goal, grid=grid))
        quat = r.orientation_columns
        seg = np.stack([r.traj.x, r.traj.v, r.traj.a])
        flip = prev is not None and quat is not None and np.dot(seg[0, 0, quat], state.x[quat]) < 0
        if flip:
            seg[:, :, quat] *= -1.0  # the same orientations, on the hand-over's sign
        if prev is None:
            out[:, :lo] = 0.0
            out[0, :lo] = seg[0, 0]  # at rest where the first step starts
            out[:, lo : lo + seg.shape[1]] = seg
        else:
            j0 = lo - lay.first[i - 1]
            old = prev[2][:, j0 : j0 + lay.nb + 1]
            start_jerk = None
            if lay.nb:
                start_jerk = _start_jerk(plan, replace(plan.request, state=state, goal=goal), lay)
                if flip:
                    start_jerk[quat] *= -1.0
            bounds.append(_hand_over(out, lo, old, seg, lay, quat, i, start_jerk))
        hand = (lay.first[i + 1] if i + 1 < len(plans) else lay.n - 1) - lo
        results.append(_result(step, i, plan, r, lo, hand, lay.h))
        prev = (plan.prim, Trajectory(grid, seg[0], seg[1], seg[2], names), seg)
    traj = Trajectory(np.arange(lay.n) * lay.h, out[0], out[1], out[2], names)
    results = [
        replace(r, min_clearance=step_clearance(s, r, traj, cols)) if s.obstacles else r
        for s, r in zip(task.steps, results, strict=True)
    ]
    nb_time = float(lay.nb * lay.h)

    def refined(m: int) -> Composition:
        return compose(task, prims, couplings=couplings, every=every, oversampling=oversampling * m)

    return Composition(
        traj,
        tuple(results),
        tuple(bounds),
        nb_time,
        float(lay.h),
        points,
        lay.first,
        refined,
        coupled=any(p.request.couplings for p in plans),
        orientation_at=None if quat is None else quat.start,
    )


@contextmanager
def _located(where: str) -> Iterator[None]:
    """A kind's refusal of a step's request, as a DataError naming the task and step."""
    try:
        yield
    except (DataError, UsageError) as e:
        raise DataError(f"{where}{e}") from None


def _plan(task: Task, i: int, prims: Mapping[str, Primitive], couplings, every=()) -> _Plan:
    """Step ``i``'s request (timing, kind options, obstacle terms and ``every`` step's
    terms) and movement duration."""
    step, where = task.steps[i], task.where(i)
    prim = prims[step.primitive]
    terms: Sequence[Any] = ()
    if step.obstacles:
        points = prim.point_names
        for j, o in enumerate(step.obstacles):
            if len(o) != len(points) + 1:
                raise DataError(
                    f"{where}obstacles[{j}] has {len(o)} numbers, but primitive "
                    f"{step.primitive!r} has {len(points)} dimensions ({', '.join(points)}): "
                    f"give [{', '.join(points)}, r]"
                )
        if couplings is not None:
            terms = couplings(step, points, where)
        else:
            terms = obstacle_couplings(step, prim, where)
    request = RolloutRequest(
        duration=step.duration,
        time_scale=1.0 if step.tau is None else step.tau,
        options=_options(step, prim),
        couplings=tuple(terms) + tuple(every),
    )
    # an absolute goal is known before the hand-over (a parameterized primitive's timing
    # depends on it); the request's goal is set again when the step is rolled out
    goal = _goal(step, prim, None) if step.goal.mode == "absolute" else None
    with _located(where):
        duration = float(prim.movement_duration(replace(request, goal=goal)))
    return _Plan(prim, request, duration)


def _options(step: Step, prim: Primitive) -> dict[str, Any]:
    """The step's kind options as the kind takes them (a point's missing values: the
    primitive's learned goal, as on the command line)."""
    out: dict[str, Any] = {}
    for key, value in step.options:
        if isinstance(value, GoalSpec):
            given = np.array(value.values, dtype=float)
            value = np.where(np.isnan(given), prim.goal, given)
        elif isinstance(value, tuple):
            value = np.array(value, dtype=float)
        out[key] = value
    return out


def _layout(task: Task, T: Sequence[float], dt: float) -> _Layout:
    """Lay the steps (movement durations ``T``) out on one grid; DataError if they do not fit."""
    steps, n = task.steps, len(task.steps)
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
    for i in range(n):
        if dt > T[i]:
            raise DataError(
                f"{task.where(i)}dt ({dt:g} s) is longer than the duration ({T[i]:g} s)"
            )
    starts = [steps[0].wait]
    for i in range(n - 1):
        starts.append(starts[-1] + span[i] - blend)
    total = starts[-1] + span[-1]
    # The grid steps by dt exactly; the end is the nearest sample to the total.
    check_samples(total / dt + 1, f"{task.where()}a task of {total:g} s at dt {dt:g} s", DataError)
    N = max(2, int(round(total / dt)) + 1)
    h = float(dt)
    first = [int(round(s / h)) for s in starts]
    nb = int(round(blend / h))
    last = [first[i + 1] + nb for i in range(n - 1)] + [N - 1]
    for i in range(n):
        fade_in = nb if i > 0 else 0
        if last[i] - first[i] < 1 or (i + 1 < n and first[i] + fade_in > first[i + 1]):
            raise DataError(
                f"{task.where(i)}the step is too short for the time step ({h:g} s) and the blend"
            )
    return _Layout(h, N, tuple(first), tuple(last), nb)


def _start(task: Task, plan: _Plan, h: float) -> State:
    """Where the task starts, at rest: ``[task] start`` over the first primitive's names,
    the rest from the first step's own start (the first sample of its rollout from its
    learned start, to its goal if absolute, with its options)."""
    step = task.steps[0]
    goal = _goal(step, plan.prim, None) if step.goal.mode == "absolute" else None
    request = replace(plan.request, goal=goal, grid=np.array([0.0, h]), couplings=())
    with _located(task.where(0)):
        own = plan.prim.handover(plan.prim.rollout(request).traj, 0).x
    x = own
    if task.start is not None:
        given = np.array(task.start.values, dtype=float)
        x = np.where(np.isnan(given), own, given)
    return State(x, np.zeros_like(x))


def _goal(step: Step, prim: Primitive, x0: np.ndarray | None) -> np.ndarray | None:
    """The goal of the step's request (None: the learned one), over the point coordinates;
    a relative goal is offset from ``x0``, the point where the step starts."""
    mode = step.goal.mode
    if mode == "learned":
        return None
    values = np.array(step.goal.values, dtype=float)
    if mode == "absolute":
        return np.where(np.isnan(values), prim.goal, values)
    return x0 + np.nan_to_num(values, nan=0.0)


def _start_jerk(plan: _Plan, request: RolloutRequest, lay: _Layout) -> np.ndarray:
    """The jerk (n_dims,) of a step's rollout at its start, from a rollout of its first
    ``3 delta`` seconds (``delta`` a thousandth of the blend): the same on any grid."""
    delta = 1e-3 * lay.nb * lay.h
    a = plan.prim.rollout(replace(request, grid=np.arange(4) * delta)).traj.a
    return jerk(a, delta)


def _hand_over(
    out: np.ndarray,
    lo: int,
    old: np.ndarray,
    new: np.ndarray,
    lay: _Layout,
    quat: slice | None,
    i: int,
    start_jerk: np.ndarray | None = None,
) -> Boundary:
    """Write step ``i``'s states ``new`` from sample ``lo`` on, smoothed from ``old``
    (the previous step's states from ``lo``) over the blend window; the boundary and its
    jumps."""
    m, nb = new.shape[1], lay.nb
    if nb == 0:
        out[:, lo : lo + m] = new
        j = jumps((new[:, 0], old[:, 0]))
    else:
        mixed = smoothed(old, new[:, : nb + 1], lay.h, quat, start_jerk)
        out[:, lo : lo + nb + 1] = mixed
        out[:, lo + nb + 1 : lo + m] = new[:, nb + 1 :]
        j = jumps((mixed[:, 0], old[:, 0]), (mixed[:, -1], new[:, nb]))  # both edges
    t = float(lo * lay.h)
    return Boundary(i, t, float(nb * lay.h), j.position, j.velocity, j.acceleration)


def _result(step: Step, i: int, plan: _Plan, r: Rollout, lo: int, hand: int, h: float):
    """What step ``i`` did: its rollout ``r`` starts at sample ``lo`` of the task's grid
    (step ``h``) and hands over at its own sample ``hand``."""
    final = None
    if r.goal is not None:
        final = float(np.abs(r.path.x[hand] - r.goal).max())
    t0 = float(lo * h)
    return StepResult(
        index=i,
        primitive=step.primitive,
        t_start=t0,
        t_move_end=t0 + plan.duration,
        t_end=float((lo + hand) * h),
        duration=plan.duration,
        start=r.traj.x[0].copy(),
        goal=None if r.goal is None else np.array(r.goal, dtype=float),
        final_error=final,
        info=dict(r.info),
    )


def obstacle_couplings(step: Step, prim: Primitive, where: str) -> Sequence[Any]:
    """The coupling terms that steer a step's primitive around its obstacles.

    :class:`dmpctl.jobs.avoid.Avoidance`: the Park field's lambda is relative to the
    primitive's movement size, as on the command line.
    """
    from dmpctl.core.coupling.obstacles import Obstacles
    from dmpctl.jobs.avoid import Avoidance

    o = np.array(step.obstacles, dtype=float)
    with _located(where):
        return Avoidance(Obstacles(o[:, :-1], o[:, -1]), step.avoidance).terms(prim)


def step_clearance(
    step: Step, result: StepResult, traj: Trajectory, cols: Sequence[int] | None = None
) -> float | None:
    """Smallest distance to an obstacle's surface while ``step`` runs (None without any).

    ``cols`` are the point coordinates' columns of ``traj`` (default: all).
    """
    if not step.obstacles:
        return None
    o = np.array(step.obstacles, dtype=float)
    sel = (traj.t >= result.t_start - 1e-12) & (traj.t <= result.t_end + 1e-12)
    x = traj.x[sel] if cols is None else traj.x[sel][:, cols]
    d = np.sqrt(((x[:, None, :] - o[None, :, :-1]) ** 2).sum(axis=2)) - o[None, :, -1]
    return float(d.min())
