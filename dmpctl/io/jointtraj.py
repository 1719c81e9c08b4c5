"""A joint trajectory as a controller takes it: ``trajectory_msgs/JointTrajectory`` points.

ros2_control's joint_trajectory_controller takes a ``trajectory_msgs/msg/JointTrajectory``
(on ``/<controller>/joint_trajectory``) or a ``control_msgs/action/FollowJointTrajectory``
goal (on ``/<controller>/follow_joint_trajectory``). Both carry the joint names and, per
point, positions, velocities, accelerations and ``time_from_start``; the controller
interpolates between points (a quintic spline through positions, velocities and
accelerations), so a smooth rollout keeps its shape with far fewer points than samples.

:func:`joint_points` picks the points (:func:`decimated`: evenly spread over the samples,
the first and the last always kept); :func:`goal_mapping` is the goal as the ``ros2``
command line's YAML takes it (``ros2 action send_goal ... "$(cat goal.yaml)"``), and
:func:`write_goal_yaml` writes it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.errors import DataError, UsageError

#: Points kept by default: enough for a quintic spline through them to follow a DMP
#: rollout closely, few enough for a goal to stay small.
DEFAULT_MAX_POINTS = 100
#: The longest single command-line argument Linux takes (MAX_ARG_STRLEN, 32 pages):
#: a longer goal cannot go to ``ros2 action send_goal`` as ``"$(cat goal.yaml)"``.
MAX_ARGUMENT_BYTES = 131072


@dataclass(frozen=True)
class JointPoints:
    """The points of one joint trajectory.

    names : (n_joints,) joint names
    stamp_ns : int, the trajectory's start (header stamp), ns since the epoch (0: "now")
    from_start_ns : int64 (n_points,), each point's ``time_from_start`` in ns, strictly
        increasing from 0
    positions, velocities, accelerations : (n_points, n_joints)
    """

    names: tuple[str, ...]
    stamp_ns: int
    from_start_ns: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


def decimated(n_samples: int, max_points: int) -> np.ndarray:
    """Indices of at most ``max_points`` of ``n_samples`` samples, evenly spread.

    ``round(linspace(0, n_samples - 1, max_points))``: the first and the last sample are
    always kept, and every sample when there are no more than ``max_points``.
    """
    if max_points < 2:
        raise UsageError(f"max_points must be at least 2, got {max_points}")
    if n_samples <= max_points:
        return np.arange(n_samples)
    return np.unique(np.round(np.linspace(0, n_samples - 1, max_points)).astype(np.int64))


def joint_points(
    traj, *, stamp_ns: int = 0, max_points: int = DEFAULT_MAX_POINTS, names: Sequence[str] = ()
) -> JointPoints:
    """The points of a :class:`~dmpctl.core.trajectory.Trajectory` (``names``: its own).

    Point k is sample ``i_k`` of :func:`decimated`; its ``time_from_start`` is
    ``round((t[i_k] - t[0]) * 1e9)`` ns.
    """
    names = tuple(str(n) for n in (names or traj.names))
    t = np.asarray(traj.t, dtype=float)
    if len(names) != traj.x.shape[1] or t.shape[0] < 1:
        raise DataError(f"{len(names)} joint names for a trajectory of shape {traj.x.shape}")
    values = np.stack([traj.x, traj.v, traj.a])
    if not (np.isfinite(t).all() and np.isfinite(values).all()):
        raise DataError("the trajectory holds a NaN or infinite value")
    if not 0 <= int(stamp_ns) < 2**62:
        raise DataError(f"stamp_ns is out of range: {stamp_ns}")
    keep = decimated(t.shape[0], max_points)
    from_start = np.round((t[keep] - t[0]) * 1e9).astype(np.int64)
    if (np.diff(from_start) <= 0).any():
        raise DataError("t must be strictly increasing (at nanosecond resolution)")
    if (int(stamp_ns) + int(from_start[-1])) // 1_000_000_000 >= 2**31:
        raise DataError("times beyond 2038 do not fit a ROS 2 stamp")
    x, v, a = (np.ascontiguousarray(values[k][keep]) for k in range(3))
    return JointPoints(names, int(stamp_ns), from_start, x, v, a)


def _time(ns: int) -> dict:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def goal_mapping(points: JointPoints, frame_id: str = "") -> dict:
    """A ``control_msgs/action/FollowJointTrajectory`` goal as plain YAML-ready data.

    The fields as ``ros2 action send_goal`` reads them: ``trajectory`` (``header``,
    ``joint_names``, ``points`` with float lists and ``time_from_start: {sec, nanosec}``),
    empty ``path_tolerance`` and ``goal_tolerance`` (the controller's own tolerances) and
    a zero ``goal_time_tolerance``. Values are Python floats (the ROS 2 message setters
    refuse integers in a float64 list).
    """
    pts = [
        {
            "positions": points.positions[k].tolist(),
            "velocities": points.velocities[k].tolist(),
            "accelerations": points.accelerations[k].tolist(),
            "time_from_start": _time(ns),
        }
        for k, ns in enumerate(points.from_start_ns.tolist())
    ]
    header = {"stamp": _time(points.stamp_ns), "frame_id": frame_id}
    return {
        "trajectory": {"header": header, "joint_names": list(points.names), "points": pts},
        "path_tolerance": [],
        "goal_tolerance": [],
        "goal_time_tolerance": {"sec": 0, "nanosec": 0},
    }


def write_goal_yaml(path: str | os.PathLike, points: JointPoints, frame_id: str = "") -> int:
    """Write :func:`goal_mapping` as YAML to ``path`` (``-``: stdout); returns the point count.

    Lists of numbers are in flow style (``positions: [0.1, ...]``), one point a few lines;
    floats are written as Python's shortest round-trip ``repr``, so they read back exactly.
    """
    import yaml

    from dmpctl.io.atomic import atomic_output

    text = yaml.safe_dump(goal_mapping(points, frame_id), sort_keys=False, default_flow_style=None)
    size = len(text.encode())
    if size >= MAX_ARGUMENT_BYTES:
        import warnings

        from dmpctl.errors import DmpctlWarning

        warnings.warn(
            DmpctlWarning(
                f"the goal is {size} bytes, more than Linux takes in one command-line argument "
                f'({MAX_ARGUMENT_BYTES - 1}): ros2 action send_goal ... "$(cat FILE)" fails '
                "('Argument list too long'); fewer points make it fit"
            ),
            stacklevel=2,
        )
    with atomic_output(path) as fh:
        fh.write(text)
    return int(points.from_start_ns.shape[0])
