"""Read demonstrations from MCAP recordings (ROS 2, Foxglove).

The file is read front to back with mcap's stream reader (``validate_crcs=True``), never
through the summary: a truncated or unfinished recording has no summary, and the seeking
reader yields nothing from it. Every complete chunk before the damage is kept, with a
:class:`~dmpctl.io.common.DataWarning` saying how many messages were recovered.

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
import struct
import warnings
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError, UsageError
from dmpctl.io.common import (
    POSE_NAMES,
    POSE_UNITS,
    DataWarning,
    PathOrStream,
    binary_stream,
    fmt_ns,
    load_source,
    printable,
    sha256_of,
)

#: Default gap (seconds) between messages that starts a new demonstration.
DEFAULT_SPLIT_GAP = 1.0
MAGIC = b"\x89MCAP0\r\n"


def corruption_errors() -> tuple[type[BaseException], ...]:
    """Every exception type that damaged MCAP bytes have been seen to raise while parsing.

    McapError (bad magic, end of file, record too long), struct.error (short reads inside
    records), ValueError (CRC mismatch is a ValueError; so is bad UTF-8 in a name), zstd and
    lz4 errors (lz4 raises RuntimeError), and allocation failures from absurd lengths.
    """
    from mcap.exceptions import McapError

    errors: list[type[BaseException]] = [
        McapError,
        struct.error,
        ValueError,
        EOFError,
        KeyError,
        IndexError,
        TypeError,
        RuntimeError,
        MemoryError,
        OverflowError,
    ]
    try:
        import zstandard

        errors.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - mcap pulls zstandard in
        pass
    return tuple(errors)


class Scan:
    """What one pass over an MCAP found.

    Attributes
    ----------
    schemas, channels : dict of id -> record
    counts : dict of channel id -> number of messages read
    log_times, datas : dict of channel id -> list
        Only for the channels ``keep`` accepted.
    error : str or None
        Why reading stopped early (None: the file was read to its footer).
    """

    def __init__(self) -> None:
        self.schemas: dict = {}
        self.channels: dict = {}
        self.counts: dict[int, int] = {}
        self.log_times: dict[int, list[int]] = {}
        self.datas: dict[int, list[bytes]] = {}
        self.error: str | None = None
        self.bad_magic = False
        self.header = None

    @property
    def n_messages(self) -> int:
        return sum(self.counts.values())


def _describe(e: BaseException) -> str:
    from mcap.exceptions import EndOfFile

    if isinstance(e, EndOfFile | EOFError) or (isinstance(e, struct.error) and "buffer" in str(e)):
        return "the file ends early"
    if isinstance(e, _Damage):
        return str(e)
    text = str(e).splitlines()[0][:120] if str(e) else ""
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


class _Damage(ValueError):
    """The bytes do not form a valid MCAP from here on."""


def _chunk_bytes(chunk) -> bytes:
    """Decompress a chunk and check its CRC (what ``breakup_chunk(validate_crc=True)`` does)."""
    # an absurd size in a damaged chunk header would make zstd allocate it
    if chunk.uncompressed_size > min(2**31, 2**26 + 2000 * len(chunk.data)):
        raise _Damage(f"chunk claims {chunk.uncompressed_size} bytes uncompressed")
    if chunk.compression == "zstd":
        import zstandard

        buf = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        buf = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        buf = chunk.data
    else:
        raise _Damage(f"unsupported chunk compression {chunk.compression!r}")
    if chunk.uncompressed_crc != 0 and zlib.crc32(buf) != chunk.uncompressed_crc:
        raise _Damage("CRC mismatch in a chunk")
    return buf


def scan(data: bytes, keep=None) -> Scan:
    """Read every record of ``data`` in file order, stopping at the first damage.

    A small record loop over the in-memory file rather than mcap's ``StreamReader``: that
    one parses every message index record and message field through a stream object, which
    is 80 % of the time of reading a 100,000-message file. Records other than messages are
    still parsed by mcap's record classes; chunk and data-section CRCs are validated (as
    ``validate_crcs=True`` does) and a chunk's messages count only once all of it decoded.

    Parameters
    ----------
    data : bytes
        The whole file.
    keep : callable (channel, schema) -> bool, optional
        Which channels' messages to keep (default: none; counts are kept for all).
    """
    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Schema

    out = Scan()
    kept: dict[int, bool] = {}
    head = struct.Struct("<BQ").unpack_from
    msg_head = struct.Struct("<HIQ").unpack_from  # channel id, sequence, log time
    classes = {
        Opcode.HEADER: Header,
        Opcode.SCHEMA: Schema,
        Opcode.CHANNEL: Channel,
        Opcode.CHUNK: Chunk,
        Opcode.DATA_END: DataEnd,
        Opcode.FOOTER: Footer,
    }

    def parse(buf, body: int, end: int, cls):
        return cls.read(ReadDataStream(binary_stream(buf[body:end])))

    def add_meta(r) -> None:
        if isinstance(r, Schema):
            if r.id != 0:
                out.schemas[r.id] = r
        elif isinstance(r, Channel) and r.id not in out.channels:
            if r.schema_id != 0 and r.schema_id not in out.schemas:
                raise _Damage(f"channel {r.topic!r} refers to unknown schema id {r.schema_id}")
            out.channels[r.id] = r
            out.counts[r.id] = 0
            kept[r.id] = bool(keep and keep(r, out.schemas.get(r.schema_id)))
            if kept[r.id]:
                out.log_times[r.id], out.datas[r.id] = [], []

    def add_messages(msgs: list[tuple[int, int, bytes]]) -> None:
        for cid, log_time, payload in msgs:
            if cid not in out.channels:
                raise _Damage(f"message on unknown channel id {cid}")
            out.counts[cid] += 1
            if kept[cid]:
                out.log_times[cid].append(log_time)
                out.datas[cid].append(payload)

    def records(buf, off: int, top: bool):
        """Messages of ``buf`` from ``off``; other records go to add_meta / are checked."""
        n = len(buf)
        msgs: list[tuple[int, int, bytes]] = []
        while off < n or top:
            if off + 9 > n:
                raise EOFError
            op, length = head(buf, off)
            body, end = off + 9, off + 9 + length
            if end > n:
                raise EOFError
            if op == Opcode.MESSAGE:
                if length < 22:
                    raise _Damage("message record too short")
                cid, _, log_time = msg_head(buf, body)
                msgs.append((cid, log_time, buf[body + 22 : end]))
                if top:  # an unchunked message is complete on its own: keep it now
                    add_messages(msgs)
                    msgs = []
            elif op in classes:
                r = parse(buf, body, end, classes[op])
                if not top and op not in (Opcode.SCHEMA, Opcode.CHANNEL):
                    raise _Damage(f"{Opcode(op).name} record inside a chunk")
                if isinstance(r, Chunk):
                    add_messages(records(_chunk_bytes(r), 0, False))
                elif isinstance(r, DataEnd):
                    if r.data_section_crc and zlib.crc32(buf[:off]) != r.data_section_crc:
                        raise _Damage("CRC mismatch in the data section")
                elif isinstance(r, Footer):
                    if buf[end : end + 8] != MAGIC:
                        raise EOFError
                    break
                elif isinstance(r, Header):
                    out.header = r
                else:
                    add_meta(r)
            off = end  # skip indexes, attachments, metadata, statistics
        return msgs

    if not data.startswith(MAGIC):
        out.bad_magic = not MAGIC.startswith(data)
        out.error = "not an MCAP file (bad magic)" if out.bad_magic else "the file ends early"
        return out
    try:
        records(data, len(MAGIC), True)
    except corruption_errors() as e:
        out.error = _describe(e)
    return out


def type_name(schemas: dict, channel) -> str:
    """The schema name of ``channel`` (or a note that it has no schema)."""
    schema = schemas.get(channel.schema_id)
    if schema is None:
        return f"<no schema, {printable(channel.message_encoding)}>"
    return printable(schema.name)


def topic_list(scan_: Scan) -> str:
    """``/a (type), /b (type)`` for every topic found, sorted; ``none`` if there is none."""
    seen = {}
    for ch in scan_.channels.values():
        seen.setdefault(ch.topic, type_name(scan_.schemas, ch))
    return ", ".join(f"{printable(t)} ({ty})" for t, ty in sorted(seen.items())) or "none"


def channel_kind_of(schemas: dict, channel) -> str | None:
    """``joint``, ``pose`` or None (unreadable) for ``channel``."""
    from dmpctl.io.msgdecode import channel_kind

    schema = schemas.get(channel.schema_id)
    if schema is None:
        return None
    return channel_kind(channel.message_encoding, schema.name, schema.encoding)


def _select_topic(scan_: Scan, topic: str | None, name: str) -> str:
    from dmpctl.io.msgdecode import READABLE

    topics = {ch.topic for ch in scan_.channels.values()}
    partial = " (the file is damaged; only its start was read)" if scan_.error else ""
    if topic is not None:
        if topic in topics:
            return topic
        alt = "/" + topic.lstrip("/")
        if alt in topics:  # topics carry a leading slash; accept it missing
            return alt
        raise DataError(
            f"{name}: no topic {printable(topic)!r}{partial}; topics: {topic_list(scan_)}"
        )
    readable = sorted(
        {
            ch.topic
            for ch in scan_.channels.values()
            if channel_kind_of(scan_.schemas, ch) is not None
        }
    )
    if len(readable) == 1:
        return readable[0]
    if not readable:
        raise DataError(
            f"{name}: no topic of a readable type ({READABLE}){partial}; "
            f"topics: {topic_list(scan_)}"
        )
    listing = ", ".join(
        f"{printable(t)} ({type_name(scan_.schemas, ch)})"
        for t in readable
        for ch in [next(c for c in scan_.channels.values() if c.topic == t)]
    )
    raise DataError(f"{name}: {len(readable)} readable topics, choose one with topic: {listing}")


def read_mcap(
    path: PathOrStream,
    *,
    topic: str | None = None,
    joints: Sequence[str] | None = None,
    time_source: str = "header",
    split_gap: float | None = None,
    dedupe: bool = False,
    _data: bytes | None = None,
    _name: str | None = None,
) -> list[Demo]:
    """Read the demonstrations recorded on one topic of an MCAP file.

    Parameters
    ----------
    path : str, path-like or binary stream
        The file (``-``: standard input).
    topic : str, optional
        Topic to read; default: the only topic of a readable type.
    joints : sequence of str, optional
        Joint names to keep, in this order (joint topics). Default: every joint of the first
        message, in its order. Each message is mapped by its own names.
    time_source : {'header', 'log'}
        Header stamp (when there is one) or log time.
    split_gap : float, optional
        Start a new demonstration at a gap longer than this (seconds); default 1.0 s.
    dedupe : bool
        Drop messages whose time repeats the previous one (keeping the first) instead of
        failing.

    Returns
    -------
    list of Demo
        ``t`` shape (n_steps,) from 0; ``y`` shape (n_steps, n_dims): joint positions, or
        ``x y z qw qx qy qz`` for poses (``meta['kind']`` is ``joint`` or ``pose``).
    """
    gap, joints = _check_arguments(time_source, split_gap, joints)
    if _data is None:
        _data, _name = load_source(path)
    name = _name or "<stream>"
    top = _open_topic(_data, name, topic)
    lt, ex = _decode(top, joints)
    samples = _samples(top, lt, ex, time_source=time_source, dedupe=dedupe, gap=gap)
    return _demos(top, ex, samples, sha256_of(_data))


def _check_arguments(
    time_source: str, split_gap: float | None, joints: Sequence[str] | str | None
) -> tuple[float, tuple[str, ...] | None]:
    """The split gap in seconds and the selected joints (a comma-separated string split)."""
    if time_source not in ("header", "log"):
        raise UsageError(f"time source must be 'header' or 'log', got {time_source!r}")
    gap = DEFAULT_SPLIT_GAP if split_gap is None else float(split_gap)
    if not gap > 0:
        raise UsageError(f"split gap must be positive, got {split_gap!r}")
    if isinstance(joints, str):
        joints = [j.strip() for j in joints.split(",") if j.strip()]
    if joints is None:
        return gap, None
    joints = tuple(str(j) for j in joints)
    if not joints:
        raise UsageError("joints: select at least one joint")
    if len(set(joints)) != len(joints):
        raise UsageError("joints: a joint is selected twice")
    return gap, joints


@dataclass(frozen=True)
class _Topic:
    """The topic read from a scan: its channels, all of one readable message type."""

    scan: Scan
    name: str  # the file, for messages
    topic: str
    channels: list
    kind: str  # 'joint' or 'pose'

    @property
    def where(self) -> str:
        return f"{self.name}:{printable(self.topic)}"

    @property
    def channel(self):
        return self.channels[0]

    @property
    def schema(self):
        return self.scan.schemas[self.channel.schema_id]


def _open_topic(data: bytes, name: str, topic: str | None) -> _Topic:
    """Scan ``data`` for the readable channels of ``topic`` and check their message type."""
    from dmpctl.io.msgdecode import READABLE, channel_kind

    if isinstance(data, str):
        raise DataError(f"{name}: an MCAP file must be read as bytes, not text")
    if not data:
        raise DataError(f"{name}: empty file")
    wanted = None if topic is None else {topic, "/" + topic.lstrip("/")}

    def keep(ch, schema) -> bool:
        if wanted is not None and ch.topic not in wanted:
            return False
        return schema is not None and (
            channel_kind(ch.message_encoding, schema.name, schema.encoding) is not None
        )

    sc = scan(data, keep=keep)
    if sc.bad_magic:
        raise DataError(f"{name}: not an MCAP file (bad magic)")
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
    if kind is None:
        schema = sc.schemas.get(ch.schema_id)
        enc = f"{schema.encoding}/{ch.message_encoding}" if schema else ch.message_encoding
        enc = printable(enc)
        raise DataError(
            f"{where}: cannot read message type {type_name(sc.schemas, ch)!r} ({enc}); "
            f"readable: {READABLE}"
        )
    return _Topic(sc, name, chosen, chans, kind)


def _decode(top: _Topic, joints: tuple[str, ...] | None):
    """The log times (int64 ns, shape (n_msgs,)) and the decoded messages, in file order.

    Fails on a topic without messages, a NaN or inf value and a zero orientation quaternion;
    warns when the messages are what a damaged file's complete chunks held.
    """
    from dmpctl.io.msgdecode import Factories, MessageContext, extract

    sc, ch, where = top.scan, top.channel, top.where
    log_times = [lt for c in top.channels for lt in sc.log_times[c.id]]
    datas = [d for c in top.channels for d in sc.datas[c.id]]
    if not datas:
        if sc.error:
            raise DataError(
                f"{top.name}: truncated or corrupt MCAP, no complete message on "
                f"{printable(top.topic)} could be read ({sc.error})"
            )
        raise DataError(f"{where}: topic has no messages")
    if sc.error:
        warnings.warn(
            DataWarning(
                f"{top.name}: truncated or corrupt MCAP ({sc.error}); recovered {len(datas)} "
                f"messages on {printable(top.topic)} from the complete chunks"
            ),
            stacklevel=4,  # the caller of read_demos, as from read_mcap with 3
        )
    lt = np.array(log_times, dtype=np.int64)
    schema = top.schema
    ex = extract(top.kind, ch.message_encoding, schema, lt, datas, joints, where, Factories())
    ctx = MessageContext(where, lt, schema.name)
    bad = ~np.isfinite(ex.y).all(axis=1)
    if bad.any():
        ctx.fail(int(np.argmax(bad)), "a value is NaN or inf")
    if top.kind == "pose":
        small = np.linalg.norm(ex.y[:, 3:], axis=1) < 1e-9
        if small.any():
            ctx.fail(int(np.argmax(small)), "the orientation quaternion is zero")
    return lt, ex


@dataclass(frozen=True)
class _Samples:
    """The messages in time order, and where the demonstrations start and end."""

    ns: np.ndarray  # int64 ns, shape (n_kept,)
    y: np.ndarray  # shape (n_kept, n_dims)
    time_source: str  # the one used: 'header' or 'log'
    dropped: int  # repeated timestamps dropped
    bounds: list[int]  # segment k is [bounds[k], bounds[k + 1])
    gap: float


def _samples(
    top: _Topic, lt: np.ndarray, ex, *, time_source: str, dedupe: bool, gap: float
) -> _Samples:
    """Sort by time (stable), drop or refuse repeated times, split at gaps over ``gap`` s."""
    used, ns = "log", lt
    if time_source == "header" and ex.stamps is not None and ex.stamps.any():
        used, ns = "header", ex.stamps
    order = np.argsort(ns, kind="stable")
    ns, y = ns[order], ex.y[order]
    rep = np.diff(ns) == 0
    dropped = 0
    if rep.any():
        if not dedupe:
            k = int(np.argmax(rep)) + 1
            raise DataError(
                f"{top.where}: repeated timestamp: two messages at {used} time "
                f"{fmt_ns(ns[k])} s (dedupe=True keeps the first)"
            )
        keep_mask = np.concatenate([[True], ~rep])
        dropped = int((~keep_mask).sum())
        ns, y = ns[keep_mask], y[keep_mask]
    cuts = np.flatnonzero(np.diff(ns) > gap * 1e9) + 1 if math.isfinite(gap) else []
    bounds = [0, *(int(c) for c in cuts), ns.shape[0]]
    n_seg = len(bounds) - 1
    for k in range(n_seg):
        n = bounds[k + 1] - bounds[k]
        if n_seg > 1 and n < 5:
            raise DataError(
                f"{_segment_source(top.where, k, n_seg)}: {n} messages between gaps over "
                f"{gap:g} s; at least 5 are needed (a larger split_gap joins segments)"
            )
    return _Samples(ns, y, used, dropped, bounds, gap)


def _segment_source(where: str, k: int, n_seg: int) -> str:
    return where if n_seg == 1 else f"{where} (segment {k + 1} of {n_seg})"


def _demos(top: _Topic, ex, s: _Samples, sha: str) -> list[Demo]:
    """One Demo per segment, ``t`` from 0 and the absolute start in ``meta['t0_ns']``.

    ``meta['frame_id']``: the frame the messages were recorded in (the first message's
    header frame id), when they name one.
    """
    sc, ch, schema = top.scan, top.channel, top.schema
    names = POSE_NAMES if top.kind == "pose" else ex.names
    units = POSE_UNITS if top.kind == "pose" else ()
    n_seg = len(s.bounds) - 1
    demos = []
    for k in range(n_seg):
        a, b = s.bounds[k], s.bounds[k + 1]
        t = (s.ns[a:b] - s.ns[a]) / 1e9  # exact: integer ns over 1e9
        meta = {
            "path": top.name,
            "sha256": sha,
            "format": "mcap",
            "kind": top.kind,
            "topic": top.topic,
            "message_type": schema.name,
            "message_encoding": ch.message_encoding,
            "schema_encoding": schema.encoding,
            "time_source": s.time_source,
            "t0_ns": int(s.ns[a]),
            "segment": k + 1,
            "n_segments": n_seg,
            "split_gap": s.gap,
            "messages": b - a,
            "recovered": sc.error is not None,
        }
        if top.kind == "joint":
            meta["joints"] = list(names)
        if ex.frame_id is not None:
            meta["frame_id"] = ex.frame_id
        if s.dropped:
            meta["dropped_repeats"] = s.dropped
        if sc.error:
            meta["damage"] = sc.error
        demos.append(Demo(t, s.y[a:b], names, units, _segment_source(top.where, k, n_seg), meta))
    return demos
