"""Turn the messages of one MCAP channel into arrays: stamps and positions.

Readable message types (``kind`` is ``joint`` or ``pose``):

=================================  ===========  =====================================
schema name                        encoding     kind
=================================  ===========  =====================================
``sensor_msgs/msg/JointState``     cdr, json    joint (positions, selected by name)
``geometry_msgs/msg/PoseStamped``  cdr, json    pose (x y z qw qx qy qz)
``foxglove.JointStates``           protobuf,    joint (``joints[].name/.position``)
                                   json
``foxglove.PoseInFrame``           protobuf,    pose
                                   json
=================================  ===========  =====================================

ROS 1 style names (``sensor_msgs/JointState``) are accepted as aliases. CDR JointState and
PoseStamped messages with the standard definition are decoded in bulk with numpy (messages
whose bytes before the positions are identical share one layout), because mcap-ros2's
per-message decoder costs about 15 us a message; anything else goes through the decoder
factories of mcap-ros2 / mcap-protobuf, created fresh for every file (they cache decoders by
schema id, which is per file).

This module is imported only when an MCAP file is read.
"""

from __future__ import annotations

import json
import math
import re
import struct
from collections.abc import Callable, Iterable

import numpy as np

from dmpctl.errors import DataError
from dmpctl.io.common import fmt_ns, printable

ROS2_TYPES = {
    "sensor_msgs/msg/JointState": "joint",
    "sensor_msgs/JointState": "joint",
    "geometry_msgs/msg/PoseStamped": "pose",
    "geometry_msgs/PoseStamped": "pose",
}
PROTO_TYPES = {"foxglove.JointStates": "joint", "foxglove.PoseInFrame": "pose"}
READABLE = "sensor_msgs/msg/JointState, geometry_msgs/msg/PoseStamped (cdr or json), " + (
    "foxglove.JointStates, foxglove.PoseInFrame (protobuf or json)"
)
_FIELD_ERRORS = (KeyError, TypeError, ValueError, AttributeError, OverflowError, IndexError)
_MAX_NS = 2**62  # stamps beyond this do not fit int64 arithmetic (and are garbage anyway)
#: Distinct byte layouts tried in bulk per message length before decoding one by one.
MAX_LAYOUTS = 32


def channel_kind(message_encoding: str, schema_name: str, schema_encoding: str) -> str | None:
    """``joint``, ``pose`` or None (a type dmpctl cannot read)."""
    if message_encoding == "cdr" and schema_encoding == "ros2msg":
        return ROS2_TYPES.get(schema_name)
    if message_encoding == "protobuf" and schema_encoding == "protobuf":
        return PROTO_TYPES.get(schema_name)
    if message_encoding == "json":
        return ROS2_TYPES.get(schema_name) or PROTO_TYPES.get(schema_name)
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


