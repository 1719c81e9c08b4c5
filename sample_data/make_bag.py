"""Write ``sample_data/panda_bag/``: a rosbag2 folder as ``ros2 bag record`` leaves it.

Usage::

    python sample_data/make_bag.py            # rewrites sample_data/panda_bag/
    python sample_data/make_bag.py --out DIR  # or DIR/panda_bag/

What a Franka Panda's ROS 2 driver publishes during a 3 s reach, written with rosbags'
Writer (the mcap storage of ROS 2 Jazzy; no dmpctl code writes it):

- ``/joint_states`` (sensor_msgs/msg/JointState) from two publishers: the arm's
  joint_state_broadcaster at 100 Hz (``panda_joint1..7``) and the gripper's at 30 Hz
  (``panda_finger_joint1..2``), each message naming only its own joints;
- ``/tf`` (tf2_msgs/msg/TFMessage): what robot_state_publisher computes from them, the
  seven arm links at 100 Hz and the two fingers at 30 Hz, from the Panda URDF's joint
  origins (``parent_T_child = origin * Rz(q)``, fingers prismatic along y);
- ``/tf_static``: the fixed links, once (``panda_link7 -> panda_link8 -> panda_hand ->
  panda_hand_tcp``).

The motions are minimum-jerk reaches (arm) and a closing gripper; deterministic.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import numpy as np

T0_NS = 1_700_000_000_000_000_000
DURATION = 3.0
ARM = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
Q_START = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
Q_GOAL = np.array([0.45, -0.35, 0.2, -1.9, 0.1, 1.75, 0.6])
#: Panda URDF joint origins (xyz, rpy): panda_link{i-1} -> panda_link{i}
ORIGINS = [
    ((0, 0, 0.333), (0, 0, 0)),
    ((0, 0, 0), (-np.pi / 2, 0, 0)),
    ((0, -0.316, 0), (np.pi / 2, 0, 0)),
    ((0.0825, 0, 0), (np.pi / 2, 0, 0)),
    ((-0.0825, 0.384, 0), (-np.pi / 2, 0, 0)),
    ((0, 0, 0), (np.pi / 2, 0, 0)),
    ((0.088, 0, 0), (np.pi / 2, 0, 0)),
]
STATIC = [
    ("panda_link7", "panda_link8", (0, 0, 0.107), (0, 0, 0)),
    ("panda_link8", "panda_hand", (0, 0, 0), (0, 0, -np.pi / 4)),
    ("panda_hand", "panda_hand_tcp", (0, 0, 0.1034), (0, 0, 0)),
]


def min_jerk(t: np.ndarray, duration: float = DURATION) -> np.ndarray:
    s = np.clip(t / duration, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def origin(xyz, rpy) -> np.ndarray:
    """The URDF origin as a 4x4 matrix (rpy: fixed-axis roll, pitch, yaw)."""
    from pytransform3d.rotations import matrix_from_euler
    from pytransform3d.transformations import transform_from

    return transform_from(matrix_from_euler(rpy, 0, 1, 2, True), xyz)


def arm_links(q: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
    """(parent, child, parent_T_child) of the seven revolute links at joint angles ``q``."""
    from pytransform3d.rotations import active_matrix_from_angle
    from pytransform3d.transformations import transform_from

    out = []
    for i, (xyz, rpy) in enumerate(ORIGINS):
        rz = transform_from(active_matrix_from_angle(2, q[i]), np.zeros(3))
        out.append((f"panda_link{i}", f"panda_link{i + 1}", origin(xyz, rpy) @ rz))
    return out


def finger_links(width: float) -> list[tuple[str, str, np.ndarray]]:
    left, right = np.eye(4), np.eye(4)
    left[:3, 3] = (0, width, 0.0584)
    right[:3, 3] = (0, -width, 0.0584)
    right[:3, :3] = np.diag([-1.0, -1.0, 1.0])  # the URDF turns the right finger by pi
    return [("panda_hand", "panda_leftfinger", left), ("panda_hand", "panda_rightfinger", right)]


def _messages(ts, duration: float = DURATION):
    """Every (topic, msgtype, log time ns, message), in time order."""
    from pytransform3d.transformations import pq_from_transform

    T = ts.types
    time = lambda ns: T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)  # noqa: E731

    def header(ns, frame=""):
        return T["std_msgs/msg/Header"](stamp=time(ns), frame_id=frame)

    def joint_state(ns, names, q):
        empty = np.array([], dtype=float)
        return T["sensor_msgs/msg/JointState"](
            header=header(ns),
            name=list(names),
            position=np.asarray(q, float),
            velocity=empty,
            effort=empty,
        )

    def tf(ns, links):
        out = []
        for parent, child, m in links:
            p = pq_from_transform(m)
            tr = T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=p[0], y=p[1], z=p[2]),
                rotation=T["geometry_msgs/msg/Quaternion"](x=p[4], y=p[5], z=p[6], w=p[3]),
            )
            out.append(
                T["geometry_msgs/msg/TransformStamped"](
                    header=header(ns, parent), child_frame_id=child, transform=tr
                )
            )
        return T["tf2_msgs/msg/TFMessage"](transforms=out)

    msgs = [
        (
            "/tf_static",
            "tf2_msgs/msg/TFMessage",
            T0_NS,
            tf(T0_NS, [(a, b, origin(x, r)) for a, b, x, r in STATIC]),
        )
    ]
    for k in range(int(duration * 100) + 1):
        ns = T0_NS + k * 10_000_000
        q = Q_START + (Q_GOAL - Q_START) * min_jerk(np.array(k / 100), duration)
        msgs.append(("/joint_states", "sensor_msgs/msg/JointState", ns, joint_state(ns, ARM, q)))
        msgs.append(("/tf", "tf2_msgs/msg/TFMessage", ns, tf(ns, arm_links(q))))
    for k in range(int(duration * 30) + 1):
        ns = T0_NS + round(k * 1e9 / 30)
        width = 0.04 - 0.03 * float(min_jerk(np.array(k / 30), duration))
        msgs.append(
            (
                "/joint_states",
                "sensor_msgs/msg/JointState",
                ns + 1,
                joint_state(ns, FINGERS, [width, width]),
            )
        )
        msgs.append(("/tf", "tf2_msgs/msg/TFMessage", ns + 1, tf(ns, finger_links(width))))
    return sorted(msgs, key=lambda m: m[2])


def write(path: Path, duration: float = DURATION, storage: str = "mcap") -> None:
    """Write the bag folder ``path`` (replaced if it exists); ``storage``: mcap or sqlite3."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    if path.exists():
        shutil.rmtree(path)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=8, storage_plugin=plugin) as w:
        conns = {}
        for topic, msgtype, ns, msg in _messages(ts, duration):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts)
            w.write(conns[topic], ns, ts.serialize_cdr(msg, msgtype))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent)
    write(ap.parse_args().out / "panda_bag")


if __name__ == "__main__":
    main()
