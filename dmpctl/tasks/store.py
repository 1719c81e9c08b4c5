"""Tasks in the library: loading their primitives, storing and reading task records.

A stored task refers to its primitives by name. Referential integrity: a task
whose primitive was removed (``dmpctl rm --force``) or replaced by one with
other dimensions is refused when it is run; ``dmpctl rm`` and ``dmpctl mv``
refuse to remove or rename a primitive that a task uses (they read the record's
``primitives`` field).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any

from dmpctl.errors import DataError, LibraryError, NotFoundError
from dmpctl.tasks.model import (
    GoalSpec,
    Task,
    record_point_names,
    task_from_record,
    task_index,
    task_to_record,
)


def _step_primitives(lib, task: Task, missing) -> Iterator[tuple[int, str, Any]]:
    """``(step index, name, primitive)`` for the first step using each primitive.

    ``missing(i, name, error)`` is the exception raised for a primitive that is not in
    ``lib`` (``error``: the library's NotFoundError).
    """
    from dmpctl.catalog import primitive_from_record

    seen: set[str] = set()
    for i, step in enumerate(task.steps):
        name = step.primitive
        if name in seen:
            continue
        seen.add(name)
        try:
            record = lib.get(name)
        except NotFoundError as e:
            raise missing(i, name, e) from None
        yield i, name, primitive_from_record(record, where=f"{lib.path}: {name}")


def load_primitives(lib, task: Task) -> dict[str, Any]:
    """name -> primitive (of any kind) for every primitive of a task read from a file.

    Raises
    ------
    NotFoundError
        ``<task file>: step 2: no primitive named 'x' in <library> (did you mean ...?)``.
    """
    if not lib.path.exists():
        raise LibraryError(f"{task.where()}{lib.path}: no such library file")

    def missing(i: int, name: str, e: NotFoundError) -> Exception:
        return NotFoundError(f"{task.where(i)}{e}")

    return {name: prim for _, name, prim in _step_primitives(lib, task, missing)}


def load_stored_task(lib, name: str) -> tuple[Task, tuple[str, ...], dict[str, Any]]:
    """``(task, its dimension names, its primitives)`` of the stored task ``name``.

    Raises
    ------
    NotFoundError
        No such task.
    LibraryError
        ``task 'pour' cannot run: step 3 uses primitive 'pour.3', which is no longer
        in <library> (removed or renamed since the task was saved)``, a primitive
        whose dimensions changed, or one that no longer takes a step's kind options.
    """
    record = lib.get(name, namespace="tasks")
    try:
        task, names = task_from_record(record, name, where=f"{lib.path}: task {name!r}")
    except DataError as e:
        raise LibraryError(str(e)) from None

    def missing(i: int, p: str, e: NotFoundError) -> Exception:
        return LibraryError(
            f"task {name!r} cannot run: step {i + 1} uses primitive {p!r}, which is no "
            f"longer in {lib.path} (removed or renamed since the task was saved)"
        )

    def bad(why: str) -> Exception:
        return LibraryError(f"task {name!r} cannot run: {why}")

    return task, tuple(names), _checked_primitives(lib, task, names, missing, bad)


def _checked_primitives(lib, task: Task, names: Sequence[str], missing, bad) -> dict[str, Any]:
    """name -> primitive of each of ``task``'s steps (over dimensions ``names``) from
    ``lib``, checked against the steps (:func:`dmpctl.tasks.sequence.check_steps`);
    ``missing`` as for :func:`_step_primitives`, ``bad(why)`` the exception for a
    primitive whose dimensions are not ``names`` or that does not take its step."""
    from dmpctl.tasks.sequence import check_steps

    prims: dict[str, Any] = {}
    for i, p, dmp in _step_primitives(lib, task, missing):
        if tuple(dmp.names) != tuple(names):
            raise bad(
                f"primitive {p!r} (step {i + 1}) now has dimensions "
                f"{', '.join(dmp.names)}, but the task was saved for {', '.join(names)}"
            )
        prims[p] = dmp
    try:
        check_steps(task, prims)
    except DataError as e:
        raise bad(str(e)) from None
    return prims


def imported_task_index(lib, name: str, record) -> dict[str, Any]:
    """The index of task ``record`` read from outside (``dmpctl import``) as ``name`` into
    ``lib``: derived from the record and its primitives in ``lib``, its duration the
    composition's (:func:`dmpctl.tasks.sequence.compose`), as ``compose --save`` stores
    it. DataError for a record that is not a task, a primitive ``lib`` lacks or one
    whose dimensions or options do not fit its step."""
    from dmpctl.tasks.sequence import compose

    where = f"task {name!r}"
    task, names = task_from_record(record, name, where=where)

    def missing(i: int, p: str, e: NotFoundError) -> Exception:
        return DataError(f"{where}: step {i + 1}: {e}")

    def bad(why: str) -> Exception:
        return DataError(f"{where}: {why}")

    prims = _checked_primitives(lib, task, names, missing, bad)
    duration = float(compose(task, prims).trajectory.t[-1])
    return task_index(task, names, duration, record.meta)


def task_meta(
    *, created: str, source: Mapping[str, Any] | None = None, tags: Sequence[str] = (), **extra
) -> dict[str, Any]:
    """The ``meta`` of a task record: creation time, where it came from, tags."""
    meta: dict[str, Any] = {"created": created, "tags": list(tags)}
    if source:
        meta["source"] = dict(source)
    meta.update(extra)
    return meta


def task_records(
    name: str,
    task: Task,
    names: Sequence[str],
    duration: float,
    meta: Mapping[str, Any],
    point_names: Sequence[str] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """``(record, index)`` to store ``task`` as ``name`` (goals over ``point_names``,
    default ``names``)."""
    from dmpctl.storage import check_name

    check_name(name)
    record = task_to_record(task, names, meta=meta, point_names=point_names)
    return record, task_index(task, names, duration, meta)


def save_task(
    lib,
    name: str,
    task: Task,
    names: Sequence[str],
    duration: float,
    meta: Mapping[str, Any],
    *,
    replace: bool = False,
    point_names: Sequence[str] | None = None,
) -> None:
    """Store ``task`` as ``name`` in one write, checking under the lock that its
    primitives are (still) there."""
    record, index = task_records(name, task, names, duration, meta, point_names)
    with lib.transaction() as tx:
        for i, step in enumerate(task.steps):
            if not tx.exists(step.primitive):
                raise NotFoundError(
                    f"{task.where(i)}no primitive named {step.primitive!r} in {lib.path} "
                    "(it was removed while the task was composed)"
                )
        tx.put(name, record, replace=replace, index=index)


def describe_task(lib, name: str) -> dict[str, Any]:
    """Everything about a stored task, for ``dmpctl inspect NAME`` (JSON-ready).

    A task whose primitives are missing is still described; ``missing`` lists them.
    """
    record = lib.get(name, namespace="tasks")
    try:
        task, names = task_from_record(record, name, where=f"{lib.path}: task {name!r}")
    except DataError as e:
        raise LibraryError(str(e)) from None
    summary = lib.summary(name, namespace="tasks")
    missing = sorted({p for p in task.primitives if not lib.exists(p)})
    points = record_point_names(record)
    steps = []
    for s in task.steps:
        entry: dict[str, Any] = {"primitive": s.primitive, "goal": s.goal.to_json(points)}
        if s.duration is not None:
            entry["duration"] = s.duration
        if s.tau is not None:
            entry["tau"] = s.tau
        entry["hold"] = s.hold
        entry["wait"] = s.wait
        if s.obstacles:
            entry["obstacles"] = [list(o) for o in s.obstacles]
        if s.options:
            entry["options"] = {k: _json_value(v, points) for k, v in s.options}
        steps.append(entry)
    info: dict[str, Any] = {
        "name": name,
        "kind": "task",
        "n_steps": len(task.steps),
        "names": list(names),
        "duration": summary.get("duration"),
        "blend": task.blend,
        "dt": task.dt,
        "start": None if task.start is None else task.start.to_json(names).get("values"),
        "primitives": list(dict.fromkeys(task.primitives)),
        "missing": missing,
        "steps": steps,
    }
    info.update({k: v for k, v in record.meta.items()})
    return info


def _json_value(value: Any, points: Sequence[str]) -> Any:
    """A kind option's value for JSON: a number, a list, or a point by dimension name."""
    if isinstance(value, GoalSpec):
        return value.to_json(points).get("values")
    return list(value) if isinstance(value, tuple) else value


def segment_task(
    name: str,
    dmps: dict,
    segmentation,
    demo,
    options: dict,
    created: str,
    tags: tuple[str, ...],
) -> dict:
    """The task record (and its index) sequencing the segments ``dmps`` (name -> DMP) of ``demo``.

    The task is composed once from the just-learned primitives to measure how
    well it reproduces the whole demonstration (stored as the task's fit).
    """
    import numpy as np

    from dmpctl.tasks.sequence import compose

    names = list(dmps)
    task = segmentation.task(names)
    result = compose(task, dmps)
    traj = result.trajectory
    t = demo.t - demo.t[0]
    x = traj.x
    if traj.n_steps != demo.n_steps or not np.allclose(traj.t, t, rtol=0, atol=1e-9 * t[-1]):
        x = np.stack([np.interp(t, traj.t, traj.x[:, i]) for i in range(x.shape[1])], axis=1)
    err = x - demo.y
    fit = {"rmse": float(np.sqrt(np.mean(err * err))), "max_error": float(np.abs(err).max())}
    src = {"demo": demo.source}
    for key in ("path", "sha256", "topic"):
        if key in demo.meta:
            src[key] = demo.meta[key]
    meta = task_meta(
        created=created,
        source=src,
        tags=tags,
        fit=fit,
        segmentation=segmentation.to_json(demo),
        options=dict(options),
    )
    record, index = task_records(name, task, demo.names, float(traj.t[-1]), meta)
    return {
        "name": name,
        "n_steps": len(names),
        "primitives": list(names),
        "duration": float(traj.t[-1]),
        **fit,
        "segmentation": segmentation.to_json(demo),
        "max_jump": result.max_jumps(),
        "record": record,
        "index": index,
    }
