"""Where a command's results go: output kinds by extension, folders checked first."""

from __future__ import annotations

import os

from dmpctl.errors import DataError, UsageError


def output_kind(path: str | None, allowed: tuple[str, ...]) -> str | None:
    """``csv``, ``mcap``, ``h5`` ... from ``path``'s extension (``-``: CSV on stdout)."""
    if path is None:
        return None
    if path == "-":
        return "csv"
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    ext = {"hdf5": "h5"}.get(ext, ext)
    if ext not in allowed:
        raise UsageError(f"{path}: output must be {' or '.join('.' + a for a in allowed)}")
    return ext


def check_output_folder(*paths: str | None) -> None:
    """Fail before any work when an output's folder does not exist."""
    for p in paths:
        if p and p != "-" and not os.path.isdir(os.path.dirname(os.path.abspath(p))):
            raise DataError(f"{p}: folder does not exist")


def write_trajectory(kind: str, output: str, rollout) -> None:
    """One rollout (:class:`~dmpctl.core.primitive.Rollout`) as CSV, or MCAP messages.

    MCAP holds PoseStamped for a pose (a rollout with an orientation), else JointState.
    """
    traj = rollout.traj
    if kind == "csv":
        from dmpctl.io.trajcsv import write_trajectory_csv
        from dmpctl.io.writers import atomic_output

        with atomic_output(output) as fh:
            write_trajectory_csv(fh, traj)
    elif rollout.orientation is not None:
        from dmpctl.io.writers import write_pose_mcap

        write_pose_mcap(output, rollout.path.t, rollout.path.x, rollout.orientation)
    else:
        from dmpctl.io.writers import write_joint_state_mcap

        write_joint_state_mcap(output, traj.t, traj.x, traj.v, traj.names)


def load_demo(path: str):
    """The first demonstration of ``path``, as read for ``--demo``."""
    from dmpctl.learning import LearnOptions, read_file

    return read_file(path, LearnOptions())[0]
