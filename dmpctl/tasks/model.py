"""Tasks: an ordered list of steps, each one primitive rolled out to a goal.

A :class:`Task` is what a task file (:mod:`dmpctl.tasks.taskfile`) says, with
primitives referred to by name; :func:`dmpctl.tasks.sequence.compose` rolls it
out against the primitives of a library. The same task is stored in the library
as a :class:`~dmpctl.storage.Record` of kind ``"task"`` (:func:`task_to_record`,
:func:`task_from_record`; the layout is in ``docs/compose.md``).

Goals (and obstacles, and a kind option that is a point, such as a rhythmic
anchor) are given in the primitives' ``point_names`` (a pose: x, y, z); the
task's start in their ``names``, the columns of the trajectory (a pose: x, y,
z, qw, qx, qy, qz). For the discrete and rhythmic kinds the two coincide.

This module needs numpy only for the record conversion.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from dmpctl.errors import DataError

#: How a step's goal is given.
GOAL_MODES = ("learned", "absolute", "relative")
#: Version of the task record layout (``data["version"]``). A task without kind
#: options whose goals are over its ``names`` is written as version 1, which
#: dmpctl before kind options reads: its bytes do not change.
TASK_RECORD_VERSION = 2


@dataclass(frozen=True)
class GoalSpec:
    """A goal (or a start) as the task gives it.

    Parameters
    ----------
    mode : {"learned", "absolute", "relative"}
        ``learned``: the primitive's learned goal; ``absolute``: the values given;
        ``relative``: offsets added to the position where the step starts.
    values : tuple of float
        One value per dimension, in dimension order. NaN means "not given": the
        learned value (absolute) or no offset (relative).
    named : tuple of (str, float)
        Values for some dimensions by name (instead of ``values``).
    """

    mode: str = "learned"
    values: tuple[float, ...] = ()
    named: tuple[tuple[str, float], ...] = ()

    def vector(self, names: Sequence[str], what: str = "goal"):
        """Per-dimension values ``(n_dims,)``, NaN where not given.

        Raises
        ------
        DataError
            A list of the wrong length, or an unknown dimension name.
        """
        import numpy as np

        n = len(names)
        out = np.full(n, np.nan)
        if self.mode == "learned":
            return out
        if self.values:
            if len(self.values) != n:
                raise DataError(
                    f"{what} has {len(self.values)} values, but the dimensions are "
                    f"{n} ({', '.join(names)})"
                )
            out[:] = self.values
        for key, value in self.named:
            if key not in names:
                raise DataError(
                    f"{what}: unknown dimension {key!r} (dimensions: {', '.join(names)})"
                )
            out[list(names).index(key)] = value
        return out

    def resolved(self, names: Sequence[str], what: str = "goal") -> GoalSpec:
        """The same goal as one value (or NaN) per dimension of ``names``."""
        if self.mode == "learned":
            return GoalSpec("learned")
        return GoalSpec(self.mode, tuple(float(v) for v in self.vector(names, what)))

    def to_json(self, names: Sequence[str] | None = None) -> dict[str, Any]:
        """``{"mode": ..., "values": {dim: value}}`` (given values only) for summaries."""
        out: dict[str, Any] = {"mode": self.mode}
        if self.mode == "learned":
            return out
        if self.values and names is not None and len(names) == len(self.values):
            out["values"] = {
                n: v for n, v in zip(names, self.values, strict=True) if not math.isnan(v)
            }
        elif self.values:
            out["values"] = [None if math.isnan(v) else v for v in self.values]
        else:
            out["values"] = dict(self.named)
        return out


@dataclass(frozen=True)
class Step:
    """One step of a task: a primitive, its goal, its duration and what follows.

    Parameters
    ----------
    primitive : str
        Name of the primitive in the library ("" until ``pick`` is resolved).
    goal : GoalSpec
        Where the step goes (default: the learned goal).
    duration : float, optional
        Duration of the movement in seconds.
    tau : float, optional
        Temporal scaling of the learned duration (2 = twice as slow); at most one
        of ``duration`` and ``tau``; neither means the learned duration.
    hold : float
        Seconds after the movement during which the step's DMP keeps running
        (it rests at its goal) before the next step takes over.
    wait : float
        Seconds before the movement: for the first step, a rest at the start
        position; for a later step, added to the previous step's hold.
    obstacles : tuple of tuple of float
        Spherical obstacles to avoid during this step: the center (one value per
        point dimension) then the radius, ``(x, y, z, r)`` in 3-D.
    avoidance : {"park", "steering"}
        The obstacle-avoidance coupling (:func:`dmpctl.core.coupling.obstacles.avoidance`):
        Park et al.'s dynamic potential field or Hoffmann et al.'s steering angle.
    options : tuple of (str, value)
        Kind-specific rollout parameters of the step's primitive
        (:func:`dmpctl.kinds.rollout_options`: ``cycles``, ``anchor``, ``goal_quat``,
        ...), in the order given. A value is a float (type ``float``, or ``floats``
        given as one number), a tuple of floats (``floats``, ``quaternion``) or,
        for a point (``vector``), a :class:`GoalSpec` of mode ``absolute``.
    pick : str, optional
        A tag instead of a primitive: the library's primitive with this tag that
        fits the step's goal best (:func:`dmpctl.tasks.pick.resolve_picks`, when
        the task is composed).
    """

    primitive: str
    goal: GoalSpec = field(default_factory=GoalSpec)
    duration: float | None = None
    tau: float | None = None
    hold: float = 0.0
    wait: float = 0.0
    obstacles: tuple[tuple[float, ...], ...] = ()
    avoidance: str = "park"
    options: tuple[tuple[str, Any], ...] = ()
    pick: str | None = None

    @property
    def goal_key(self) -> str:
        """The task file's key for this step's goal (for messages)."""
        return "relative" if self.goal.mode == "relative" else "goal"

    def resolved(self, point_names: Sequence[str], where: str) -> Step:
        """The step with its goal and point options given per dimension of ``point_names``."""
        options = tuple(
            (k, v.resolved(point_names, where + k) if isinstance(v, GoalSpec) else v)
            for k, v in self.options
        )
        return replace(
            self, goal=self.goal.resolved(point_names, where + self.goal_key), options=options
        )


@dataclass(frozen=True)
class Task:
    """An ordered sequence of steps.

    Parameters
    ----------
    steps : tuple of Step
        At least one.
    name : str, optional
        A label (the task file's ``[task] name``; a stored task is named by its entry).
    blend : float
        Seconds over which a hand-over's acceleration and jerk jumps are spread (0: none).
    dt : float, optional
        Output time step; default the smallest learned dt of the steps' primitives.
    start : GoalSpec, optional
        Where the task starts (mode ``absolute``), over the first primitive's
        ``names`` (a pose: x, y, z, qw, qx, qy, qz); what it does not give is the
        first step's own start (the first sample of its rollout from its learned
        start). A task starts at rest.
    source : str
        Where the task came from (a file path, ``task 'NAME'``); errors name it.
    """

    steps: tuple[Step, ...]
    name: str | None = None
    blend: float = 0.0
    dt: float | None = None
    start: GoalSpec | None = None
    source: str = ""

    @property
    def primitives(self) -> tuple[str, ...]:
        """The primitive of every step, in order (names repeat if steps reuse one)."""
        return tuple(s.primitive for s in self.steps)

    def where(self, step: int | None = None) -> str:
        """``"<source>: step 2: "`` (1-based) for messages."""
        out = f"{self.source}: " if self.source else ""
        if step is not None:
            out += f"step {step + 1}: "
        return out

    def resolved(self, names: Sequence[str], point_names: Sequence[str] | None = None) -> Task:
        """The task with the start given per dimension of ``names``, and every goal
        and point option per dimension of ``point_names`` (default: ``names``)."""
        points = names if point_names is None else point_names
        steps = tuple(s.resolved(points, self.where(i)) for i, s in enumerate(self.steps))
        start = None
        if self.start is not None:
            start = self.start.resolved(names, self.where() + "[task] start")
        return replace(self, steps=steps, start=start)


# -- the library record ------------------------------------------------------------


def task_to_record(
    task: Task,
    names: Sequence[str],
    *,
    meta: Mapping[str, Any],
    point_names: Sequence[str] | None = None,
):
    """The library record of ``task`` whose steps all have dimensions ``names``
    (goals in ``point_names``, default ``names``).

    ``data`` holds only plain values (any HDF5 tool reads them): ``version``;
    ``primitives`` (tuple of str, the primitive of each step, which ``dmpctl rm``
    and ``mv`` check); ``names``; per step ``goal_mode`` (tuple of str), ``goal``
    (n_steps, n_points; NaN = not given), ``duration``, ``tau``, ``hold``, ``wait``
    (n_steps,; NaN = not given); ``start`` (n_dims,; NaN = learned); ``blend``,
    ``dt`` (NaN = default); ``obstacles`` (n_obstacles, n_points + 1: center,
    radius) with ``obstacle_step`` (int64, the 0-based step of each) and
    ``avoidance`` (tuple of str, per step). Only when needed (version 2):
    ``point_names`` (tuple of str, when they differ from ``names``) and
    ``options`` (tuple of str, per step a JSON object of its kind options, a
    point's missing values as null).
    """
    import numpy as np

    from dmpctl.storage import Record

    points = tuple(names if point_names is None else point_names)
    task = task.resolved(names, points)
    n, d, p = len(task.steps), len(names), len(points)
    nan = float("nan")
    goal = np.full((n, p), np.nan)
    for i, s in enumerate(task.steps):
        if s.goal.mode != "learned":
            goal[i] = s.goal.values
    start = np.full(d, np.nan) if task.start is None else np.array(task.start.values, dtype=float)
    obstacles = [(i, o) for i, s in enumerate(task.steps) for o in s.obstacles]
    extra: dict[str, Any] = {}
    if points != tuple(names):
        extra["point_names"] = points
    if any(s.options for s in task.steps):
        extra["options"] = tuple(_options_to_json(s.options) for s in task.steps)
    data = {
        "version": 2 if extra else 1,
        "primitives": task.primitives,
        "names": tuple(names),
        "goal_mode": tuple(s.goal.mode for s in task.steps),
        "goal": goal,
        "duration": np.array([nan if s.duration is None else s.duration for s in task.steps]),
        "tau": np.array([nan if s.tau is None else s.tau for s in task.steps]),
        "hold": np.array([s.hold for s in task.steps], dtype=float),
        "wait": np.array([s.wait for s in task.steps], dtype=float),
        "start": start,
        "blend": float(task.blend),
        "dt": nan if task.dt is None else float(task.dt),
        "obstacles": np.array([o for _, o in obstacles], dtype=float).reshape(-1, p + 1),
        "obstacle_step": np.array([i for i, _ in obstacles], dtype=np.int64),
        "avoidance": tuple(s.avoidance for s in task.steps),
        **extra,
    }
    return Record(kind="task", data=data, meta=dict(meta))


def record_point_names(record) -> tuple[str, ...]:
    """The point names a task record's goals are given in (its ``names`` unless stored)."""
    return tuple(record.data.get("point_names", record.data.get("names", ())))


def task_from_record(record, name: str, where: str = "") -> tuple[Task, tuple[str, ...]]:
    """``(task, dimension names)`` from a task record; DataError if it is malformed."""
    import numpy as np

    pre = where or f"task {name!r}"

    def bad(why: str) -> DataError:
        return DataError(f"{pre}: malformed task record ({why})")

    if record.kind != "task":
        raise bad(f"kind {record.kind!r}")
    data = record.data
    version = data.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version > TASK_RECORD_VERSION:
        raise bad(
            f"record version {version!r} is not supported (this dmpctl reads 1 to "
            f"{TASK_RECORD_VERSION})"
        )
    prims, names, modes = data.get("primitives"), data.get("names"), data.get("goal_mode")
    if not isinstance(prims, tuple) or not prims:
        raise bad("no steps")
    if not isinstance(names, tuple) or not isinstance(modes, tuple):
        raise bad("names or goal_mode missing")
    points = data.get("point_names", names)
    if not isinstance(points, tuple) or not all(isinstance(x, str) for x in points):
        raise bad("point_names")
    n, d, p = len(prims), len(names), len(points)
    if len(modes) != n or any(m not in GOAL_MODES for m in modes):
        raise bad("goal_mode")

    a = _record_arrays(data, n, d, p, bad)
    goal, per_step, start, obst, obst_step = (
        a[k] for k in ("goal", "per_step", "start", "obstacles", "obstacle_step")
    )
    _check_per_step(per_step, pre, bad)
    avoid = data.get("avoidance", ("park",) * n)
    if not isinstance(avoid, tuple) or len(avoid) != n:
        raise bad("avoidance")
    options = data.get("options", ("{}",) * n)
    if not isinstance(options, tuple) or len(options) != n:
        raise bad("options")
    blend, dt = data.get("blend"), data.get("dt")
    if not isinstance(blend, float) or not isinstance(dt, float):
        raise bad("blend and dt must be floats")

    steps = []
    for i in range(n):
        mode = modes[i]
        g = GoalSpec("learned") if mode == "learned" else GoalSpec(mode, tuple(goal[i].tolist()))
        steps.append(
            Step(
                primitive=prims[i],
                goal=g,
                duration=_given(per_step["duration"][i]),
                tau=_given(per_step["tau"][i]),
                hold=float(per_step["hold"][i]),
                wait=float(per_step["wait"][i]),
                obstacles=tuple(
                    tuple(float(v) for v in obst[j]) for j in np.flatnonzero(obst_step == i)
                ),
                avoidance=avoid[i],
                options=_options_from_json(options[i], bad),
            )
        )
    start_spec = None
    if not np.isnan(start).all():
        start_spec = GoalSpec("absolute", tuple(start.tolist()))
    task = Task(
        steps=tuple(steps),
        name=name,
        blend=float(blend),
        dt=_given(dt),
        start=start_spec,
        source=f"task {name!r}",
    )
    return task, names


def _record_arrays(data: Mapping[str, Any], n: int, d: int, p: int, bad) -> dict[str, Any]:
    """The arrays of a task record of n steps, d dimensions and p point dimensions, checked."""
    import numpy as np

    def array(key: str, shape: tuple[int, ...], dtype=np.float64):
        a = data.get(key)
        if not isinstance(a, np.ndarray) or a.dtype != dtype or a.shape != shape:
            raise bad(f"{key} must be a {np.dtype(dtype).name} array of shape {shape}")
        return a

    out: dict[str, Any] = {
        "goal": array("goal", (n, p)),
        "per_step": {k: array(k, (n,)) for k in ("duration", "tau", "hold", "wait")},
        "start": array("start", (d,)),
    }
    obst = data.get("obstacles")
    if not isinstance(obst, np.ndarray) or obst.ndim != 2 or obst.shape[1:] != (p + 1,):
        raise bad(f"obstacles must be an (n, {p + 1}) array")
    obst_step = array("obstacle_step", (obst.shape[0],), np.int64)
    if obst_step.size and (obst_step.min() < 0 or obst_step.max() >= n):
        raise bad("obstacle_step out of range")
    return {**out, "obstacles": obst, "obstacle_step": obst_step}


def _check_per_step(per_step: Mapping[str, Any], pre: str, bad) -> None:
    """Stored timings as a task file allows them: ``hold`` and ``wait`` >= 0, ``duration``
    and ``tau`` > 0 or NaN (not given), all finite; seconds within the cap."""
    from dmpctl.core.caps import check_seconds

    for key in ("duration", "tau", "hold", "wait"):
        optional = key in ("duration", "tau")
        for i, x in enumerate(per_step[key].tolist()):
            if optional and math.isnan(x):
                continue
            if not math.isfinite(x) or x < 0 or (optional and x == 0):
                raise bad(f"{key} of step {i + 1} is {x!r}")
            if key != "tau":
                check_seconds(x, f"{pre}: step {i + 1}: {key}")


def _given(x: float) -> float | None:
    """A stored number that NaN marks as not given."""
    return None if math.isnan(x) else float(x)


def _options_to_json(options: tuple[tuple[str, Any], ...]) -> str:
    """A step's (resolved) kind options as one JSON object: numbers, lists, null for NaN."""

    def plain(v: Any) -> Any:
        if isinstance(v, GoalSpec):
            v = v.values
        if isinstance(v, tuple):
            return [None if math.isnan(x) else x for x in v]
        return v

    return json.dumps({k: plain(v) for k, v in options}, allow_nan=False)


def _options_from_json(text: Any, bad) -> tuple[tuple[str, Any], ...]:
    """The kind options written by :func:`_options_to_json`, typed by the kinds' options."""
    from dmpctl.kinds import rollout_options

    types = {o.name: o.type for _, o in rollout_options()}
    try:
        raw = json.loads(text) if isinstance(text, str) else None
    except (ValueError, RecursionError):  # RecursionError: nested too deep
        raw = None
    if not isinstance(raw, dict):
        raise bad("options must be JSON objects")
    out = []
    for key, v in raw.items():
        value = _option_from_json(types.get(key), v)
        if value is None:
            raise bad(f"option {key!r}")
        out.append((key, value))
    return tuple(out)


def _option_from_json(kind: str | None, v: Any) -> Any:
    """One option's value of type ``kind`` from its JSON, or None if it is not one."""
    if kind == "choice":
        return v if isinstance(v, str) else None
    numbers = v if isinstance(v, list) else [v]
    if kind is None or not numbers or (kind == "float" and isinstance(v, list)):
        return None
    for x in numbers:
        if x is None and kind == "vector":
            continue
        if isinstance(x, bool) or not isinstance(x, int | float):
            return None
    values = tuple(math.nan if x is None else float(x) for x in numbers)
    if kind == "vector":
        return GoalSpec("absolute", values)
    return values if isinstance(v, list) else values[0]


def task_index(task: Task, names: Sequence[str], duration: float, meta: Mapping) -> dict:
    """The listing fields of a stored task (kept well under the 4096-byte index limit)."""
    unique = list(dict.fromkeys(task.primitives))
    shown, size = [], 0
    for p in unique:
        size += len(p) + 4
        if size > 2000:
            break
        shown.append(p)
    out: dict[str, Any] = {
        "n_steps": len(task.steps),
        "n_dims": len(names),
        "duration": float(duration),
        "blend": float(task.blend),
        "primitives": shown,
        "n_primitives": len(unique),
        "tags": [t for t in meta.get("tags", []) if isinstance(t, str)],
    }
    if isinstance(meta.get("created"), str):
        out["created"] = meta["created"]
    fit = meta.get("fit")
    if isinstance(fit, Mapping) and isinstance(fit.get("rmse"), float):
        out["rmse"] = fit["rmse"]
    return out
