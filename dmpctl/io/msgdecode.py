"""Turn the messages of one channel (MCAP, ROS bag) into arrays: stamps and positions.

Readable message types (``kind`` is ``joint``, ``pose`` or ``tf``):

=================================  ===========  =====================================
schema name                        encoding     kind
=================================  ===========  =====================================
``sensor_msgs/msg/JointState``     cdr, json,   joint (positions, selected by name)
                                   ros1
``geometry_msgs/msg/PoseStamped``  cdr, json,   pose (x y z qw qx qy qz)
                                   ros1
``foxglove.JointStates``           protobuf,    joint (``joints[].name/.position``)
                                   json
``foxglove.PoseInFrame``           protobuf,    pose
                                   json
``foxglove.PosesInFrame``          protobuf,    pose (one pose a message)
                                   json
``tf2_msgs/msg/TFMessage``         cdr, json,   tf: a tree of frames, read as the pose
                                   ros1         of one frame (:mod:`dmpctl.io.tf`)
``foxglove.FrameTransform(s)``     protobuf,    tf
                                   json
=================================  ===========  =====================================

ROS 1 style names (``sensor_msgs/JointState``) are accepted as aliases. CDR JointState and
PoseStamped messages with the standard definition are decoded in bulk with numpy (messages
whose bytes before the positions are identical share one layout), because mcap-ros2's
per-message decoder costs about 15 us a message; anything else goes through the decoder
factories of mcap-ros2 / mcap-protobuf, created fresh for every file (they cache decoders by
schema id, which is per file).

A ROS bag's messages are decoded by its own type store (:mod:`dmpctl.io.rosbag`).
This module is imported only when a recording is read.
"""

from __future__ import annotations

import functools
import json
import math
import re
import struct
from collections.abc import Callable

import numpy as np

from dmpctl.errors import DataError
from dmpctl.io.cdr import bulk_values, cdr_string, joint_layout, pose_layout
from dmpctl.io.common import fmt_ns, printable
from dmpctl.io.series import Extracted

ROS2_TYPES = {
    "sensor_msgs/msg/JointState": "joint",
    "sensor_msgs/JointState": "joint",
    "geometry_msgs/msg/PoseStamped": "pose",
    "geometry_msgs/PoseStamped": "pose",
    "tf2_msgs/msg/TFMessage": "tf",
    "tf2_msgs/TFMessage": "tf",
}
PROTO_TYPES = {
    "foxglove.JointStates": "joint",
    "foxglove.PoseInFrame": "pose",
    "foxglove.PosesInFrame": "pose",
    "foxglove.FrameTransform": "tf",
    "foxglove.FrameTransforms": "tf",
}
READABLE = "sensor_msgs/msg/JointState, geometry_msgs/msg/PoseStamped (cdr or json), " + (
    "foxglove.JointStates, foxglove.PoseInFrame, foxglove.PosesInFrame (protobuf or json); "
    "TF frames: tf2_msgs/msg/TFMessage, foxglove.FrameTransform(s)"
)
FIELD_ERRORS = (KeyError, TypeError, ValueError, AttributeError, OverflowError, IndexError)
_MAX_NS = 2**62  # stamps beyond this do not fit int64 arithmetic (and are garbage anyway)


def channel_kind(message_encoding: str, schema_name: str, schema_encoding: str) -> str | None:
    """``joint``, ``pose``, ``tf`` (a tree of frames) or None (a type dmpctl cannot read)."""
    if message_encoding == "cdr" and schema_encoding == "ros2msg":
        return ROS2_TYPES.get(schema_name)
    if message_encoding == "protobuf" and schema_encoding == "protobuf":
        return PROTO_TYPES.get(schema_name)
    if message_encoding == "json":
        return ROS2_TYPES.get(schema_name) or PROTO_TYPES.get(schema_name)
    if message_encoding == "ros1" and schema_encoding == "ros1msg":
        return ROS2_TYPES.get(schema_name)
    return None


