"""Read demonstrations from MCAP recordings (ROS 2, Foxglove).

The file is read front to back with mcap's stream reader (``validate_crcs=True``), never
through the summary: a truncated or unfinished recording has no summary, and the seeking
reader yields nothing from it. Every complete chunk before the damage is kept, with a
:class:`~dmpctl.io.common.DataWarning` saying how many messages were recovered.

What happens to the messages of a topic (times, joints merged by name, TF poses, splits at
gaps) is :mod:`dmpctl.io.topics`, shared with the ROS bag reader.
"""

from __future__ import annotations

import struct
import zlib

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError
from dmpctl.io.common import (
    PathOrStream,
    binary_stream,
    load_source,
    sha256_of,
)
from dmpctl.io.mcap_chunks import Table, same_length_messages
from dmpctl.io.payloads import Payloads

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
    log_times, datas : dict of channel id -> list of int, :class:`~dmpctl.io.payloads.Payloads`
        Only for the channels ``keep`` accepted.
    all_times : dict of channel id -> list
        Log times of every channel, when the reader was asked for them (a ROS bag's).
    error : str or None
        Why reading stopped early (None: the file was read to its footer).
    """

    def __init__(self) -> None:
        self.schemas: dict = {}
        self.channels: dict = {}
        self.counts: dict[int, int] = {}
        self.log_times: dict[int, list[int]] = {}
        self.datas: dict[int, Payloads] = {}
        self.all_times: dict[int, list[int]] = {}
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


def _add_table(out: Scan, kept: dict[int, bool], table: Table) -> None:
    """A chunk's table of same-size messages into ``out``: at once for one known channel."""
    cid = int(table.cids[0])
    if cid not in out.channels or (table.cids != cid).any():
        _add_messages(out, kept, table.messages())  # several channels: message by message
        return
    out.counts[cid] += len(table.log_times)
    if kept[cid]:
        out.log_times[cid] += table.log_times
        out.datas[cid].add_table(table.rows)


def _add_messages(out: Scan, kept: dict[int, bool], msgs: list, table: Table | None = None):
    """Messages ``(channel id, log time, payload)`` (and a table after them) into ``out``."""
    if table is not None:
        _add_messages(out, kept, msgs)
        _add_table(out, kept, table)
        return
    ids = {m[0] for m in msgs}
    if len(ids) == 1 and (cid := ids.pop()) in out.channels:  # one channel: at once
        out.counts[cid] += len(msgs)
        if kept[cid]:
            out.log_times[cid] += [m[1] for m in msgs]
            out.datas[cid].extend(m[2] for m in msgs)
        return
    for cid, log_time, payload in msgs:
        if cid not in out.channels:
            raise _Damage(f"message on unknown channel id {cid}")
        out.counts[cid] += 1
        if kept[cid]:
            out.log_times[cid].append(log_time)
            out.datas[cid].append(payload)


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
                out.log_times[r.id], out.datas[r.id] = [], Payloads()

    def records(buf, off: int, top: bool):
        """Messages of ``buf`` from ``off`` (a list, and a Table of the rest of a chunk or
        None); other records go to add_meta / are checked."""
        n = len(buf)
        msgs: list[tuple[int, int, bytes]] = []
        table = None
        while off < n or top:
            if off + 9 > n:
                raise EOFError
            op, length = head(buf, off)
            body, end = off + 9, off + 9 + length
            if end > n:
                raise EOFError
            if op == Opcode.MESSAGE:
                if not top and (table := same_length_messages(buf, off)) is not None:
                    break  # the rest of the chunk, at once
                if length < 22:
                    raise _Damage("message record too short")
                cid, _, log_time = msg_head(buf, body)
                msgs.append((cid, log_time, buf[body + 22 : end]))
                if top:  # an unchunked message is complete on its own: keep it now
                    _add_messages(out, kept, msgs)
                    msgs = []
            elif op in classes:
                r = parse(buf, body, end, classes[op])
                if not top and op not in (Opcode.SCHEMA, Opcode.CHANNEL):
                    raise _Damage(f"{Opcode(op).name} record inside a chunk")
                if isinstance(r, Chunk):
                    _add_messages(out, kept, *records(_chunk_bytes(r), 0, False))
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
        return msgs, table

    if not data.startswith(MAGIC):
        out.bad_magic = not MAGIC.startswith(data)
        out.error = "not an MCAP file (bad magic)" if out.bad_magic else "the file ends early"
        return out
    try:
        records(data, len(MAGIC), True)
    except corruption_errors() as e:
        out.error = _describe(e)
    return out


def read_mcap(
    path: PathOrStream,
    *,
    _data: bytes | None = None,
    _name: str | None = None,
    **options,
) -> list[Demo]:
    """Read the demonstrations recorded on one topic of an MCAP file.

    Parameters
    ----------
    path : str, path-like or binary stream
        The file (``-``: standard input).
    **options
        ``topic``, ``joints``, ``frame``, ``base``, ``time_source``, ``split_gap``,
        ``dedupe``, ``dt``, ``joint_topic``: see :func:`dmpctl.io.recording.read_request`.

    Returns
    -------
    list of Demo
        ``t`` shape (n_steps,) from 0; ``y`` shape (n_steps, n_dims): joint positions, or
        ``x y z qw qx qy qz`` for poses (``meta['kind']`` is ``joint`` or ``pose``).
    """
    from dmpctl.io.msgdecode import Factories
    from dmpctl.io.recording import Recording, keep_channels, read_recording, read_request

    request = read_request(**options)
    if _data is None:
        _data, _name = load_source(path)
    name = _name or "<stream>"
    if isinstance(_data, str):
        raise DataError(f"{name}: an MCAP file must be read as bytes, not text")
    if not _data:
        raise DataError(f"{name}: empty file")
    sc = scan(_data, keep=keep_channels(request))
    if sc.bad_magic:
        raise DataError(f"{name}: not an MCAP file (bad magic)")
    rec = Recording(sc, name, sha256_of(_data), "mcap", Factories())
    return read_recording(rec, request)
