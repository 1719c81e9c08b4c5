"""Task files: TOML (read with the standard library's ``tomllib``) into a :class:`Task`.

The schema (``docs/compose.md``)::

    [task]                      # optional
    name = "pour_new_cup"       # a label
    blend = 0.1                 # seconds of blending at each hand-over (0)
    dt = 0.01                   # output step (default: the primitives' smallest dt)
    start = [0.0, -0.785, ...]  # or {panda_joint1 = 0.1}; default: the learned start
                                # (the first primitive's columns: a pose x, y, z, qw, qx, qy, qz)

    [[step]]
    primitive = "pour.1"        # required: a name, or the best fit to the goal of a tag:
    # primitive = { tag = "reach", pick = "nearest" }   (dmpctl.tasks.pick)
    goal = [0.3, 0.1, ...]      # absolute, every dimension in order, or
    # goal = {panda_joint1 = 0.3}   some dimensions (the others: the learned goal), or
    # relative = {panda_joint7 = 1.9}   offsets from where the step starts
    duration = 1.6              # seconds, or
    # tau = 1.5                 # a factor of the learned duration
    hold = 0.4                  # seconds at rest after the movement
    wait = 0.5                  # seconds at rest before it
    obstacles = [[0.4, 0.1, 0.3, 0.05]]   # spheres x, y, z, radius
    cycles = 4                  # and the kind options of the step's primitive:
    # amplitude = 1.5 (or a list), anchor = [...] (or a table), period = 1.0,
    # goal_quat = [w, x, y, z], ... (every name of dmpctl.kinds.rollout_options())

A kind option is read by its type (``float``: a number; ``floats``: a number or
a list; ``quaternion``: four numbers; ``vector``: a point like a goal, a list
or a table); whether the step's primitive takes it is checked when the task is
composed (:func:`dmpctl.tasks.sequence.check_steps`).

Every problem is a :class:`~dmpctl.errors.DataError` naming the file, the step
and the key; malformed TOML gives tomllib's message with its line and column.
Caps (:mod:`dmpctl.core.caps`): the nesting depth, checked before parsing, and
each step's wait, hold and duration in seconds.
"""

from __future__ import annotations

import difflib
import math
from typing import Any

from dmpctl.core.caps import check_nesting, check_seconds
from dmpctl.errors import DataError
from dmpctl.tasks.model import GoalSpec, Step, Task

TASK_KEYS = ("name", "blend", "dt", "start")
STEP_KEYS = (
    "primitive",
    "goal",
    "relative",
    "duration",
    "tau",
    "hold",
    "wait",
    "obstacles",
    "avoidance",
)
AVOIDANCE = ("park", "steering")
PICK_KEYS = ("tag", "pick")
TOP_KEYS = ("task", "step")


def read_task_file(path: str) -> Task:
    """Read and parse a task file (``-``: standard input).

    Raises
    ------
    DataError
        ``<path>: no such file``, ``<path>: invalid TOML: <message> (at line L,
        column C)``, or a schema problem (see :func:`parse_task`).
    """
    from dmpctl.io.common import read_text

    text, shown = read_text(path, "task file")
    return parse_task(text, shown)