class JsonDecoderFactory:
    """An mcap ``DecoderFactory`` for ``json`` message encoding (mcap ships none).

    Duck-typed (mcap only calls ``decoder_for``) so that defining it does not import mcap.
    """

    def decoder_for(self, message_encoding: str, schema) -> Callable[[bytes], object] | None:
        if message_encoding != "json":
            return None
        return json.loads


class Factories:
    """The decoder factories of one file, created on first use (never shared across files)."""

    def __init__(self) -> None:
        self._made: dict[str, object] = {}

    def decoder(self, message_encoding: str, schema) -> Callable[[bytes], object]:
        if message_encoding not in self._made:
            if message_encoding == "cdr":
                from mcap_ros2.decoder import DecoderFactory as F
            elif message_encoding == "protobuf":
                from mcap_protobuf.decoder import DecoderFactory as F
            else:
                F = JsonDecoderFactory
            self._made[message_encoding] = F()
        dec = self._made[message_encoding].decoder_for(message_encoding, schema)
        if dec is None:
            raise ValueError(f"no decoder for encoding {message_encoding!r}")
        return dec


# --- message-definition check: is this the standard layout the bulk decoder assumes? ------

_SEP = re.compile(r"^=+\s*$", re.M)
_TIME = [("builtin_interfaces/Time", "stamp"), ("string", "frame_id")]
_STANDARD = {
    "joint": {
        "": [
            ("std_msgs/Header", "header"),
            ("string[]", "name"),
            ("float64[]", "position"),
            ("float64[]", "velocity"),
            ("float64[]", "effort"),
        ],
    },
    "pose": {
        "": [("std_msgs/Header", "header"), ("geometry_msgs/Pose", "pose")],
        "geometry_msgs/Pose": [
            ("geometry_msgs/Point", "position"),
            ("geometry_msgs/Quaternion", "orientation"),
        ],
        "geometry_msgs/Point": [("float64", "x"), ("float64", "y"), ("float64", "z")],
        "geometry_msgs/Quaternion": [
            ("float64", "x"),
            ("float64", "y"),
            ("float64", "z"),
            ("float64", "w"),
        ],
    },
}
_STANDARD["tf"] = {
    "": [("geometry_msgs/TransformStamped[]", "transforms")],
    "geometry_msgs/TransformStamped": [
        ("std_msgs/Header", "header"),
        ("string", "child_frame_id"),
        ("geometry_msgs/Transform", "transform"),
    ],
    "geometry_msgs/Transform": [
        ("geometry_msgs/Vector3", "translation"),
        ("geometry_msgs/Quaternion", "rotation"),
    ],
    "geometry_msgs/Vector3": [("float64", "x"), ("float64", "y"), ("float64", "z")],
    "geometry_msgs/Quaternion": _STANDARD["pose"]["geometry_msgs/Quaternion"],
}
_SHORT = {
    "Header": "std_msgs/Header",
    "Time": "builtin_interfaces/Time",
    "Pose": "geometry_msgs/Pose",
    "Point": "geometry_msgs/Point",
    "Quaternion": "geometry_msgs/Quaternion",
    "TransformStamped": "geometry_msgs/TransformStamped",
    "Transform": "geometry_msgs/Transform",
    "Vector3": "geometry_msgs/Vector3",
}


def _fields(block: str) -> list[tuple[str, str]]:
    out = []
    for line in block.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or line.startswith("MSG:"):
            continue
        parts = line.split()
        if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
            continue  # a constant: occupies no bytes
        ftype = parts[0].replace("/msg/", "/")
        base = ftype[:-2] if ftype.endswith("[]") else ftype
        base = _SHORT.get(base, base)
        out.append((base + ("[]" if ftype.endswith("[]") else ""), parts[1]))
    return out


