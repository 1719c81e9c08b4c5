"""ROS bags for the reader tests, written by rosbags' own writers (not by dmpctl)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

S = 1_000_000_000  # ns per second
T0 = 1_700_000_000 * S
ARM = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
JS = "sensor_msgs/msg/JointState"
TF = "tf2_msgs/msg/TFMessage"


def typestore(ros1: bool = False):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if not ros1:
        return get_typestore(Stores.ROS2_HUMBLE)
    ts = get_typestore(Stores.ROS1_NOETIC)  # which lacks tf2_msgs: its one-line definition
    ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF))
    return ts


def _header(ts, ns: int, frame: str = ""):
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=ns // S, nanosec=ns % S)
    if "seq" in T["std_msgs/msg/Header"].__dataclass_fields__:  # ROS 1
        return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def joint_state(ts, ns: int, names, positions):
    empty = np.array([], dtype=float)
    return ts.types[JS](
        header=_header(ts, ns),
        name=list(names),
        position=np.asarray(positions, dtype=float),
        velocity=empty,
        effort=empty,
    )


def tf_message(ts, transforms):
    """``transforms``: [(parent, child, stamp_ns, (x, y, z, qw, qx, qy, qz))]."""
    T = ts.types
    out = []
    for parent, child, ns, pq in transforms:
        tr = T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=pq[0], y=pq[1], z=pq[2]),
            rotation=T["geometry_msgs/msg/Quaternion"](x=pq[4], y=pq[5], z=pq[6], w=pq[3]),
        )
        out.append(
            T["geometry_msgs/msg/TransformStamped"](
                header=_header(ts, ns, parent), child_frame_id=child, transform=tr
            )
        )
    return T[TF](transforms=out)


def write_bag(path, messages, storage: str = "mcap", compression: str | None = None) -> str:
    """A rosbag2 folder of ``messages`` [(topic, msgtype, log_ns, msg)] (ROS 2 types)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.writer import CompressionFormat, CompressionMode

    ts = typestore()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    w = Writer(Path(path), version=8, storage_plugin=plugin)
    if compression is not None:
        w.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    with w:
        _write_all(w, ts, messages, ts.serialize_cdr)
    return str(path)


def _write_all(writer, ts, messages, serialize) -> None:
    """Every message through one connection per topic (either rosbags Writer)."""
    conns = {}
    for topic, msgtype, ns, msg in messages:
        if topic not in conns:
            conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
        writer.write(conns[topic], ns, serialize(msg, msgtype))


def write_split_bag(path, messages, at: int, storage: str = "mcap") -> str:
    """One rosbag2 folder whose messages are split over two storage files at ``at``.

    Each half is written by rosbags' Writer; the metadata then lists both files in order,
    as ``ros2 bag record --max-bag-size`` leaves it.
    """
    import yaml

    path = Path(path)
    a = write_bag(path.with_name(path.name + "_a"), messages[:at], storage)
    b = write_bag(path.with_name(path.name + "_b"), messages[at:], storage)
    info_a = yaml.safe_load((Path(a) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    info_b = yaml.safe_load((Path(b) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    path.mkdir()
    names = []
    for k, (src, info) in enumerate(((a, info_a), (b, info_b))):
        (rel,) = info["relative_file_paths"]
        name = f"{path.name}_{k}{Path(rel).suffix}"
        shutil.move(str(Path(src) / rel), str(path / name))
        info["files"][0]["path"] = name
        names.append(name)
    merged = dict(info_a)
    merged["relative_file_paths"] = names
    merged["files"] = info_a["files"] + info_b["files"]
    merged["message_count"] = info_a["message_count"] + info_b["message_count"]
    end = info_b["starting_time"]["nanoseconds_since_epoch"] + info_b["duration"]["nanoseconds"]
    start = info_a["starting_time"]["nanoseconds_since_epoch"]
    merged["duration"] = {"nanoseconds": end - start}
    counts = {}
    for info in (info_a, info_b):
        for t in info["topics_with_message_count"]:
            name = t["topic_metadata"]["name"]
            if name in counts:
                counts[name]["message_count"] += t["message_count"]
            else:
                counts[name] = dict(t)
    merged["topics_with_message_count"] = list(counts.values())
    doc = {"rosbag2_bagfile_information": merged}
    (path / "metadata.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    shutil.rmtree(a)
    shutil.rmtree(b)
    return str(path)


def write_ros1_bag(path, messages) -> str:
    """A ROS 1 ``.bag`` of ``messages`` [(topic, msgtype, log_ns, msg)] (ROS 1 types)."""
    from rosbags.rosbag1 import Writer

    ts = typestore(ros1=True)
    with Writer(Path(path)) as w:
        _write_all(w, ts, messages, ts.serialize_ros1)
    return str(path)


def arm_positions(t: np.ndarray) -> np.ndarray:
    """Seven smooth joint trajectories, shape (len(t), 7)."""
    k = np.arange(1, 8)
    return 0.1 * k * np.sin(0.8 * t[:, None] + 0.3 * k) + 0.05 * t[:, None] ** 2


def finger_positions(t: np.ndarray) -> np.ndarray:
    w = 0.04 - 0.03 * (1 - np.cos(np.pi * np.clip(t / 2, 0, 1))) / 2
    return np.column_stack([w, w])


def arm_and_gripper(ts, duration: float = 2.0, gripper_gap=None):
    """/joint_states of an arm at 100 Hz and a gripper at 30 Hz, header stamp = log time.

    ``gripper_gap`` (t0, t1): the gripper publishes nothing in between.
    Returns (messages, arm times in ns, gripper times in ns).
    """
    arm_ns = T0 + 10_000_000 * np.arange(round(duration * 100) + 1)
    grip_ns = T0 + np.round(np.arange(int(duration * 30) + 1) * S / 30).astype(np.int64) + 3
    if gripper_gap is not None:
        rel = (grip_ns - T0) / S
        grip_ns = grip_ns[(rel < gripper_gap[0]) | (rel > gripper_gap[1])]
    msgs = []
    for ns, q in zip(arm_ns, arm_positions((arm_ns - T0) / S), strict=True):
        msgs.append(("/joint_states", JS, int(ns), joint_state(ts, int(ns), ARM, q)))
    for ns, q in zip(grip_ns, finger_positions((grip_ns - T0) / S), strict=True):
        msgs.append(("/joint_states", JS, int(ns), joint_state(ts, int(ns), FINGERS, q)))
    return sorted(msgs, key=lambda m: m[2]), arm_ns, grip_ns