def parse_task(text: str, source: str = "") -> Task:
    """Parse the TOML text of a task file; ``source`` names it in messages."""
    import tomllib

    pre = f"{source}: " if source else ""
    check_nesting(text, source or "task file", toml=True)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        message = " ".join(str(e).split())  # one line
        raise DataError(f"{pre}invalid TOML: {message}") from None
    except RecursionError:  # nesting the bracket count cannot see (dotted keys)
        raise DataError(f"{pre}invalid TOML: nested too deep") from None
    _unknown(doc, TOP_KEYS, f"{pre}unknown table or key")
    head = doc.get("task", {})
    if not isinstance(head, dict):
        raise DataError(f"{pre}'task' must be a table: write [task]")
    _unknown(head, TASK_KEYS, f"{pre}[task]: unknown key")
    name = head.get("name")
    if name is not None and not isinstance(name, str):
        raise DataError(f"{pre}[task] name must be a string, got {_show(name)}")
    blend = _number(head.get("blend", 0.0), f"{pre}[task] blend", allow_zero=True)
    dt = head.get("dt")
    dt = None if dt is None else _number(dt, f"{pre}[task] dt")
    start = None
    if "start" in head:
        start = _goal(head["start"], "absolute", f"{pre}[task] start")
    steps_raw = doc.get("step", [])
    if isinstance(steps_raw, dict):
        raise DataError(f"{pre}'step' must be an array of tables: write [[step]] for each step")
    if not isinstance(steps_raw, list) or not all(isinstance(s, dict) for s in steps_raw):
        raise DataError(f"{pre}'step' must be an array of tables: write [[step]] for each step")
    if not steps_raw:
        raise DataError(f"{pre}the task has no steps (add a [[step]] table for each step)")
    steps = tuple(_step(s, f"{pre}step {i + 1}: ") for i, s in enumerate(steps_raw))
    return Task(steps=steps, name=name, blend=blend, dt=dt, start=start, source=source)


def _primitive(prim: Any, pre: str) -> tuple[str, str | None]:
    """``(name, None)`` of a primitive's name, ``("", tag)`` of ``{tag = T, pick = "nearest"}``."""
    if prim is None:
        raise DataError(f"{pre}'primitive' is missing (the name of a primitive in the library)")
    if isinstance(prim, dict):
        _unknown(prim, PICK_KEYS, f"{pre}primitive: unknown key")
        tag, how = prim.get("tag"), prim.get("pick", "nearest")
        if not isinstance(tag, str) or not tag:
            raise DataError(f"{pre}primitive: tag must be a string, got {_show(tag)}")
        if how != "nearest":
            raise DataError(f"{pre}primitive: pick must be 'nearest', got {_show(how)}")
        return "", tag
    if not isinstance(prim, str):
        raise DataError(
            f'{pre}primitive must be a string or a table {{tag = ..., pick = "nearest"}}, '
            f"got {_show(prim)}"
        )
    from dmpctl.storage.names import check_name

    try:
        check_name(prim, DataError)
    except DataError as e:
        raise DataError(f"{pre}{e}") from None
    return prim, None


def _step(raw: dict[str, Any], pre: str) -> Step:
    _unknown(raw, STEP_KEYS + tuple(option_types()), f"{pre}unknown key")
    prim, pick = _primitive(raw.get("primitive"), pre)
    if "goal" in raw and "relative" in raw:
        raise DataError(f"{pre}give 'goal' (absolute) or 'relative' (offsets), not both")
    if "goal" in raw:
        goal = _goal(raw["goal"], "absolute", f"{pre}goal")
    elif "relative" in raw:
        goal = _goal(raw["relative"], "relative", f"{pre}relative")
    else:
        goal = GoalSpec("learned")
    if "duration" in raw and "tau" in raw:
        raise DataError(f"{pre}give 'duration' (seconds) or 'tau' (a factor), not both")
    duration = _number(raw["duration"], f"{pre}duration") if "duration" in raw else None
    tau = _number(raw["tau"], f"{pre}tau") if "tau" in raw else None
    hold = _number(raw.get("hold", 0.0), f"{pre}hold", allow_zero=True)
    wait = _number(raw.get("wait", 0.0), f"{pre}wait", allow_zero=True)
    for key, seconds in (("duration", duration), ("hold", hold), ("wait", wait)):
        if seconds is not None:
            check_seconds(seconds, f"{pre}{key}")
    obstacles = _obstacles(raw.get("obstacles", []), f"{pre}obstacles")
    avoidance = raw.get("avoidance", "park")
    if avoidance not in AVOIDANCE:
        raise DataError(
            f"{pre}avoidance must be {' or '.join(map(repr, AVOIDANCE))}, got {_show(avoidance)}"
        )
    types = option_types()
    options = tuple((k, _option(types[k], v, f"{pre}{k}")) for k, v in raw.items() if k in types)
    if pick is not None and goal.mode != "absolute":
        raise DataError(f"{pre}a primitive picked by tag needs the step's goal")
    return Step(
        pick=pick,
        primitive=prim,
        goal=goal,
        duration=duration,
        tau=tau,
        hold=hold,
        wait=wait,
        obstacles=obstacles,
        avoidance=avoidance,
        options=options,
    )