@functools.lru_cache(maxsize=64)
def is_standard_definition(kind: str, text: str) -> bool:
    """True if a ros2msg definition lays out JointState / PoseStamped the standard way
    (kept for the next file of a fleet recorded with the same definition)."""
    blocks = _SEP.split(text)
    by_name = {"": _fields(blocks[0])}
    for b in blocks[1:]:
        m = re.search(r"^\s*MSG:\s*(\S+)", b, re.M)
        if m:
            by_name[_SHORT.get(m[1].replace("/msg/", "/"), m[1].replace("/msg/", "/"))] = _fields(b)
    want = dict(_STANDARD[kind])
    want["std_msgs/Header"] = _TIME
    want["builtin_interfaces/Time"] = [("int32", "sec"), ("uint32", "nanosec")]
    return all(by_name.get(k) == v for k, v in want.items())


def _stamps_ns(sec, nsec) -> np.ndarray:
    return sec.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64)


class MessageContext:
    """What error messages need: where (file and topic) and the log times."""

    def __init__(self, where: str, log_times: np.ndarray, type_name: str):
        self.where = where
        self.log_times = log_times
        self.type_name = type_name
        self.t_first = int(log_times.min()) if log_times.size else 0

    def at(self, i: int) -> str:
        lt = int(self.log_times[i])
        return f"message at t = {(lt - self.t_first) / 1e9:.3f} s (log time {fmt_ns(lt)})"

    def fail(self, i: int, text: str):
        raise DataError(printable(f"{self.where}: {self.at(i)}: {text}"))

    def undecodable(self, i: int, text: str):
        raise DataError(
            printable(f"{self.where}: {self.at(i)} cannot be decoded as {self.type_name} ({text})")
        )


def extract(
    kind: str,
    message_encoding: str,
    schema,
    log_times: np.ndarray,
    datas: list[bytes],
    joints: tuple[str, ...] | None,
    where: str,
    factories: Factories,
) -> Extracted:
    """Decode the messages of one channel into stamps and a position array.

    Parameters
    ----------
    kind : {'joint', 'pose'}
    message_encoding : str
        ``cdr``, ``protobuf``, ``json`` or ``ros1`` (a ROS 1 bag's messages).
    schema : mcap Schema record (or a ROS bag's, :mod:`dmpctl.io.rosbag`)
    log_times : array of int64, shape (n_msgs,)
    datas : list of bytes, length n_msgs
    joints : tuple of str or None
        Joints to select (joint kind); None: the most frequent joint set
        (:func:`dmpctl.io.jointsets.select`).
    where : str
        ``file:topic`` for error messages.
    """
    if kind == "joint":
        from dmpctl.io.jointsets import select

        groups, ctx, frame = joint_groups(
            message_encoding, schema, log_times, datas, where, factories
        )
        return select(groups, joints, ctx, frame)
    ctx = MessageContext(where, log_times, schema.name)
    if message_encoding == "cdr" and is_standard_definition(kind, _text(schema)):
        return _pose_cdr(datas, ctx)
    msgs = decode_all(message_encoding, schema, datas, ctx, factories)
    get = _GETTERS[(kind, "json" if message_encoding == "json" else schema.name)]
    rows, stamps = [], []
    for i, m in enumerate(msgs):
        try:
            values, stamp = get(m)
            rows.append([float(v) for v in values])
        except FIELD_ERRORS as e:
            ctx.fail(i, f"not a pose ({type(e).__name__}: {e})")
        stamps.append(stamp)
    y = np.array(rows, dtype=float).reshape(len(rows), 7)
    return Extracted(_checked_stamps(stamps, ctx), y, (), frame_id=_frame_id(msgs[0]))


def _frame_id(m) -> str | None:
    """The frame id of a decoded message: ``header.frame_id`` or ``frame_id`` (PoseInFrame)."""
    header = m.get("header") if isinstance(m, dict) else getattr(m, "header", None)
    holder = m if header is None else header
    f = holder.get("frame_id") if isinstance(holder, dict) else getattr(holder, "frame_id", None)
    return f if isinstance(f, str) and f else None


def _cdr_frame_id(data: bytes) -> str | None:
    """The ``header.frame_id`` of a CDR message whose first field is a std_msgs/Header."""
    try:
        frame, _ = cdr_string(data, 12, "<" if data[1] & 1 else ">")
    except (ValueError, struct.error, IndexError):  # UnicodeDecodeError is a ValueError
        return None
    return frame or None


