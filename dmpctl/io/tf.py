"""The pose of one TF frame in another, from a recording's tree of frames.

ROS 2 publishes its frames as ``tf2_msgs/msg/TFMessage`` on ``/tf`` (moving links) and
``/tf_static`` (fixed ones); Foxglove as ``foxglove.FrameTransform`` or
``foxglove.FrameTransforms``. Each transform (``parent -> child``) is the pose of the child
frame in its parent, ``parent_T_child``; a topic whose name ends in ``tf_static`` holds
static links, and so is a link with one transform only.

The pose of ``frame`` in ``base`` is the chain of links between them composed at each
sample time, ``base_T_frame(t) = prod_i parent_T_child_i(t)`` (links walked against their
direction are inverted). pytransform3d's :class:`TemporalTransformManager` keeps the tree
and composes the chain; each moving link is interpolated by :class:`LinearSlerpTransform`
(translation linear, rotation slerp, as tf2 does; pytransform3d's own time series
interpolates along a screw instead), each static link is one matrix. The sample times are
those of the chain's slowest moving link (fewest transforms per second) inside the time
every moving link covers, or a uniform grid of step ``dt``: nothing is extrapolated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.errors import DataError
from dmpctl.io.common import printable

#: Topic names that end with this hold static links.
STATIC_SUFFIX = "tf_static"


def _make_interpolator():
    from pytransform3d.batch_rotations import (
        axis_angles_from_quaternions,
        batch_concatenate_quaternions,
        batch_q_conj,
        matrices_from_compact_axis_angles,
        matrices_from_quaternions,
    )
    from pytransform3d.transform_manager import TimeVaryingTransform

    class LinearSlerpTransform(TimeVaryingTransform):
        """A moving link: samples ``pqs`` (x y z qw qx qy qz) at increasing ``time``.

        Between samples k and k + 1, ``u = (t - t_k) / (t_{k+1} - t_k)``,
        ``p(t) = (1 - u) p_k + u p_{k+1}`` and ``q(t) = slerp(q_k, q_{k+1}, u) =
        q_k (q_k^-1 q_{k+1})^u`` on the shorter arc, for all query times at once with
        pytransform3d's batch rotations (its ``quaternion_slerp_batch`` takes one pair of
        samples a call). A time outside ``[time[0], time[-1]]`` is a ValueError: never
        extrapolated.
        """

        def __init__(self, time: np.ndarray, pqs: np.ndarray):
            self.time = np.asarray(time, dtype=float)
            self._pqs = np.array(pqs, dtype=float)

        def as_matrix(self, query_time):
            shape = np.shape(query_time)
            t = np.atleast_1d(np.asarray(query_time, dtype=float)).ravel()
            if (t < self.time[0]).any() or (t > self.time[-1]).any():
                raise ValueError("query time outside the samples of a moving link")
            k = np.clip(np.searchsorted(self.time, t, side="right") - 1, 0, self.time.size - 2)
            u = (t - self.time[k]) / (self.time[k + 1] - self.time[k])
            p0, p1 = self._pqs[k], self._pqs[k + 1]
            q0, q1 = p0[:, 3:], p1[:, 3:]
            q1 = np.where((np.sum(q0 * q1, axis=1) < 0)[:, None], -q1, q1)  # shorter arc
            step = axis_angles_from_quaternions(batch_concatenate_quaternions(batch_q_conj(q0), q1))
            compact = step[:, :3] * (u * step[:, 3])[:, None]
            out = np.tile(np.eye(4), (t.size, 1, 1))
            out[:, :3, :3] = matrices_from_quaternions(q0) @ matrices_from_compact_axis_angles(
                compact
            )
            out[:, :3, 3] = (1.0 - u)[:, None] * p0[:, :3] + u[:, None] * p1[:, :3]
            return out.reshape(*shape, 4, 4)

        def check_transforms(self):
            q = self._pqs[:, 3:]
            self._pqs[:, 3:] = q / np.linalg.norm(q, axis=1, keepdims=True)
            return self

    return LinearSlerpTransform


@dataclass(frozen=True)
class Link:
    """One edge of the tree: the transforms ``parent_T_child`` at times ``ns``.

    ``ns`` shape (n,) int64, increasing; ``pq`` shape (n, 7): x y z qw qx qy qz.
    """

    parent: str
    child: str
    static: bool
    topic: str
    ns: np.ndarray
    pq: np.ndarray

    @property
    def moving(self) -> bool:
        return not self.static and self.ns.size > 1

    @property
    def rate_hz(self) -> float | None:
        span = (int(self.ns[-1]) - int(self.ns[0])) / 1e9
        return (self.ns.size - 1) / span if self.moving and span > 0 else None

    def describe(self) -> dict:
        return {
            "parent": self.parent,
            "child": self.child,
            "static": not self.moving,
            "transforms": int(self.ns.size),
            "rate_hz": self.rate_hz,
            "topic": self.topic,
        }


# --- decoding: every transform of a message as (parent, child, stamp, x y z qw qx qy qz) ----


def _ros_transform(t) -> tuple:
    s, tr, r = t.header.stamp, t.transform.translation, t.transform.rotation
    stamp = int(s.sec) * 1_000_000_000 + int(s.nanosec)
    return t.header.frame_id, t.child_frame_id, stamp, [tr.x, tr.y, tr.z, r.w, r.x, r.y, r.z]


def _fox_transform(t) -> tuple:
    stamp = None
    if t.HasField("timestamp"):
        stamp = int(t.timestamp.seconds) * 1_000_000_000 + int(t.timestamp.nanos)
    tr, r = t.translation, t.rotation
    return t.parent_frame_id, t.child_frame_id, stamp, [tr.x, tr.y, tr.z, r.w, r.x, r.y, r.z]


def _json_transform(t: dict) -> tuple:
    from dmpctl.io.msgdecode import json_number, json_stamp

    if "transform" in t:  # geometry_msgs/TransformStamped
        parent, child = t["header"]["frame_id"], t["child_frame_id"]
        tr, r = t["transform"]["translation"], t["transform"]["rotation"]
    else:  # foxglove.FrameTransform
        parent, child = t["parent_frame_id"], t["child_frame_id"]
        tr, r = t["translation"], t["rotation"]
    if not (isinstance(parent, str) and isinstance(child, str)):
        raise TypeError("frame ids must be strings")
    values = [tr["x"], tr["y"], tr["z"], r["w"], r["x"], r["y"], r["z"]]
    return parent, child, json_stamp(t), [json_number(v) for v in values]


def transforms_of(type_name: str, encoding: str, m) -> list[tuple]:
    """The transforms of one decoded message of type ``type_name``."""
    if encoding == "json":
        items = m["transforms"] if "transforms" in m else [m]
        if not isinstance(items, list):
            raise TypeError("transforms must be a list")
        return [_json_transform(t) for t in items]
    if type_name.startswith("tf2_msgs/"):
        return [_ros_transform(t) for t in m.transforms]
    if type_name == "foxglove.FrameTransforms":
        return [_fox_transform(t) for t in m.transforms]
    return [_fox_transform(m)]


def tf_channels(sc, topic: str | None = None) -> list:
    """The TF channels of a scan (with ``topic``: that one and the static ones)."""
    from dmpctl.io.topics import channel_kind_of, wanted_topics

    wanted = wanted_topics(topic)
    return [
        ch
        for ch in sc.channels.values()
        if channel_kind_of(sc.schemas, ch) == "tf"
        and (wanted is None or ch.topic in wanted or _is_static(ch.topic))
    ]


def _is_static(topic: str) -> bool:
    return topic.rstrip("/").endswith(STATIC_SUFFIX)


def _raw_transforms(rec, channels, time_source: str) -> tuple[dict, bool]:
    """(parent, child) -> [(ns, pq, channel, message index)], and whether header stamps were
    used (``pq``: a list of 7 floats, checked in :func:`_check_values`)."""
    from dmpctl.io.msgdecode import MessageContext
    from dmpctl.io.topics import warn_if_damaged

    sc, out, used_header = rec.scan, {}, False
    for ch in channels:
        schema = sc.schemas[ch.schema_id]
        lt = np.array(sc.log_times.get(ch.id, []), dtype=np.int64)
        datas = sc.datas.get(ch.id, [])
        warn_if_damaged(rec, ch.topic, len(datas))
        ctx = MessageContext(f"{rec.name}:{printable(ch.topic)}", lt, schema.name)
        for i, items in enumerate(_decoded(rec, ch, schema, datas, ctx)):
            for parent, child, stamp, pq in items:
                header = time_source == "header" and bool(stamp)
                used_header |= header
                key = (str(parent).lstrip("/"), str(child).lstrip("/"))
                ns = int(stamp) if header else int(lt[i])
                out.setdefault(key, []).append((ns, pq, (ctx, ch), i))
    return out, used_header


def tf_transforms(data: bytes) -> list[tuple]:
    """The transforms of one CDR TFMessage with the standard definition:
    [(parent, child, stamp ns, [x, y, z, qw, qx, qy, qz])], read with struct (rosbags' and
    mcap-ros2's decoders build an object a field, ten times slower)."""
    import struct

    from dmpctl.io.cdr import align, cdr_string

    e = "<" if data[1] & 1 else ">"
    (count,) = struct.unpack_from(e + "I", data, 4)
    if 64 * count > len(data):
        raise ValueError("transform count larger than the message")
    off, out = 8, []
    head, values = struct.Struct(e + "iI"), struct.Struct(e + "7d")
    for _ in range(count):
        off = align(off, 4)
        sec, nsec = head.unpack_from(data, off)
        parent, off = cdr_string(data, off + 8, e)
        child, off = cdr_string(data, off, e)
        off = align(off, 8)
        x, y, z, qx, qy, qz, qw = values.unpack_from(data, off)
        off += 56
        out.append((parent, child, sec * 1_000_000_000 + nsec, [x, y, z, qw, qx, qy, qz]))
    return out


def _decoded(rec, ch, schema, datas: list[bytes], ctx):
    """Each message's transforms: standard CDR TFMessages in bulk, others decoded."""
    import struct

    from dmpctl.io.msgdecode import FIELD_ERRORS, decode_all, is_standard_definition

    text = schema.data.decode("utf-8", "replace")
    if ch.message_encoding == "cdr" and is_standard_definition("tf", text):
        for i, d in enumerate(datas):
            try:
                yield tf_transforms(d)
            except (ValueError, struct.error, IndexError) as e:
                ctx.undecodable(i, str(e))
        return
    for i, m in enumerate(decode_all(ch.message_encoding, schema, datas, ctx, rec.factories)):
        try:
            items = transforms_of(schema.name, ch.message_encoding, m)
            yield [(p, c, s, [float(v) for v in pq]) for p, c, s, pq in items]
        except FIELD_ERRORS as e:
            ctx.fail(i, f"not a transform ({type(e).__name__}: {e})")


def _check_values(key: tuple[str, str], pq: np.ndarray, items: list) -> None:
    """A NaN or inf value or a zero quaternion fails, naming the first message with one."""
    bad_value = ~np.isfinite(pq).all(axis=1)
    zero = np.linalg.norm(np.where(np.isfinite(pq), pq, 1.0)[:, 3:], axis=1) < 1e-9
    for bad, text in (
        (bad_value, "a value is NaN or inf"),
        (zero, "the rotation quaternion is zero"),
    ):
        if bad.any():
            _, _, (ctx, _), i = items[int(np.argmax(bad))]
            ctx.fail(i, f"transform {key[0]} -> {key[1]}: {text}")


def links_of(rec, channels, time_source: str = "header", dedupe: bool = False):
    """Every link of the tree the TF ``channels`` of ``rec`` carry, by child frame.

    Returns
    -------
    links : dict of child frame -> Link
    used : str
        ``header`` when header stamps were used, else ``log``.
    """
    from dmpctl.io.series import sort_unique

    raw, used_header = _raw_transforms(rec, channels, time_source)
    links: dict[str, Link] = {}
    for (parent, child), items in raw.items():
        if child in links:
            raise DataError(
                f"{rec.name}: TF frame {child!r} has two parents, "
                f"{links[child].parent!r} and {parent!r}"
            )
        ns = np.array([t for t, *_ in items], dtype=np.int64)
        pq = np.array([p for _, p, _, _ in items], dtype=float)
        _check_values((parent, child), pq, items)
        topic = items[0][2][1].topic
        static = any(_is_static(ch.topic) for _, _, (_, ch), _ in items)
        if static:  # the latest value of a static link holds
            k = int(np.argmax(ns))
            ns, pq = ns[k : k + 1], pq[k : k + 1]
        else:
            where = f"{rec.name}:{printable(topic)} ({parent} -> {child})"
            ns, pq, _ = sort_unique(where, ns, pq, "its", dedupe)
        links[child] = Link(parent, child, static, topic, ns, pq)
    return links, "header" if used_header else "log"


def chain(links: dict[str, Link], frame: str, base: str | None, name: str):
    """(base, the links from ``base`` up to the common ancestor, those from ``frame`` up).

    ``base`` None: the root of ``frame``'s tree. A missing frame or no path between them
    is one error listing the frames, as ``tf2_echo`` does.
    """
    frames = sorted({lk.parent for lk in links.values()} | set(links))

    def up(f: str) -> list[str]:
        path = [f]
        while path[-1] in links:
            path.append(links[path[-1]].parent)
            if path[-1] in path[:-1]:
                raise DataError(f"{name}: TF frames form a loop: {' -> '.join(path)}")
        return path

    up_frame = up(frame) if frame in frames else []
    base = up_frame[-1] if base is None and up_frame else base
    up_base = up(base) if base in frames else []
    common = next((f for f in up_frame if f in up_base), None)
    if common is None:
        listing = ", ".join(frames) or "none"
        if base is None:
            raise DataError(f"{name}: no frame {frame}; frames: {listing}")
        raise DataError(f"{name}: no path from {base} to {frame}; frames: {listing}")
    to_common = lambda path: [links[f] for f in path[: path.index(common)]]  # noqa: E731
    return base, to_common(up_base), to_common(up_frame)


def _time_base(moving: list[Link], dt: float | None, gap: float, where: str):
    """The sample times (int64 ns) and what they are (a link, or the dt grid).

    The slowest moving link's stamps where every moving link is published, or a grid of
    step ``dt`` over each stretch of them without a gap over ``gap`` s. Each moving link
    must cover the times (:func:`~dmpctl.io.series.check_cover`, gaps of more than
    :data:`~dmpctl.io.jointsets.GAP_FACTOR` of its median interval).
    """
    from dmpctl.io.jointsets import GAP_FACTOR
    from dmpctl.io.series import check_cover

    lo = max(int(lk.ns[0]) for lk in moving)
    hi = min(int(lk.ns[-1]) for lk in moving)
    if lo >= hi:
        raise DataError(f"{where}: the moving links of the chain are never published together")
    slowest = min(moving, key=lambda lk: lk.rate_hz or np.inf)
    ns = slowest.ns[(slowest.ns >= lo) & (slowest.ns <= hi)]
    stretches = np.split(ns, np.flatnonzero(np.diff(ns) > gap * 1e9) + 1)
    for lk in moving:
        thr = GAP_FACTOR * float(np.median(np.diff(lk.ns)))
        for seg in stretches:
            inside = lk.ns[(lk.ns >= seg[0] - thr) & (lk.ns <= seg[-1] + thr)]
            what = f"TF link {lk.parent} -> {lk.child}"
            check_cover(where, what, inside, seg, thr, int(ns[0]), "the chain's time base has")
    if dt is None:
        return ns, f"{slowest.parent} -> {slowest.child}"
    step = round(dt * 1e9)
    grids = [a[0] + step * np.arange((a[-1] - a[0]) // step + 1, dtype=np.int64) for a in stretches]
    return np.concatenate(grids), f"dt {dt:g} s"


def frame_poses(links: list[Link], frame: str, base: str, request, where: str):
    """``base_T_frame`` at the chain's sample times: (ns shape (n,), pq shape (n, 7), label).

    ``links``: the chain's links (from :func:`chain`); composed by pytransform3d. The times
    (:func:`_time_base`) from ``request.dt`` and ``request.split_gap``.
    """
    from pytransform3d.trajectories import pqs_from_transforms
    from pytransform3d.transform_manager import StaticTransform, TemporalTransformManager
    from pytransform3d.transformations import transform_from_pq

    moving = [lk for lk in links if lk.moving]
    if not moving:
        raise DataError(f"{where}: nothing moves: every link from {base} to {frame} is static")
    ns, label = _time_base(moving, request.dt, request.split_gap, where)
    t0 = int(ns[0])
    interpolator = _make_interpolator()
    tm = TemporalTransformManager()
    for lk in links:
        if lk.moving:
            t = (lk.ns - t0) / 1e9
            tm.add_transform(lk.child, lk.parent, interpolator(t, lk.pq))
        else:
            tm.add_transform(lk.child, lk.parent, StaticTransform(transform_from_pq(lk.pq[0])))
    base_T_frame = tm.get_transform_at_time(frame, base, (ns - t0) / 1e9)
    return ns, pqs_from_transforms(base_T_frame.reshape(-1, 4, 4)), label


def read_frame(rec, request):
    """The demonstrations of ``request.frame``'s pose in ``request.base`` (topics pipeline)."""
    from dmpctl.io.series import make_demos, split
    from dmpctl.io.topics import recording_meta, topic_list

    channels = tf_channels(rec.scan, request.topic)
    if not channels:
        raise DataError(
            f"{rec.name}: no TF topic (tf2_msgs/msg/TFMessage, foxglove.FrameTransform(s)); "
            f"topics: {topic_list(rec.scan)}"
        )
    links, used = links_of(rec, channels, request.time_source, request.dedupe)
    base, from_base, from_frame = chain(links, request.frame, request.base, rec.name)
    where = f"{rec.name}:{base}->{request.frame}"
    ns, pq, label = frame_poses(from_base + from_frame, request.frame, base, request, where)
    samples = split(where, ns, pq, used, request.split_gap)
    meta = {
        **recording_meta(rec),
        "topic": ",".join(sorted({ch.topic for ch in channels})),
        "message_type": ",".join(sorted({rec.scan.schemas[ch.schema_id].name for ch in channels})),
        "frame": request.frame,
        "base": base,
        "frame_id": base,  # the pose is in the base frame
        "tf_chain": [f"{lk.parent} -> {lk.child}" for lk in from_base + from_frame[::-1]],
        "time_base": label,
    }
    from dmpctl.io.startjoints import META_KEY, read_joint_states

    states = read_joint_states(rec, request.joint_topic, request.time_source, used, request.dedupe)
    if states is not None:  # not stored: the start joints are taken from it when learned
        meta[META_KEY] = states
    return make_demos(where, "pose", (), samples, meta)


def tree(rec) -> list[dict]:
    """Every link of ``rec``'s TF topics, described (for inspect), parents first."""
    channels = tf_channels(rec.scan)
    if not channels:
        return []
    links, _ = links_of(rec, channels, "header", dedupe=True)
    depth = {}

    def level(f: str, seen=()) -> int:
        if f not in links or f in seen:
            return 0
        if f not in depth:
            depth[f] = 1 + level(links[f].parent, (*seen, f))
        return depth[f]

    return [
        lk.describe() for lk in sorted(links.values(), key=lambda lk: (level(lk.child), lk.child))
    ]
