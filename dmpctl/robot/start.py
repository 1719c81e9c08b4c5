"""The start configuration recorded with a Cartesian demonstration, for the IK.

``meta['start_joints']`` of a primitive learned from a TF frame's pose beside joint states
(:mod:`dmpctl.io.startjoints`, docs/library-format.md): the joints' names and positions at
the demonstration's first sample, its frame, base and pose there. A Cartesian primitive
executed by a robot's joints (``rollout``, ``generalize``, ``compose`` with a robot)
starts its inverse kinematics there unless start_joints are given.

A recorded start that lacks one of the arm's joints is a DataError naming both sets (a
recording of another robot: its poses are not this robot's either, so a silent fall-back
to the neutral pose would execute them from a configuration nobody recorded); a joint
outside its URDF limits is one too, as for given start joints. The recorded frame's pose
by the robot's forward kinematics at the recorded joints, ``base_T_frame(q_0)`` (every joint
moving the frame or the base recorded, whatever the --ee-frame; else no comparison), is compared
with the recorded pose: more than :data:`POSITION_TOLERANCE` or :data:`ROTATION_TOLERANCE`
apart is a warning (the TF tree and the joint states of the recording disagree: another
URDF, a calibration, a time offset).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from dmpctl.errors import DataError, DmpctlWarning

#: meta's key.
KEY = "start_joints"
#: The recorded start's pose against the recorded one: metres, radians.
POSITION_TOLERANCE = 1e-3
ROTATION_TOLERANCE = 0.01


@dataclass(frozen=True)
class RecordedStart:
    """names (n,), positions (n,) rad or m; frame, base and pose (7,: x y z qw qx qy qz)
    of the demonstration's first sample, or None where the entry has none."""

    where: str
    names: tuple[str, ...]
    positions: np.ndarray
    frame: str | None = None
    base: str | None = None
    pose: np.ndarray | None = None


def _numbers(value, n: int | None) -> np.ndarray | None:
    ok = isinstance(value, list) and all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value
    )
    if not ok or (n is not None and len(value) != n):
        return None
    return np.array(value, dtype=float)


def _malformed(entry) -> str | None:
    """The field of a ``meta['start_joints']`` entry that is malformed ("names": not a
    list of strings; "positions": not one finite number per name), or None."""
    names = entry.get("names") if isinstance(entry, Mapping) else None
    if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
        return "names"
    return "positions" if _numbers(entry.get("positions"), len(names)) is None else None


def recorded_start(meta: Mapping, where: str) -> RecordedStart | None:
    """The start recorded in an entry's ``meta`` (None: none); DataError when malformed."""
    entry = meta.get(KEY)
    if entry is None:
        return None
    if (bad := _malformed(entry)) is not None:
        raise DataError(f"{where}: meta.start_joints is malformed ({bad})")
    names = entry["names"]
    positions = _numbers(entry["positions"], len(names))
    pose = _numbers(entry.get("pose"), 7) if entry.get("pose") is not None else None
    frame, base = entry.get("frame"), entry.get("base")
    if pose is None or not (isinstance(frame, str) and isinstance(base, str)):
        pose = frame = base = None  # nothing to check the joints against
    return RecordedStart(where, tuple(names), positions, frame, base, pose)


def start_joints(arm, recorded: RecordedStart) -> np.ndarray:
    """(n_joints,) ``recorded``'s positions of ``arm``'s joints, in its order; DataError for
    a missing joint or one outside its limits; a warning where the forward kinematics of
    the recorded frame at the recorded joints misses the recorded pose
    (:func:`pose_mismatch`)."""
    missing = [j for j in arm.joints if j not in recorded.names]
    if missing:
        raise DataError(
            f"{recorded.where}: the start joints recorded with the demonstration "
            f"({', '.join(recorded.names)}) are not the joints of robot {arm.robot.name!r} "
            f"({', '.join(arm.joints)}; missing {', '.join(missing)}): give start_joints"
        )
    q = np.array([recorded.positions[recorded.names.index(j)] for j in arm.joints])
    for name, value in zip(arm.joints, q, strict=True):
        joint = arm.robot.joint(name)
        if not joint.lower <= value <= joint.upper:
            raise DataError(
                f"{recorded.where}: the start joints recorded with the demonstration have "
                f"{name} = {value:g}, outside its limits [{joint.lower:g}, {joint.upper:g}]"
            )
    mismatch = pose_mismatch(arm.robot, recorded)
    if mismatch is not None and (
        mismatch[0] > POSITION_TOLERANCE or mismatch[1] > ROTATION_TOLERANCE
    ):
        warnings.warn(
            f"{recorded.where}: the start joints recorded with the demonstration put "
            f"{recorded.frame} {mismatch[0] * 1e3:.3g} mm and {mismatch[1]:.3g} rad from its "
            f"first pose in {recorded.base}: the recording's TF and joint states disagree",
            DmpctlWarning,
            stacklevel=2,
        )
    return q


def pose_mismatch(robot, recorded: RecordedStart) -> tuple[float, float] | None:
    """(metres, radians) between ``base_T_frame(q)`` by ``robot``'s kinematics at the
    recorded joints and the recorded pose; None when the entry has no pose, its frames are
    not links of the robot, or a joint moving either is not among the recorded ones (the
    frames' pose at such joints is unknown: not guessed, and not warned about)."""
    from dmpctl.robot.kinematics import base_from_frame, chain, quaternions

    if recorded.pose is None or recorded.frame not in robot.frames:
        return None
    if recorded.base not in robot.frames:
        return None
    joints = [n for n in recorded.names if n in robot.joint_names]
    q = np.array([recorded.positions[recorded.names.index(n)] for n in joints])
    root_T = {}
    for f in (recorded.frame, recorded.base):
        c = chain(robot, joints, f)
        if (c.columns < 0).any():  # a joint on the way was not recorded
            return None
        root_T[f] = base_from_frame(c, q)
    base_T_frame = np.linalg.inv(root_T[recorded.base]) @ root_T[recorded.frame]
    position = float(np.linalg.norm(base_T_frame[:3, 3] - recorded.pose[:3]))
    quat = quaternions(base_T_frame[:3, :3])
    cos_half = abs(float(np.dot(quat, recorded.pose[3:] / np.linalg.norm(recorded.pose[3:]))))
    return position, 2.0 * math.acos(min(cos_half, 1.0))


def described(entry: Mapping) -> str:
    """``meta['start_joints']`` on one line, for ``inspect``: each joint's position, the
    topic and the time they were recorded at, the frame and base of the pose; which field
    is malformed in an entry written by another tool."""
    if (bad := _malformed(entry)) is not None:
        return f"malformed ({bad})"
    joints = ", ".join(
        f"{n}={v:.6g}" for n, v in zip(entry["names"], entry["positions"], strict=True)
    )
    t = entry.get("time")
    ok = isinstance(t, Mapping) and all(isinstance(t.get(k, 0), int) for k in ("sec", "nanosec"))
    when = f"{t['sec']}.{t.get('nanosec', 0):09d} s" if ok and "sec" in t else "-"
    where = f"{entry.get('frame')} in {entry.get('base')}"
    return f"{joints} ({entry.get('topic')} at {when}; the pose of {where})"
