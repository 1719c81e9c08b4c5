"""Steps that name a tag instead of a primitive: ``primitive = { tag = "reach" }``.

Resolved when the task is composed: the step gets the library's primitive with
that tag that fits its goal best (:func:`dmpctl.jobs.select.rank`: a
parameterized primitive by its predicted standard deviation at the goal, a plain
one by the distance from its demonstrated goal). A saved task stores the names
picked.
"""

from __future__ import annotations

from dataclasses import replace

from dmpctl.errors import DataError, UsageError
from dmpctl.tasks.model import Task


def resolve_picks(lib, task: Task) -> tuple[Task, dict[int, dict]]:
    """``(task with every pick resolved, step index -> what was picked and its score)``."""
    from dmpctl.jobs.select import rank

    steps, picked = [], {}
    for i, step in enumerate(task.steps):
        if step.pick is None:
            steps.append(step)
            continue
        try:
            best = rank(lib, step.goal, tag=step.pick)[0]
        except UsageError as e:
            raise DataError(f"{task.where(i)}{e}") from None
        picked[i] = {"tag": step.pick, "primitive": best.name, "score": best.score}
        steps.append(replace(step, primitive=best.name, pick=None))
    return replace(task, steps=tuple(steps)), picked
