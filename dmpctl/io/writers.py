"""Write trajectories as MCAP, never leaving a truncated file.

Every writer goes through :func:`dmpctl.io.atomic.atomic_output` (re-exported here as
``atomic_output``): the destination is replaced only when the write succeeds.

ROS 2 messages (JointState, PoseStamped, JointTrajectory) are written as rosbag2's MCAP
storage plugin writes them: profile ``ros2``, schemas in ``ros2msg`` encoding holding the
full message definition (every dependency after a line of 80 ``=``), ``cdr`` messages,
publish time equal to log time, and channel metadata ``offered_qos_profiles`` (a YAML list
of the QoS a publisher offered; here ROS 2's default: reliable, volatile, keep last 10)
and ``topic_type_hash`` (the type's RIHS01 hash, as Iron and later record it). The
definitions, hashes and CDR bytes come from rosbags' type store.
"""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Sequence

import numpy as np

from dmpctl.core.validation import check_finite
from dmpctl.errors import DataError, UsageError
from dmpctl.io.atomic import atomic_output

# Full ros2msg definitions (every dependency block: 80 '=' then MSG: name), for writers of
# test and sample files through mcap-ros2's writer; dmpctl's own writers take theirs from
# rosbags' type store (the same text, but for the Quaternion's default values).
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


