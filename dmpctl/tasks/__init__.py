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
:mod:`~dmpctl.tasks.blend` (hand-over and blending), :mod:`~dmpctl.tasks.result`
(``Composition``), :mod:`~dmpctl.tasks.segment`, :mod:`~dmpctl.tasks.store` (the library).
The task file format and the record layout are in ``docs/compose.md``.
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

#: module (absolute, or a submodule of this package) -> the names it exports here
_EXPORTS = {
    "model": "Task Step GoalSpec task_to_record task_from_record",
    "taskfile": "read_task_file parse_task",
    "sequence": "compose",
    "result": "Composition",
    "blend": "correction",
    "segment": "segment_auto segment_at Segmentation",
    "store": "load_primitives load_stored_task save_task describe_task",
}


__getattr__, __dir__, __all__ = lazy_exports(globals(), _EXPORTS)