def decode_all(message_encoding: str, schema, datas, ctx: MessageContext, factories) -> list:
    """Every message of ``datas`` decoded (a JSON message must be an object)."""
    try:
        decode = factories.decoder(message_encoding, schema)
    except Exception as e:  # noqa: BLE001 - a corrupt schema can fail in any parser
        raise DataError(
            printable(f"{ctx.where}: cannot parse the {schema.name} schema ({e})")
        ) from None
    msgs = []
    for i, d in enumerate(datas):
        try:
            msgs.append(decode(d))
        except Exception as e:  # noqa: BLE001 - decoders of untrusted bytes raise anything
            ctx.undecodable(i, f"{type(e).__name__}: {e}")
    if message_encoding == "json":
        for i, m in enumerate(msgs):
            if not isinstance(m, dict):
                ctx.fail(i, f"JSON message is a {type(m).__name__}, not an object")
    return msgs


def _checked_stamps(stamps: list, ctx: MessageContext) -> np.ndarray | None:
    """The stamps as int64 ns (None if a message has none); out-of-range ones refused."""
    if any(s is None for s in stamps):
        return None
    if any(abs(s) >= _MAX_NS for s in stamps):
        k = next(i for i, s in enumerate(stamps) if abs(s) >= _MAX_NS)
        ctx.fail(k, "timestamp out of range")
    return np.array(stamps, dtype=np.int64)


def _text(schema) -> str:
    return schema.data.decode("utf-8", "replace")


def joint_groups(message_encoding: str, schema, log_times, datas, where: str, factories):
    """The joint messages of one channel grouped by their names: (groups, context, the
    first message's frame id).

    ``groups``: :class:`dmpctl.io.jointsets.Group` objects (bulk decoded for standard CDR).
    """
    from dmpctl.io.jointsets import Group

    ctx = MessageContext(where, log_times, schema.name)
    if message_encoding == "cdr" and is_standard_definition("joint", _text(schema)):
        bulk = bulk_values(datas, joint_layout, ctx.undecodable)
        groups = [Group(r, lay[3], v, _stamps_ns(sec, ns)) for r, lay, v, sec, ns in bulk]
        return groups, ctx, _cdr_frame_id(datas[0])
    msgs = decode_all(message_encoding, schema, datas, ctx, factories)
    get = _GETTERS[("joint", "json" if message_encoding == "json" else schema.name)]
    by_layout: dict[tuple, list] = {}
    for i, m in enumerate(msgs):
        try:
            names, positions, stamp = get(m)
            names = tuple(str(n) for n in names)
            positions = [float(p) for p in positions]
        except FIELD_ERRORS as e:
            ctx.fail(i, f"not a joint state ({type(e).__name__}: {e})")
        by_layout.setdefault((names, len(positions)), []).append((i, positions, stamp))
    groups = []
    for (names, n_pos), items in by_layout.items():
        rows = np.array([i for i, _, _ in items], dtype=np.intp)
        values = np.array([p for _, p, _ in items], dtype=float).reshape(len(items), n_pos)
        stamps = [s for _, _, s in items]
        if any(s is not None and abs(s) >= _MAX_NS for s in stamps):
            k = next(i for i, _, s in items if s is not None and abs(s) >= _MAX_NS)
            ctx.fail(k, "timestamp out of range")
        st = None if any(s is None for s in stamps) else np.array(stamps, dtype=np.int64)
        groups.append(Group(rows, names, values, st))
    return groups, ctx, _frame_id(msgs[0])


def _pose_cdr(datas, ctx: MessageContext) -> Extracted:
    y = np.empty((len(datas), 7))
    stamps = np.empty(len(datas), dtype=np.int64)
    for rows, _, values, sec, nsec in bulk_values(datas, pose_layout, ctx.undecodable):
        y[rows] = values[:, [0, 1, 2, 6, 3, 4, 5]]  # x y z | qx qy qz qw -> qw first
        stamps[rows] = _stamps_ns(sec, nsec)
    return Extracted(stamps, y, (), frame_id=_cdr_frame_id(datas[0]))


