"""Demonstration ingestion: readers (CSV, MCAP), preprocessing, inspection, writers.

Entry points (imported lazily, so ``import dmpctl.io`` costs nothing)::

    from dmpctl.io import read_demos, inspect_file, prepare
    demos = read_demos("sample_data/arm_reach_place.mcap")      # list of Demo
    demo = prepare(demos[0], dt=0.01, trim=True)

Modules: :mod:`~dmpctl.io.readers` (``read_demos``), :mod:`~dmpctl.io.csv`,
:mod:`~dmpctl.io.mcap`, :mod:`~dmpctl.io.preprocess`, :mod:`~dmpctl.io.inspect`,
:mod:`~dmpctl.io.writers`, :mod:`~dmpctl.io.jointtraj` (controller goals). Every data
problem raises :class:`dmpctl.errors.DataError`; a partly readable file warns with
:class:`DataWarning`.
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

#: module (absolute, or a submodule of this package) -> the names it exports here
_EXPORTS = {
    "readers": "read_demos detect_format",
    "csv": "read_csv",
    "mcap": "read_mcap",
    "recording": "DEFAULT_SPLIT_GAP",
    "rosbag": "read_bag is_bag",
    "inspect": "inspect_file",
    "preprocess": (
        "resample_uniform trim_rest smooth make_quaternions_continuous "
        "quaternion_continuity drop_repeated_times prepare"
    ),
    "writers": (
        "atomic_output write_ros2_mcap write_joint_state_mcap write_pose_mcap "
        "write_joint_trajectory_mcap write_pose_in_frame_mcap"
    ),
    "jointtraj": "JointPoints joint_points decimated goal_mapping write_goal_yaml",
    "common": "DataWarning POSE_NAMES",
}


__getattr__, __dir__, __all__ = lazy_exports(globals(), _EXPORTS)