def option_types() -> dict[str, str]:
    """Every kind's rollout option name -> its type (``float``, ``floats``, ``vector``, ...)."""
    from dmpctl.kinds import rollout_options

    return {opt.name: opt.type for _, opt in rollout_options()}


def _option(kind: str, value: Any, what: str) -> Any:
    """A kind option's TOML value as :class:`~dmpctl.tasks.model.Step` holds it."""
    if kind == "vector":
        return _goal(value, "absolute", what)
    if kind in ("float", "floats") and not isinstance(value, list):
        return _finite(value, what)
    if kind == "floats" and isinstance(value, list) and value:
        return tuple(_finite(v, f"{what}[{i}]") for i, v in enumerate(value))
    if kind == "quaternion" and isinstance(value, list) and len(value) == 4:
        return tuple(_finite(v, f"{what}[{i}]") for i, v in enumerate(value))
    if kind == "choice" and isinstance(value, str):
        return value  # the kind checks which
    need = {
        "float": "a number",
        "floats": "a number or a list of numbers",
        "quaternion": "a list of 4 numbers [w, x, y, z]",
        "choice": "a string",
    }[kind]
    raise DataError(f"{what} must be {need}, got {_show(value)}")


def _goal(value: Any, mode: str, what: str) -> GoalSpec:
    if isinstance(value, list):
        if not value:
            raise DataError(f"{what} is an empty list")
        return GoalSpec(mode, tuple(_finite(v, f"{what}[{i}]") for i, v in enumerate(value)))
    if isinstance(value, dict):
        if not value:
            raise DataError(f"{what} is an empty table")
        named = []
        for key, v in value.items():
            if isinstance(v, dict):  # a dotted key such as panda.joint1 = 0.3
                raise DataError(f"{what}: {key!r} is a table, expected a number")
            named.append((key, _finite(v, f"{what} {key}")))
        return GoalSpec(mode, named=tuple(named))
    raise DataError(
        f"{what} must be a list of numbers (every dimension in order) or a table "
        f"of dimension = number, got {_show(value)}"
    )


def _obstacles(value: Any, what: str) -> tuple[tuple[float, ...], ...]:
    if not isinstance(value, list):
        raise DataError(f"{what} must be a list of [x, y, z, r] lists, got {_show(value)}")
    out = []
    for i, o in enumerate(value):
        if not isinstance(o, list) or len(o) < 2:
            raise DataError(
                f"{what}[{i}] must be [x, y, z, r] (the center, then the radius), got {_show(o)}"
            )
        row = tuple(_finite(v, f"{what}[{i}]") for v in o)
        if row[-1] < 0:
            raise DataError(f"{what}[{i}]: the radius must be zero or positive, got {row[-1]!r}")
        out.append(row)
    return tuple(out)


def _finite(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise DataError(f"{what} must be a number, got {_show(v)}")
    f = float(v)
    if not math.isfinite(f):
        raise DataError(f"{what} must be a finite number, got {_show(v)}")
    return f


def _number(v: Any, what: str, allow_zero: bool = False) -> float:
    f = _finite(v, what)
    if f < 0 or (f == 0 and not allow_zero):
        need = "zero or positive" if allow_zero else "positive"
        raise DataError(f"{what} must be {need}, got {_show(v)}")
    return f


def _show(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "a list"
    return repr(v)


def _unknown(table: dict, known: tuple[str, ...], pre: str) -> None:
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(known)})"
            raise DataError(f"{pre} {key!r}{hint}")