# --- field getters per (kind, type): return (names, positions, stamp) or (values, stamp) ----


def _ros_stamp(m) -> int:
    s = m.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _proto_stamp(m) -> int | None:
    if not m.HasField("timestamp"):
        return None
    return int(m.timestamp.seconds) * 1_000_000_000 + int(m.timestamp.nanos)


def _pose_values(p) -> list:
    return [
        p.position.x,
        p.position.y,
        p.position.z,
        p.orientation.w,
        p.orientation.x,
        p.orientation.y,
        p.orientation.z,
    ]


def _one_pose(poses):
    if len(poses) != 1:
        raise ValueError(f"holds {len(poses)} poses; a pose demonstration needs one a message")
    return poses[0]


def _proto_joints(m):
    for j in m.joints:
        if not j.HasField("position"):
            raise ValueError(f"joint {j.name!r} has no position")
    return [j.name for j in m.joints], [j.position for j in m.joints], _proto_stamp(m)


def json_stamp(m: dict) -> int | None:
    s = m.get("header", {}).get("stamp") if isinstance(m.get("header"), dict) else None
    if s is None:
        s = m.get("timestamp")
    if s is None:
        return None
    if isinstance(s, bool):
        raise TypeError("timestamp is a boolean")
    if isinstance(s, int | float):
        if not math.isfinite(s):
            raise ValueError("timestamp is not finite")
        return round(s * 1e9)  # a bare number: seconds
    sec = s["sec"] if "sec" in s else s["seconds"]
    nsec = next((s[k] for k in ("nanosec", "nsec", "nanos") if k in s), 0)
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (sec, nsec)):
        raise TypeError("timestamp fields must be integers")
    return sec * 1_000_000_000 + nsec


def _json_pose_values(m: dict) -> list:
    p = _one_pose(_json_list(m["poses"])) if "poses" in m else m["pose"]
    pos, q = p["position"], p["orientation"]
    vals = [pos["x"], pos["y"], pos["z"], q["w"], q["x"], q["y"], q["z"]]
    return [json_number(v) for v in vals]


def json_number(v):
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise TypeError(f"{v!r} is not a number")
    return v


def _json_list(v) -> list:
    if not isinstance(v, list):
        raise TypeError(f"expected a list, got {type(v).__name__}")
    return v


def _json_joints(m: dict):
    if "joints" in m:  # foxglove.JointStates shape
        js = _json_list(m["joints"])
        names = [j["name"] for j in js]
        pos = [json_number(j["position"]) for j in js]
    else:  # sensor_msgs/JointState shape
        names = _json_list(m["name"])
        pos = [json_number(p) for p in _json_list(m["position"])]
    if not all(isinstance(n, str) for n in names):
        raise TypeError("joint names must be strings")
    return names, pos, json_stamp(m)


_GETTERS = {
    ("joint", "sensor_msgs/msg/JointState"): lambda m: (m.name, m.position, _ros_stamp(m)),
    ("joint", "sensor_msgs/JointState"): lambda m: (m.name, m.position, _ros_stamp(m)),
    ("pose", "geometry_msgs/msg/PoseStamped"): lambda m: (_pose_values(m.pose), _ros_stamp(m)),
    ("pose", "geometry_msgs/PoseStamped"): lambda m: (_pose_values(m.pose), _ros_stamp(m)),
    ("joint", "foxglove.JointStates"): _proto_joints,
    ("pose", "foxglove.PoseInFrame"): lambda m: (_pose_values(m.pose), _proto_stamp(m)),
    ("pose", "foxglove.PosesInFrame"): lambda m: (
        _pose_values(_one_pose(m.poses)),
        _proto_stamp(m),
    ),
    ("joint", "json"): _json_joints,
    ("pose", "json"): lambda m: (_json_pose_values(m), json_stamp(m)),
}
