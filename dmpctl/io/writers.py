"""Write trajectories as MCAP, never leaving a truncated file.

Every writer goes through :func:`dmpctl.io.atomic.atomic_output` (re-exported here as
``atomic_output``): the destination is replaced only when the write succeeds.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from dmpctl.core.validation import check_finite
from dmpctl.errors import DataError
from dmpctl.io.atomic import atomic_output

# Full ros2msg definitions: mcap-ros2 needs every dependency block (80 '=' then MSG: name).
_SEP = "=" * 80
_HEADER_DEPS = f"""{_SEP}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{_SEP}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
JOINT_STATE_MSGDEF = (
    """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
"""
    + _HEADER_DEPS
)
POSE_STAMPED_MSGDEF = (
    """std_msgs/Header header
geometry_msgs/Pose pose
"""
    + _HEADER_DEPS
    + f"""{_SEP}
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
{_SEP}
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
{_SEP}
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
"""
)


def _times_ns(t, t0_ns: int) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] < 1:
        raise DataError(f"t must have shape (n_steps,), got {t.shape}")
    check_finite(t, "t")
    if np.abs(t).max() > 1e9 or not 0 <= int(t0_ns) < 2**62:
        raise DataError("t (or t0_ns) is out of the range of MCAP nanosecond times")
    ns = np.round(t * 1e9).astype(np.int64) + int(t0_ns)
    if (np.diff(ns) <= 0).any():
        raise DataError("t must be strictly increasing (at nanosecond resolution)")
    if ns[0] < 0:
        raise DataError(f"MCAP log times cannot be negative: t starts at {float(t[0])!r} s")
    if ns[-1] // 1_000_000_000 >= 2**31:
        raise DataError("times beyond 2038 do not fit a ROS 2 header stamp")
    return ns


def _array(a, n: int, d: int | None, what: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim == 1 and d in (None, 1):
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] != n or (d is not None and a.shape[1] != d):
        want = f"({n}, {d})" if d is not None else f"({n}, d)"
        raise DataError(f"{what} must have shape {want}, got {a.shape}")
    check_finite(a, what)
    return a


def _stamp(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def write_joint_state_mcap(
    path: str | os.PathLike,
    t,
    position,
    velocity=None,
    names: Sequence[str] = (),
    topic: str = "/dmpctl/joint_states",
    *,
    frame_id: str = "",
    t0_ns: int = 0,
) -> int:
    """Write a joint trajectory as ROS 2 ``sensor_msgs/msg/JointState`` messages (CDR).

    Parameters
    ----------
    path : str or path-like
        Destination ``.mcap`` (``-``: standard output).
    t : array, shape (n_steps,)
        Time in seconds; header stamp and log time are ``t0_ns + round(t * 1e9)`` ns.
    position : array, shape (n_steps, n_joints)
    velocity : array, shape (n_steps, n_joints), optional
        Written as an empty list when None.
    names : sequence of str, length n_joints
    topic : str

    Returns
    -------
    int
        Number of messages written.
    """
    from mcap_ros2.writer import Writer

    ns = _times_ns(t, t0_ns)
    names = [str(n) for n in names]
    pos = _array(position, ns.shape[0], len(names) or None, "position")
    if not names:
        names = [f"joint{i + 1}" for i in range(pos.shape[1])]
    vel = None if velocity is None else _array(velocity, ns.shape[0], pos.shape[1], "velocity")
    pos_l = pos.tolist()  # the ROS 2 writer rejects numpy arrays
    vel_l = vel.tolist() if vel is not None else None
    with atomic_output(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)
        for i, stamp in enumerate(ns.tolist()):
            msg = {
                "header": {"stamp": _stamp(stamp), "frame_id": frame_id},
                "name": names,
                "position": pos_l[i],
                "velocity": vel_l[i] if vel_l is not None else [],
                "effort": [],
            }
            w.write_message(topic, schema, msg, log_time=stamp, publish_time=stamp, sequence=i)
        w.finish()
    return int(ns.shape[0])


def _pose_arrays(t, xyz, quat_wxyz, t0_ns):
    ns = _times_ns(t, t0_ns)
    p = _array(xyz, ns.shape[0], 3, "xyz")
    q = _array(quat_wxyz, ns.shape[0], 4, "quat_wxyz")
    if (np.linalg.norm(q, axis=1) < 1e-9).any():
        raise DataError("quat_wxyz contains a zero quaternion")
    return ns, p, q


def write_pose_mcap(
    path: str | os.PathLike,
    t,
    xyz,
    quat_wxyz,
    topic: str = "/dmpctl/pose",
    frame_id: str = "world",
    *,
    t0_ns: int = 0,
) -> int:
    """Write a pose trajectory as ROS 2 ``geometry_msgs/msg/PoseStamped`` messages (CDR).

    Parameters
    ----------
    path : str or path-like
    t : array, shape (n_steps,)
        Seconds; stamps and log times are ``t0_ns + round(t * 1e9)`` ns.
    xyz : array, shape (n_steps, 3)
        Positions in metres.
    quat_wxyz : array, shape (n_steps, 4)
        Orientation quaternions, w first (written as given, not normalized).
    topic, frame_id : str

    Returns
    -------
    int
        Number of messages written.
    """
    from mcap_ros2.writer import Writer

    ns, p, q = _pose_arrays(t, xyz, quat_wxyz, t0_ns)
    pl, ql = p.tolist(), q.tolist()
    with atomic_output(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED_MSGDEF)
        for i, stamp in enumerate(ns.tolist()):
            (x, y, z), (qw, qx, qy, qz) = pl[i], ql[i]
            msg = {
                "header": {"stamp": _stamp(stamp), "frame_id": frame_id},
                "pose": {
                    "position": {"x": x, "y": y, "z": z},
                    "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
                },
            }
            w.write_message(topic, schema, msg, log_time=stamp, publish_time=stamp, sequence=i)
        w.finish()
    return int(ns.shape[0])


def write_pose_in_frame_mcap(
    path: str | os.PathLike,
    t,
    xyz,
    quat_wxyz,
    topic: str = "/dmpctl/pose",
    frame_id: str = "world",
    *,
    t0_ns: int = 0,
) -> int:
    """Write a pose trajectory as protobuf ``foxglove.PoseInFrame`` messages.

    Same arguments as :func:`write_pose_mcap`. ``publish_time`` is set to the log time
    (the protobuf writer would otherwise stamp the wall clock, making files differ per run).
    """
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from mcap_protobuf.writer import Writer

    ns, p, q = _pose_arrays(t, xyz, quat_wxyz, t0_ns)
    with atomic_output(path, "wb") as f:
        w = Writer(f)
        for i, stamp in enumerate(ns.tolist()):
            m = PoseInFrame(frame_id=frame_id)
            m.timestamp.seconds, m.timestamp.nanos = divmod(stamp, 1_000_000_000)
            m.pose.position.x, m.pose.position.y, m.pose.position.z = p[i].tolist()
            o = m.pose.orientation
            o.w, o.x, o.y, o.z = q[i].tolist()
            w.write_message(topic, m, log_time=stamp, publish_time=stamp, sequence=i)
        w.finish()
    return int(ns.shape[0])
