"""One topic of a recording -> demonstrations: the pipeline MCAP files and ROS bags share.

A reader turns its file into a :class:`~dmpctl.io.mcap.Scan` (an MCAP file: its record
loop, :func:`dmpctl.io.mcap.scan`; a ROS bag: :func:`dmpctl.io.rosbag.scan_bag`) and hands
it here as a :class:`Recording`. Everything after is one pipeline: the topic is chosen,
its messages decoded (:mod:`dmpctl.io.msgdecode`), joint states of several publishers
merged by joint name (:mod:`dmpctl.io.jointsets`) or a TF frame's pose composed
(:mod:`dmpctl.io.tf`), sorted by time, split at gaps and returned as Demo objects.

Times: the header stamp (``time_source='header'``, the default) when the type has one and it
is not zero in every message, else the log time. Messages are sorted by that time (stable,
so file order breaks ties) and each demonstration's ``t`` starts at 0; its absolute start is
``meta['t0_ns']`` (integer ns: float seconds since 1970 would lose precision).

Several demonstrations in one recording: the topic is split wherever consecutive messages
are more than ``split_gap`` seconds apart (default :data:`DEFAULT_SPLIT_GAP` = 1.0 s; longer
than any pause inside a demonstration, shorter than the time to reset between two).
``split_gap=math.inf`` never splits.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError, UsageError
from dmpctl.io.common import POSE_NAMES, POSE_UNITS, DataWarning, fmt_ns, printable

#: Default gap (seconds) between messages that starts a new demonstration.
DEFAULT_SPLIT_GAP = 1.0


@dataclass(frozen=True)
class ReadRequest:
    """What to read from a recording (validated by :func:`read_request`).

    ``joints``: the joints to keep, in this order (None: the most frequent joint set);
    ``frame``/``base``: read the pose of TF frame ``frame`` in ``base`` instead of a topic;
    ``dt``: the step of the common time base of merged joint states and TF poses (None:
    the fastest selected joint publisher's stamps, the slowest moving TF link's stamps).
    """

    topic: str | None = None
    joints: tuple[str, ...] | None = None
    frame: str | None = None
    base: str | None = None
    time_source: str = "header"
    split_gap: float = DEFAULT_SPLIT_GAP
    dedupe: bool = False
    dt: float | None = None


def read_request(
    *,
    topic: str | None = None,
    joints: Sequence[str] | str | None = None,
    frame: str | None = None,
    base: str | None = None,
    time_source: str = "header",
    split_gap: float | None = None,
    dedupe: bool = False,
    dt: float | None = None,
) -> ReadRequest:
    """A checked :class:`ReadRequest` (a comma-separated ``joints`` string is split)."""
    if time_source not in ("header", "log"):
        raise UsageError(f"time source must be 'header' or 'log', got {time_source!r}")
    gap = DEFAULT_SPLIT_GAP if split_gap is None else float(split_gap)
    if not gap > 0:
        raise UsageError(f"split gap must be positive, got {split_gap!r}")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise UsageError(f"dt must be positive, got {dt!r}")
    if isinstance(joints, str):
        joints = [j.strip() for j in joints.split(",") if j.strip()]
    if joints is not None:
        joints = tuple(str(j) for j in joints)
        if not joints:
            raise UsageError("joints: select at least one joint")
        if len(set(joints)) != len(joints):
            raise UsageError("joints: a joint is selected twice")
    if base is not None and frame is None:
        raise UsageError("base goes with frame (the TF frame whose pose is read)")
    if frame is not None and joints is not None:
        raise UsageError("give joints or frame, not both")
    frame = None if frame is None else frame.lstrip("/")
    base = None if base is None else base.lstrip("/")
    return ReadRequest(topic, joints, frame, base, time_source, gap, dedupe, dt)


@dataclass(frozen=True)
class Recording:
    """A recording read into a scan: what the pipeline needs besides the request.

    ``factories`` makes the message decoders (:class:`dmpctl.io.msgdecode.Factories`, or a
    ROS bag's type store); ``meta`` is added to every demonstration's provenance.
    """

    scan: object  # dmpctl.io.mcap.Scan
    name: str
    sha256: str
    format: str
    factories: object
    meta: dict = field(default_factory=dict)


def wanted_topics(topic: str | None) -> set[str] | None:
    """The spellings of ``topic`` a channel may carry (the leading slash is optional)."""
    return None if topic is None else {topic, "/" + topic.lstrip("/")}


def keep_channels(request: ReadRequest):
    """Which channels' messages a scan keeps for ``request``: (channel, schema) -> bool."""
    from dmpctl.io.msgdecode import channel_kind

    wanted = wanted_topics(request.topic)

    def keep(ch, schema) -> bool:
        if schema is None:
            return False
        kind = channel_kind(ch.message_encoding, schema.name, schema.encoding)
        if request.frame is not None:
            return kind == "tf"
        if wanted is not None and ch.topic not in wanted:
            return False
        return kind is not None

    return keep


def type_name(schemas: dict, channel) -> str:
    """The schema name of ``channel`` (or a note that it has no schema)."""
    schema = schemas.get(channel.schema_id)
    if schema is None:
        return f"<no schema, {printable(channel.message_encoding)}>"
    return printable(schema.name)


def topic_list(scan_) -> str:
    """``/a (type), /b (type)`` for every topic found, sorted; ``none`` if there is none."""
    seen = {}
    for ch in scan_.channels.values():
        seen.setdefault(ch.topic, type_name(scan_.schemas, ch))
    return ", ".join(f"{printable(t)} ({ty})" for t, ty in sorted(seen.items())) or "none"


def channel_kind_of(schemas: dict, channel) -> str | None:
    """``joint``, ``pose``, ``tf`` or None (unreadable) for ``channel``."""
    from dmpctl.io.msgdecode import channel_kind

    schema = schemas.get(channel.schema_id)
    if schema is None:
        return None
    return channel_kind(channel.message_encoding, schema.name, schema.encoding)


def _select_topic(scan_, topic: str | None, name: str) -> str:
    from dmpctl.io.msgdecode import READABLE

    topics = {ch.topic for ch in scan_.channels.values()}
    partial = " (the file is damaged; only its start was read)" if scan_.error else ""
    if topic is not None:
        for t in sorted(wanted_topics(topic)):
            if t in topics:
                return t
        raise DataError(
            f"{name}: no topic {printable(topic)!r}{partial}; topics: {topic_list(scan_)}"
        )
    readable = sorted(
        {
            ch.topic
            for ch in scan_.channels.values()
            if channel_kind_of(scan_.schemas, ch) not in (None, "tf")
        }
    )
    if len(readable) == 1:
        return readable[0]
    has_tf = any(channel_kind_of(scan_.schemas, ch) == "tf" for ch in scan_.channels.values())
    if not readable:
        hint = " (a TF tree: read a frame's pose with frame and base)" if has_tf else ""
        raise DataError(
            f"{name}: no topic of a readable type ({READABLE}){partial}{hint}; "
            f"topics: {topic_list(scan_)}"
        )
    listing = ", ".join(
        f"{printable(t)} ({type_name(scan_.schemas, ch)})"
        for t in readable
        for ch in [next(c for c in scan_.channels.values() if c.topic == t)]
    )
    raise DataError(f"{name}: {len(readable)} readable topics, choose one with topic: {listing}")


@dataclass(frozen=True)
class Topic:
    """The topic read from a scan: its channels, all of one readable message type."""

    rec: Recording
    topic: str
    channels: list
    kind: str  # 'joint' or 'pose'

    @property
    def where(self) -> str:
        return f"{self.rec.name}:{printable(self.topic)}"

    @property
    def channel(self):
        return self.channels[0]

    @property
    def schema(self):
        return self.rec.scan.schemas[self.channel.schema_id]

    def messages(self) -> tuple[np.ndarray, list[bytes]]:
        """Log times (int64 ns, shape (n_msgs,)) and payloads of the topic, in file order."""
        sc = self.rec.scan
        log_times = [lt for c in self.channels for lt in sc.log_times[c.id]]
        datas = [d for c in self.channels for d in sc.datas[c.id]]
        return np.array(log_times, dtype=np.int64), datas


def open_topic(rec: Recording, topic: str | None) -> Topic:
    """The topic to read from ``rec``: as asked, or the only readable one; its type checked."""
    from dmpctl.io.msgdecode import READABLE

    sc, name = rec.scan, rec.name
    if sc.error and not sc.channels:
        raise DataError(f"{name}: truncated or corrupt MCAP, nothing could be read ({sc.error})")
    chosen = _select_topic(sc, topic, name)
    chans = [ch for ch in sc.channels.values() if ch.topic == chosen]
    types = {(type_name(sc.schemas, ch), ch.message_encoding) for ch in chans}
    where = f"{name}:{printable(chosen)}"
    if len(types) > 1:
        raise DataError(f"{where}: recorded with several message types: {sorted(types)}")
    ch = chans[0]
    kind = channel_kind_of(sc.schemas, ch)
    if kind == "tf":
        raise DataError(
            f"{where}: a TF topic holds a tree of frames: read a frame's pose with frame (and base)"
        )
    if kind is None:
        schema = sc.schemas.get(ch.schema_id)
        enc = f"{schema.encoding}/{ch.message_encoding}" if schema else ch.message_encoding
        enc = printable(enc)
        raise DataError(
            f"{where}: cannot read message type {type_name(sc.schemas, ch)!r} ({enc}); "
            f"readable: {READABLE}"
        )
    return Topic(rec, chosen, chans, kind)


def warn_if_damaged(rec: Recording, topic: str, n: int) -> None:
    """A DataWarning when the messages are what a damaged file's complete chunks held."""
    if rec.scan.error:
        warnings.warn(
            DataWarning(
                f"{rec.name}: truncated or corrupt MCAP ({rec.scan.error}); recovered {n} "
                f"messages on {printable(topic)} from the complete chunks"
            ),
            stacklevel=6,  # the caller of read_demos
        )


def _decode(top: Topic, joints: tuple[str, ...] | None):
    """The log times (int64 ns, shape (n_kept,)) and the decoded messages.

    Fails on a topic without messages, a NaN or inf value and a zero orientation quaternion;
    warns when the messages are what a damaged file's complete chunks held.
    """
    from dmpctl.io.msgdecode import MessageContext, extract

    sc, ch, where = top.rec.scan, top.channel, top.where
    lt, datas = top.messages()
    if not datas:
        if sc.error:
            raise DataError(
                f"{top.rec.name}: truncated or corrupt MCAP, no complete message on "
                f"{printable(top.topic)} could be read ({sc.error})"
            )
        raise DataError(f"{where}: topic has no messages")
    warn_if_damaged(top.rec, top.topic, len(datas))
    schema = top.schema
    ex = extract(top.kind, ch.message_encoding, schema, lt, datas, joints, where, top.rec.factories)
    ctx = MessageContext(where, lt, schema.name)
    lt = lt[ex.rows]
    values = np.where(ex.present, ex.y, 0.0)
    bad = ~np.isfinite(values).all(axis=1)
    if bad.any():
        ctx.fail(int(ex.rows[np.argmax(bad)]), "a value is NaN or inf")
    if top.kind == "pose":
        small = np.linalg.norm(ex.y[:, 3:], axis=1) < 1e-9
        if small.any():
            ctx.fail(int(ex.rows[np.argmax(small)]), "the orientation quaternion is zero")
    return lt, ex


@dataclass(frozen=True)
class Samples:
    """The samples in time order, and where the demonstrations start and end."""

    ns: np.ndarray  # int64 ns, shape (n_kept,)
    y: np.ndarray  # shape (n_kept, n_dims)
    time_source: str  # the one used: 'header' or 'log'
    dropped: int  # repeated timestamps dropped
    bounds: list[int]  # segment k is [bounds[k], bounds[k + 1])
    gap: float


def choose_times(lt: np.ndarray, stamps: np.ndarray | None, time_source: str):
    """('header', stamps) when asked for and not all zero, else ('log', log times)."""
    if time_source == "header" and stamps is not None and stamps.any():
        return "header", stamps
    return "log", lt


def sort_unique(where: str, ns: np.ndarray, y: np.ndarray, used: str, dedupe: bool):
    """Sort by time (stable); drop repeated times (``dedupe``) or refuse them."""
    order = np.argsort(ns, kind="stable")
    ns, y = ns[order], y[order]
    rep = np.diff(ns) == 0
    dropped = 0
    if rep.any():
        if not dedupe:
            k = int(np.argmax(rep)) + 1
            raise DataError(
                f"{where}: repeated timestamp: two messages at {used} time "
                f"{fmt_ns(ns[k])} s (dedupe=True keeps the first)"
            )
        keep_mask = np.concatenate([[True], ~rep])
        dropped = int((~keep_mask).sum())
        ns, y = ns[keep_mask], y[keep_mask]
    return ns, y, dropped


def split(where: str, ns: np.ndarray, y: np.ndarray, used: str, gap: float, dropped=0):
    """:class:`Samples` split at gaps over ``gap`` s (segments of at least 5 samples)."""
    cuts = np.flatnonzero(np.diff(ns) > gap * 1e9) + 1 if math.isfinite(gap) else []
    bounds = [0, *(int(c) for c in cuts), ns.shape[0]]
    n_seg = len(bounds) - 1
    for k in range(n_seg):
        n = bounds[k + 1] - bounds[k]
        if n_seg > 1 and n < 5:
            raise DataError(
                f"{segment_source(where, k, n_seg)}: {n} messages between gaps over "
                f"{gap:g} s; at least 5 are needed (a larger split_gap joins segments)"
            )
    return Samples(ns, y, used, dropped, bounds, gap)


def segment_source(where: str, k: int, n_seg: int) -> str:
    return where if n_seg == 1 else f"{where} (segment {k + 1} of {n_seg})"


def _samples(top: Topic, lt: np.ndarray, ex, request: ReadRequest) -> Samples:
    """Times chosen, joints of several publishers merged, sorted, split at gaps."""
    used, ns = choose_times(lt, ex.stamps, request.time_source)
    if not ex.present.all():
        from dmpctl.io.jointsets import merge

        ns, y = merge(top.where, ns, ex, request)
        return split(top.where, ns, y, used, request.split_gap)
    ns, y, dropped = sort_unique(top.where, ns, ex.y, used, request.dedupe)
    return split(top.where, ns, y, used, request.split_gap, dropped)


def make_demos(where: str, kind: str, names, s: Samples, meta: dict) -> list[Demo]:
    """One Demo per segment, ``t`` from 0 and the absolute start in ``meta['t0_ns']``."""
    names = POSE_NAMES if kind == "pose" else tuple(names)
    units = POSE_UNITS if kind == "pose" else ()
    n_seg = len(s.bounds) - 1
    demos = []
    for k in range(n_seg):
        a, b = s.bounds[k], s.bounds[k + 1]
        t = (s.ns[a:b] - s.ns[a]) / 1e9  # exact: integer ns over 1e9
        m = {
            **meta,
            "kind": kind,
            "time_source": s.time_source,
            "t0_ns": int(s.ns[a]),
            "segment": k + 1,
            "n_segments": n_seg,
            "split_gap": s.gap,
            "messages": b - a,
        }
        if kind == "joint":
            m["joints"] = list(names)
        if s.dropped:
            m["dropped_repeats"] = s.dropped
        demos.append(Demo(t, s.y[a:b], names, units, segment_source(where, k, n_seg), m))
    return demos


def recording_meta(rec: Recording) -> dict:
    """The provenance every demonstration of ``rec`` carries."""
    meta = {"path": rec.name, "sha256": rec.sha256, "format": rec.format, **rec.meta}
    meta["recovered"] = rec.scan.error is not None
    if rec.scan.error:
        meta["damage"] = rec.scan.error
    return meta


def read_topic(rec: Recording, request: ReadRequest) -> list[Demo]:
    """The demonstrations ``request`` asks for in ``rec``: a topic, or a TF frame's pose."""
    if request.frame is not None:
        from dmpctl.io.tf import read_frame

        return read_frame(rec, request)
    top = open_topic(rec, request.topic)
    lt, ex = _decode(top, request.joints)
    samples = _samples(top, lt, ex, request)
    ch, schema = top.channel, top.schema
    meta = {
        **recording_meta(rec),
        "topic": top.topic,
        "message_type": schema.name,
        "message_encoding": ch.message_encoding,
        "schema_encoding": schema.encoding,
    }
    return make_demos(top.where, top.kind, ex.names, samples, meta)
