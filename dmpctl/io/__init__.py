"""Demonstration ingestion: readers (CSV, MCAP), preprocessing, inspection, writers.

Entry points (imported lazily, so ``import dmpctl.io`` costs nothing)::

    from dmpctl.io import read_demos, inspect_file, prepare
    demos = read_demos("sample_data/arm_reach_place.mcap")      # list of Demo
    demo = prepare(demos[0], dt=0.01, trim=True)

Modules: :mod:`~dmpctl.io.readers` (``read_demos``), :mod:`~dmpctl.io.csv`,
:mod:`~dmpctl.io.mcap`, :mod:`~dmpctl.io.preprocess`, :mod:`~dmpctl.io.inspect`,
:mod:`~dmpctl.io.writers`. Every data problem raises :class:`dmpctl.errors.DataError`; a
partly readable file warns with :class:`DataWarning`.
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

_LAZY = {
    "read_demos": "dmpctl.io.readers",
    "detect_format": "dmpctl.io.readers",
    "read_csv": "dmpctl.io.csv",
    "read_mcap": "dmpctl.io.mcap",
    "DEFAULT_SPLIT_GAP": "dmpctl.io.mcap",
    "inspect_file": "dmpctl.io.inspect",
    "resample_uniform": "dmpctl.io.preprocess",
    "trim_rest": "dmpctl.io.preprocess",
    "smooth": "dmpctl.io.preprocess",
    "make_quaternions_continuous": "dmpctl.io.preprocess",
    "quaternion_continuity": "dmpctl.io.preprocess",
    "drop_repeated_times": "dmpctl.io.preprocess",
    "prepare": "dmpctl.io.preprocess",
    "atomic_output": "dmpctl.io.writers",
    "write_joint_state_mcap": "dmpctl.io.writers",
    "write_pose_mcap": "dmpctl.io.writers",
    "write_pose_in_frame_mcap": "dmpctl.io.writers",
    "DataWarning": "dmpctl.io.common",
    "POSE_NAMES": "dmpctl.io.common",
}

__all__ = list(_LAZY)

__getattr__, __dir__ = lazy_exports(globals(), _LAZY)
