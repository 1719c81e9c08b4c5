"""Tasks: sequencing primitives into one movement, and cutting long demonstrations.

Entry points (imported lazily, so ``import dmpctl.tasks`` costs nothing)::

    from dmpctl.tasks import read_task_file, compose, load_primitives
    task = read_task_file("examples/pour_new_cup.toml")     # Task (steps name primitives)
    prims = load_primitives(Library("lib.h5"), task)         # name -> primitive (any kind)
    result = compose(task, prims)                            # Composition
    result.trajectory                                        # one continuous Trajectory
    result.summary()["boundaries"]                           # jumps at each hand-over

    from dmpctl.tasks import segment_auto
    seg = segment_auto(demo, rest_speed=0.02, rest_time=0.2)  # cut at rests
    seg.segments(demo)                                        # list of Demo
    seg.task(["pour.1", "pour.2", ...])                       # Task with holds

Modules: :mod:`~dmpctl.tasks.model` (``Task``, ``Step``, ``GoalSpec``, records),
:mod:`~dmpctl.tasks.taskfile` (TOML), :mod:`~dmpctl.tasks.sequence` (``compose``),
:mod:`~dmpctl.tasks.blend` (hand-over and cross-fade), :mod:`~dmpctl.tasks.result`
(``Composition``), :mod:`~dmpctl.tasks.segment`, :mod:`~dmpctl.tasks.store` (the library).
The task file format and the record layout are in ``docs/compose.md``.
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

_LAZY = {
    "Task": "dmpctl.tasks.model",
    "Step": "dmpctl.tasks.model",
    "GoalSpec": "dmpctl.tasks.model",
    "task_to_record": "dmpctl.tasks.model",
    "task_from_record": "dmpctl.tasks.model",
    "read_task_file": "dmpctl.tasks.taskfile",
    "parse_task": "dmpctl.tasks.taskfile",
    "compose": "dmpctl.tasks.sequence",
    "Composition": "dmpctl.tasks.result",
    "smoothstep": "dmpctl.tasks.blend",
    "segment_auto": "dmpctl.tasks.segment",
    "segment_at": "dmpctl.tasks.segment",
    "Segmentation": "dmpctl.tasks.segment",
    "load_primitives": "dmpctl.tasks.store",
    "load_stored_task": "dmpctl.tasks.store",
    "save_task": "dmpctl.tasks.store",
    "describe_task": "dmpctl.tasks.store",
}

__all__ = list(_LAZY)


__getattr__, __dir__ = lazy_exports(globals(), _LAZY)