#: The QoS a ROS 2 publisher offers by default (rclcpp's ``QoS(10)``), in rosbag2's YAML
#: (the integer enums of bag version 8, which every rosbag2 since Humble reads):
#: keep last (1) 10, reliable (1), volatile (2), automatic liveliness (1), no deadline,
#: lifespan or lease (rmw's infinite duration, 9223372036 s 854775807 ns).
DEFAULT_QOS_PROFILES = """- history: 1
  depth: 10
  reliability: 1
  durability: 2
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: 1
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""

#: Default topics of the messages dmpctl writes.
DEFAULT_TOPICS = {
    "sensor_msgs/msg/JointState": "/dmpctl/joint_states",
    "geometry_msgs/msg/PoseStamped": "/dmpctl/pose",
    "trajectory_msgs/msg/JointTrajectory": "/dmpctl/joint_trajectory",
}


_NAME_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def check_topic(topic: str) -> str:
    """A ROS 2 topic name, made absolute (``joint_states`` -> ``/joint_states``).

    Tokens of letters, digits and ``_``, not starting with a digit, separated by single
    ``/`` (ROS 2's name rules; ``~`` and substitutions are for nodes, not for files).
    """
    name = "/" + topic[1:] if topic.startswith("/") else "/" + topic
    if not all(_NAME_TOKEN.fullmatch(tok) for tok in name[1:].split("/")):
        raise UsageError(
            f"topic must be a ROS 2 name (tokens of letters, digits and _, not starting with "
            f"a digit, separated by /), got {topic!r}"
        )
    return name


@functools.cache
def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _header(ts, ns: int, frame_id: str):
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    stamp = ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
    return ts.types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)


def write_ros2_mcap(path: str | os.PathLike, topic: str, msgtype: str, messages) -> int:
    """Write ``messages`` (pairs of a log time in ns and a message) on one ROS 2 channel.

    The one MCAP channel writer: schema, channel and messages as rosbag2 writes them (see
    the module's docstring). ``messages`` is an iterable of ``(log_time_ns, message)``
    with each ``message`` a ``msgtype`` of rosbags' ROS 2 Humble type store, whose
    ``builtin_interfaces``, ``std_msgs``, ``sensor_msgs``, ``geometry_msgs`` and
    ``trajectory_msgs`` types match every later ROS 2 release's.

    Returns
    -------
    int
        Number of messages written.
    """
    from mcap.writer import CompressionType, Writer

    from dmpctl.version import __version__

    topic = check_topic(topic)
    ts = _typestore()
    msgdef, _ = ts.generate_msgdef(msgtype, ros_version=2)
    n = 0
    with atomic_output(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library=f"dmpctl {__version__}")
        schema = w.register_schema(msgtype, "ros2msg", msgdef.encode())
        metadata = {
            "offered_qos_profiles": DEFAULT_QOS_PROFILES,
            "topic_type_hash": ts.hash_rihs01(msgtype),
        }
        channel = w.register_channel(topic, "cdr", schema, metadata)
        for n, (ns, msg) in enumerate(messages, start=1):
            data = bytes(ts.serialize_cdr(msg, msgtype))
            w.add_message(channel, log_time=ns, data=data, publish_time=ns, sequence=n - 1)
        w.finish()
    return n


def write_joint_state_mcap(
    path: str | os.PathLike,
    t,
    position,
    velocity=None,
    names: Sequence[str] = (),
    topic: str = DEFAULT_TOPICS["sensor_msgs/msg/JointState"],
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
    topic, frame_id : str

    Returns
    -------
    int
        Number of messages written.
    """
    ns = _times_ns(t, t0_ns)
    names = [str(n) for n in names]
    pos = _array(position, ns.shape[0], len(names) or None, "position")
    if not names:
        names = [f"joint{i + 1}" for i in range(pos.shape[1])]
    vel = None if velocity is None else _array(velocity, ns.shape[0], pos.shape[1], "velocity")
    ts = _typestore()
    joint_state = ts.types["sensor_msgs/msg/JointState"]
    empty = np.empty(0)

    def messages():
        for i, stamp in enumerate(ns.tolist()):
            yield (
                stamp,
                joint_state(
                    header=_header(ts, stamp, frame_id),
                    name=names,
                    position=pos[i],
                    velocity=vel[i] if vel is not None else empty,
                    effort=empty,
                ),
            )

    return write_ros2_mcap(path, topic, "sensor_msgs/msg/JointState", messages())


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
    topic: str = DEFAULT_TOPICS["geometry_msgs/msg/PoseStamped"],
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
    ns, p, q = _pose_arrays(t, xyz, quat_wxyz, t0_ns)
    ts = _typestore()
    T = ts.types
    pose_stamped, pose = T["geometry_msgs/msg/PoseStamped"], T["geometry_msgs/msg/Pose"]
    point, quaternion = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    pl, ql = p.tolist(), q.tolist()

    def messages():
        for i, stamp in enumerate(ns.tolist()):
            (x, y, z), (qw, qx, qy, qz) = pl[i], ql[i]
            at = pose(position=point(x=x, y=y, z=z), orientation=quaternion(x=qx, y=qy, z=qz, w=qw))
            yield stamp, pose_stamped(header=_header(ts, stamp, frame_id), pose=at)

    return write_ros2_mcap(path, topic, "geometry_msgs/msg/PoseStamped", messages())


def write_joint_trajectory_mcap(
    path: str | os.PathLike,
    points,
    topic: str = DEFAULT_TOPICS["trajectory_msgs/msg/JointTrajectory"],
    *,
    frame_id: str = "",
) -> int:
    """Write one ROS 2 ``trajectory_msgs/msg/JointTrajectory`` message (CDR).

    ``points`` is a :class:`dmpctl.io.jointtraj.JointPoints`: the header stamp and the
    log time are its ``stamp_ns``; each point's ``time_from_start`` is its
    ``from_start_ns``. Returns 1, the number of messages written.
    """
    ts = _typestore()
    T = ts.types
    point = T["trajectory_msgs/msg/JointTrajectoryPoint"]
    duration = T["builtin_interfaces/msg/Duration"]
    empty = np.empty(0)
    pts = []
    for k, ns in enumerate(points.from_start_ns.tolist()):
        sec, nanosec = divmod(ns, 1_000_000_000)
        pts.append(
            point(
                positions=points.positions[k],
                velocities=points.velocities[k],
                accelerations=points.accelerations[k],
                effort=empty,
                time_from_start=duration(sec=sec, nanosec=nanosec),
            )
        )
    msg = T["trajectory_msgs/msg/JointTrajectory"](
        header=_header(ts, points.stamp_ns, frame_id), joint_names=list(points.names), points=pts
    )
    return write_ros2_mcap(
        path, topic, "trajectory_msgs/msg/JointTrajectory", [(points.stamp_ns, msg)]
    )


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
