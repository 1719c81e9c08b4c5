"""One topic of a recording -> demonstrations: the pipeline MCAP files and ROS bags share.

A reader turns its file into a :class:`~dmpctl.io.mcap.Scan` (an MCAP file: its record
loop, :func:`dmpctl.io.mcap.scan`; a ROS bag: :func:`dmpctl.io.rosbag.scan_bag`) and hands
it here as a :class:`~dmpctl.io.recording.Recording`. Everything after is one pipeline: the
topic is chosen, its messages decoded (:mod:`dmpctl.io.msgdecode`), joint states of
several publishers merged by joint name (:mod:`dmpctl.io.jointsets`), sorted by time,
split at gaps and returned as Demo objects (a TF frame's pose: :mod:`dmpctl.io.tf`).

Times: the header stamp (``time_source='header'``, the default) when the type has one and it
is not zero in every message, else the log time. Messages are sorted by that time (stable,
so file order breaks ties) and each demonstration's ``t`` starts at 0; its absolute start is
``meta['t0_ns']`` (integer ns: float seconds since 1970 would lose precision).

Several demonstrations in one recording: the topic is split wherever consecutive messages
are more than ``split_gap`` seconds apart (default
:data:`dmpctl.io.recording.DEFAULT_SPLIT_GAP` = 1.0 s; longer
than any pause inside a demonstration, shorter than the time to reset between two).
``split_gap=math.inf`` never splits.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError
from dmpctl.io.common import DataWarning, printable
from dmpctl.io.series import choose_times, make_demos, sort_unique, split


def wanted_topics(topic: str | None) -> set[str] | None:
    """The spellings of ``topic`` a channel may carry (the leading slash is optional)."""
    return None if topic is None else {topic, "/" + topic.lstrip("/")}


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

    rec: object  # dmpctl.io.recording.Recording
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

    def messages(self) -> tuple[np.ndarray, Sequence[bytes]]:
        """Log times (int64 ns, shape (n_msgs,)) and payloads of the topic, in file order."""
        sc = self.rec.scan
        if len(self.channels) == 1:  # as scanned (an MCAP's Payloads: its tables kept)
            cid = self.channel.id
            return np.array(sc.log_times[cid], dtype=np.int64), sc.datas[cid]
        log_times = [lt for c in self.channels for lt in sc.log_times[c.id]]
        datas = [d for c in self.channels for d in sc.datas[c.id]]
        return np.array(log_times, dtype=np.int64), datas


def open_topic(rec, topic: str | None) -> Topic:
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


def warn_if_damaged(rec, topic: str, n: int) -> None:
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


def _samples(top: Topic, lt: np.ndarray, ex, request):
    """Times chosen, joints of several publishers merged, sorted, split at gaps."""
    used, ns = choose_times(lt, ex.stamps, request.time_source)
    if not ex.present.all():
        from dmpctl.io.jointsets import merge

        ns, y = merge(top.where, ns, ex, request)
        return split(top.where, ns, y, used, request.split_gap)
    ns, y, dropped = sort_unique(top.where, ns, ex.y, used, request.dedupe)
    return split(top.where, ns, y, used, request.split_gap, dropped)


def recording_meta(rec) -> dict:
    """The provenance every demonstration of ``rec`` carries."""
    meta = {"path": rec.name, "sha256": rec.sha256, "format": rec.format, **rec.meta}
    meta["recovered"] = rec.scan.error is not None
    if rec.scan.error:
        meta["damage"] = rec.scan.error
    return meta


def read_topic(rec, request) -> list[Demo]:
    """The demonstrations on the topic ``request`` asks for in ``rec``."""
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
    if ex.frame_id is not None:  # the frame the messages were recorded in
        meta["frame_id"] = ex.frame_id
    return make_demos(top.where, top.kind, ex.names, samples, meta)