class Extracted:
    """One channel as arrays, in file order.

    Attributes
    ----------
    stamps : array of int64, shape (n_msgs,), or None
        Header stamps in ns; None when the type or the messages carry none.
    y : array, shape (n_msgs, n_dims)
    names : tuple of str
    frame_id : str or None
        The first message's (in file order) frame id; None when it has none or it is empty.
    """

    def __init__(self, stamps, y, names, frame_id: str | None = None):
        self.stamps = stamps
        self.y = y
        self.names = tuple(names)
        self.frame_id = frame_id or None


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
_SHORT = {
    "Header": "std_msgs/Header",
    "Time": "builtin_interfaces/Time",
    "Pose": "geometry_msgs/Pose",
    "Point": "geometry_msgs/Point",
    "Quaternion": "geometry_msgs/Quaternion",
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


def is_standard_definition(kind: str, text: str) -> bool:
    """True if a ros2msg definition lays out JointState / PoseStamped the standard way."""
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


# --- bulk CDR decoding ----------------------------------------------------------------------


def _align(off: int, n: int) -> int:
    # CDR aligns relative to the end of the 4-byte encapsulation header
    return off + (-(off - 4)) % n


def _cdr_string(data: bytes, off: int, e: str) -> tuple[str, int]:
    off = _align(off, 4)
    (n,) = struct.unpack_from(e + "I", data, off)
    off += 4
    if off + n > len(data):
        raise ValueError("string runs past the end of the message")
    s = data[off : off + n - 1].decode("utf-8") if n > 1 else ""
    return s, off + n


def joint_layout(data: bytes) -> tuple[str, int, int, tuple[str, ...]]:
    """(endianness, offset of positions, number of positions, joint names) of a CDR message."""
    e = "<" if data[1] & 1 else ">"
    _, off = _cdr_string(data, 12, e)  # frame_id
    off = _align(off, 4)
    (count,) = struct.unpack_from(e + "I", data, off)
    if count > len(data):
        raise ValueError("name count larger than the message")
    off += 4
    names = []
    for _ in range(count):
        s, off = _cdr_string(data, off, e)
        names.append(s)
    off = _align(off, 4)
    (npos,) = struct.unpack_from(e + "I", data, off)
    off = _align(off + 4, 8)
    if off + 8 * npos > len(data):
        raise ValueError("positions run past the end of the message")
    return e, off, npos, tuple(names)


def pose_layout(data: bytes) -> tuple[str, int, int, tuple[str, ...]]:
    """(endianness, offset of the 7 pose values, 7, ()) of a CDR PoseStamped."""
    e = "<" if data[1] & 1 else ">"
    _, off = _cdr_string(data, 12, e)
    off = _align(off, 8)
    if off + 56 > len(data):
        raise ValueError("pose runs past the end of the message")
    return e, off, 7, ()


def _bulk(datas: list[bytes], layout_fn, on_error) -> Iterable[tuple]:
    """Group messages by identical layout bytes; yield (indices, layout, values, sec, nsec).

    ``values`` has shape (len(indices), n_values). The stamp sits at bytes 4..12 of every
    CDR message with a std_msgs/Header first.
    """
    lengths = np.fromiter(map(len, datas), dtype=np.int64, count=len(datas))
    for length in np.unique(lengths):
        gi = np.flatnonzero(lengths == length)
        if length < 16:
            on_error(int(gi[0]), "message is too short")
        buf = np.frombuffer(b"".join([datas[i] for i in gi]), np.uint8).reshape(gi.size, length)
        rest = np.arange(gi.size)
        tries = 0
        while rest.size:
            r0 = int(rest[0])
            if tries >= MAX_LAYOUTS:
                # Too many distinct layouts (e.g. names shuffled in every message): one by one
                for r in rest:
                    yield _one(datas, int(gi[r]), layout_fn, on_error)
                break
            tries += 1
            try:
                layout = layout_fn(datas[gi[r0]])
            except (ValueError, struct.error, IndexError) as ex:
                on_error(int(gi[r0]), str(ex))
            e, off, n = layout[0], layout[1], layout[2]
            match = (buf[rest, 0:4] == buf[r0, 0:4]).all(axis=1)
            match &= (buf[rest, 12:off] == buf[r0, 12:off]).all(axis=1)
            rows = rest[match]
            sub = buf[rows]
            values = sub[:, off : off + 8 * n].copy().view(e + "f8")
            sec = sub[:, 4:8].copy().view(e + "i4")[:, 0]
            nsec = sub[:, 8:12].copy().view(e + "u4")[:, 0]
            yield gi[rows], layout, values, sec, nsec
            rest = rest[~match]


def _one(datas, i, layout_fn, on_error):
    try:
        layout = layout_fn(datas[i])
        e, off, n = layout[0], layout[1], layout[2]
        values = np.array(struct.unpack_from(f"{e}{n}d", datas[i], off), dtype=float)[None, :]
        sec, nsec = struct.unpack_from(e + "iI", datas[i], 4)
    except (ValueError, struct.error, IndexError) as ex:
        on_error(i, str(ex))
    return np.array([i]), layout, values, np.array([sec]), np.array([nsec])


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


class _JointMap:
    """Maps each message's (names, positions) onto the selected joints, by name."""

    def __init__(self, ctx: MessageContext, joints: tuple[str, ...] | None):
        self.ctx = ctx
        self.joints = joints
        self._cache: dict[tuple[str, ...], np.ndarray] = {}

    def index(self, names: tuple[str, ...], n_pos: int, i: int) -> np.ndarray:
        idx = self._cache.get(names)
        if idx is not None and n_pos >= len(names):
            return idx
        if self.joints is None:
            if len(set(names)) != len(names):
                dup = next(n for n in names if names.count(n) > 1)
                self.ctx.fail(i, f"duplicate joint name {dup!r}")
            if not names:
                self.ctx.fail(i, "no joint names")
            self.joints = names  # default: every joint of the first message, in its order
        if n_pos < len(names):
            self.ctx.fail(i, f"{len(names)} joint names but {n_pos} positions")
        pos = {}
        for k, n in enumerate(names):
            if n in pos and n in self.joints:
                self.ctx.fail(i, f"duplicate joint name {n!r}")
            pos.setdefault(n, k)
        missing = [j for j in self.joints if j not in pos]
        if missing:
            has = ", ".join(names) or "none"
            self.ctx.fail(i, f"no joint {', '.join(repr(m) for m in missing)} (message has: {has})")
        idx = np.array([pos[j] for j in self.joints], dtype=np.intp)
        self._cache[names] = idx
        return idx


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
        ``cdr``, ``protobuf`` or ``json``.
    schema : mcap Schema record
    log_times : array of int64, shape (n_msgs,)
    datas : list of bytes, length n_msgs
    joints : tuple of str or None
        Joints to select (joint kind); None: those of the first message.
    where : str
        ``file:topic`` for error messages.
    """
    ctx = MessageContext(where, log_times, schema.name)
    text = schema.data.decode("utf-8", "replace")
    if message_encoding == "cdr" and is_standard_definition(kind, text):
        if kind == "joint":
            return _joint_cdr(datas, ctx, joints)
        return _pose_cdr(datas, ctx)
    try:
        decode = factories.decoder(message_encoding, schema)
    except Exception as e:  # noqa: BLE001 - a corrupt schema can fail in any parser
        raise DataError(
            printable(f"{where}: cannot parse the {schema.name} schema ({e})")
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
    get = _GETTERS[(kind, "json" if message_encoding == "json" else schema.name)]
    if kind == "joint":
        jm = _JointMap(ctx, joints)
        rows, stamps = [], []
        for i, m in enumerate(msgs):
            try:
                names, positions, stamp = get(m)
                names = tuple(str(n) for n in names)
                positions = [float(p) for p in positions]
            except _FIELD_ERRORS as e:
                ctx.fail(i, f"not a joint state ({type(e).__name__}: {e})")
            idx = jm.index(names, len(positions), i)
            rows.append([positions[k] for k in idx])
            stamps.append(stamp)
        y = np.array(rows, dtype=float).reshape(len(rows), len(jm.joints or ()))
        names_out = jm.joints or ()
    else:
        rows, stamps = [], []
        for i, m in enumerate(msgs):
            try:
                values, stamp = get(m)
                rows.append([float(v) for v in values])
            except _FIELD_ERRORS as e:
                ctx.fail(i, f"not a pose ({type(e).__name__}: {e})")
            stamps.append(stamp)
        y = np.array(rows, dtype=float).reshape(len(rows), 7)
        names_out = ()
    st = None
    if not any(s is None for s in stamps):
        if any(abs(s) >= _MAX_NS for s in stamps):
            k = next(i for i, s in enumerate(stamps) if abs(s) >= _MAX_NS)
            ctx.fail(k, "timestamp out of range")
        st = np.array(stamps, dtype=np.int64)
    return Extracted(st, y, names_out, _frame_id(msgs[0]))


def _frame_id(m) -> str | None:
    """The frame id of a decoded message: ``header.frame_id`` or ``frame_id`` (PoseInFrame)."""
    header = m.get("header") if isinstance(m, dict) else getattr(m, "header", None)
    holder = m if header is None else header
    f = holder.get("frame_id") if isinstance(holder, dict) else getattr(holder, "frame_id", None)
    return f if isinstance(f, str) and f else None


def _cdr_frame_id(data: bytes) -> str | None:
    """The ``header.frame_id`` of a CDR message whose first field is a std_msgs/Header."""
    try:
        frame, _ = _cdr_string(data, 12, "<" if data[1] & 1 else ">")
    except (ValueError, struct.error, IndexError):  # UnicodeDecodeError is a ValueError
        return None
    return frame or None


def _joint_cdr(datas, ctx: MessageContext, joints) -> Extracted:
    jm = _JointMap(ctx, joints)
    # the first message decides the default joint order
    try:
        _, _, npos, names0 = joint_layout(datas[0])
    except (ValueError, struct.error, IndexError) as ex:
        ctx.undecodable(0, str(ex))
    jm.index(names0, npos, 0)
    y = np.empty((len(datas), len(jm.joints)))
    stamps = np.empty(len(datas), dtype=np.int64)
    for rows, layout, values, sec, nsec in _bulk(datas, joint_layout, ctx.undecodable):
        first = int(rows[np.argmin(ctx.log_times[rows])])
        idx = jm.index(layout[3], layout[2], first)
        y[rows] = values[:, idx]
        stamps[rows] = _stamps_ns(sec, nsec)
    return Extracted(stamps, y, jm.joints, _cdr_frame_id(datas[0]))


def _pose_cdr(datas, ctx: MessageContext) -> Extracted:
    y = np.empty((len(datas), 7))
    stamps = np.empty(len(datas), dtype=np.int64)
    for rows, _, values, sec, nsec in _bulk(datas, pose_layout, ctx.undecodable):
        y[rows] = values[:, [0, 1, 2, 6, 3, 4, 5]]  # x y z | qx qy qz qw -> qw first
        stamps[rows] = _stamps_ns(sec, nsec)
    return Extracted(stamps, y, (), _cdr_frame_id(datas[0]))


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


def _proto_joints(m):
    for j in m.joints:
        if not j.HasField("position"):
            raise ValueError(f"joint {j.name!r} has no position")
    return [j.name for j in m.joints], [j.position for j in m.joints], _proto_stamp(m)


def _json_stamp(m: dict) -> int | None:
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
    p = m["pose"]
    pos, q = p["position"], p["orientation"]
    vals = [pos["x"], pos["y"], pos["z"], q["w"], q["x"], q["y"], q["z"]]
    return [_json_number(v) for v in vals]


def _json_number(v):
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
        pos = [_json_number(j["position"]) for j in js]
    else:  # sensor_msgs/JointState shape
        names = _json_list(m["name"])
        pos = [_json_number(p) for p in _json_list(m["position"])]
    if not all(isinstance(n, str) for n in names):
        raise TypeError("joint names must be strings")
    return names, pos, _json_stamp(m)


_GETTERS = {
    ("joint", "sensor_msgs/msg/JointState"): lambda m: (m.name, m.position, _ros_stamp(m)),
    ("joint", "sensor_msgs/JointState"): lambda m: (m.name, m.position, _ros_stamp(m)),
    ("pose", "geometry_msgs/msg/PoseStamped"): lambda m: (_pose_values(m.pose), _ros_stamp(m)),
    ("pose", "geometry_msgs/PoseStamped"): lambda m: (_pose_values(m.pose), _ros_stamp(m)),
    ("joint", "foxglove.JointStates"): _proto_joints,
    ("pose", "foxglove.PoseInFrame"): lambda m: (_pose_values(m.pose), _proto_stamp(m)),
    ("joint", "json"): _json_joints,
    ("pose", "json"): lambda m: (_json_pose_values(m), _json_stamp(m)),
}
