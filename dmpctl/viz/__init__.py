"""Visualization: Rerun recordings (``.rrd``) and static plots of rollouts.

Nothing heavy is imported here: :mod:`rerun` (about 0.4 s) and :mod:`matplotlib`
are imported inside the functions that write files, so ``import dmpctl.viz`` is free.

Public functions (imported lazily on first access):

- :func:`dmpctl.viz.rerun_log.write_rrd` -- rollouts, demo, obstacles and poses as a
  Rerun recording file;
- :func:`dmpctl.viz.rerun_log.read_rrd_summary` -- entity path -> row count of a
  recording file, read with Rerun's own reader;
- :func:`dmpctl.viz.plot.plot_rollout` -- one subplot per dimension as PNG, SVG or PDF.

Modules: :mod:`~dmpctl.viz.files` (atomic replacement of an output file, shared by
both writers), :mod:`~dmpctl.viz.rerun_scene` (the recording's inputs, checked),
:mod:`~dmpctl.viz.rerun_entities` (the entity layout and its logging),
:mod:`~dmpctl.viz.rerun_log` (the ``.rrd`` file: write, verify, read back) and
:mod:`~dmpctl.viz.plot`.

Both writers replace their output atomically (:func:`dmpctl.viz.files.atomic_output`):
a reader never sees a half-written file, and a failed write leaves the old file in place.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["plot_rollout", "read_rrd_summary", "write_rrd"]

_LAZY = {
    "write_rrd": "dmpctl.viz.rerun_log",
    "read_rrd_summary": "dmpctl.viz.rerun_log",
    "plot_rollout": "dmpctl.viz.plot",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
