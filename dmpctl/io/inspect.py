"""Describe a demonstration file without learning anything: :func:`inspect_file`."""

from __future__ import annotations

import struct

import numpy as np

from dmpctl.errors import DataError, UsageError
from dmpctl.io.common import PathOrStream, binary_stream, load_source, sha256_of


def _timing(t: np.ndarray) -> dict:
    """samples, duration, mean rate and interval spread of times ``t`` (seconds)."""
    n = int(t.shape[0])
    duration = float(t[-1] - t[0]) if n else 0.0
    out = {
        "samples": n,
        "duration_s": duration,
        "rate_hz": (n - 1) / duration if duration > 0 else None,
    }
    if n > 1:
        dt = np.diff(t)
        out["dt_median_s"] = float(np.median(dt))
        out["dt_min_s"] = float(dt.min())
        out["dt_max_s"] = float(dt.max())
        out["uniform"] = bool(dt.max() - dt.min() <= 0.01 * abs(float(np.median(dt))))
    return out


def inspect_file(path: PathOrStream, *, fmt: str | None = None, topic: str | None = None) -> dict:
    """Summarize a CSV or MCAP demonstration file as a JSON-serializable dict.

    Parameters
    ----------
    path : str, path-like or file object
    fmt : {'csv', 'mcap'}, optional
        Default: from the extension, else sniffed.
    topic : str, optional
        MCAP: describe this topic only.

    Returns
    -------
    dict
        CSV: ``columns``, ``time_column``, ``dimensions``, ``samples``, ``duration_s``,
        ``rate_hz`` and one entry per demonstration in ``demos``. MCAP: ``topics``, each
        with ``topic``, ``type`` (message type), ``message_encoding``, ``messages`` (count),
        ``duration_s``
        and ``rate_hz`` (log times, from the summary and message indexes without decoding
        when the file has them), ``readable``, ``kind`` and, for joint topics, ``joints``
        (decoded from the first message).
    """
    from dmpctl.io.readers import FORMATS, detect_format

    if fmt is not None and fmt not in FORMATS:
        raise UsageError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    data, name = load_source(path)
    fmt = fmt or detect_format(path, data)
    base = {
        "path": name,
        "format": fmt,
        "size_bytes": len(data),
        "sha256": sha256_of(data),
    }
    if fmt == "csv":
        return {**base, **_inspect_csv(data, name)}
    if isinstance(data, str):
        raise DataError(f"{name}: an MCAP file must be read as bytes, not text")
    return {**base, **_inspect_mcap(data, name, topic)}


def _inspect_csv(data, name: str) -> dict:
    from dmpctl.io.csv import decode_text, parse_table, read_csv

    table = parse_table(decode_text(data, name), name)
    demos = read_csv(name, _data=data, _name=name)
    t_all = np.concatenate([d.t for d in demos])
    per = []
    for d in demos:
        entry = {"source": d.source, **_timing(d.t)}
        if "demo" in d.meta:
            entry["demo"] = d.meta["demo"]
        per.append(entry)
    intervals = sum(d.n_steps - 1 for d in demos)
    duration = sum(d.duration for d in demos)
    meta = demos[0].meta
    return {
        "columns": table.header,
        "delimiter": "tab" if table.delimiter == "\t" else "comma",
        "time_column": meta["time_column"],
        "dimensions": list(demos[0].names),
        "skipped_columns": meta.get("skipped_columns", []),
        "kind": meta["kind"],
        "samples": int(t_all.shape[0]),
        "duration_s": float(duration),
        "rate_hz": intervals / duration if duration > 0 else None,
        "demos": per,
    }


def _message_index_times(data: bytes, offset: int) -> np.ndarray:
    """Log times of one MessageIndex record (opcode, length, channel id, entries)."""
    op, _length, _cid, rec_len = struct.unpack_from("<BQHI", data, offset)
    if op != 0x07:
        raise ValueError(f"no message index at offset {offset}")
    start = offset + 15
    if start + rec_len > len(data) or rec_len % 16:
        raise ValueError("message index runs past the end of the file")
    return np.frombuffer(data, dtype="<u8", count=rec_len // 8, offset=start)[0::2]


def _times_from_summary(data: bytes):
    """Summary and per-channel log times from the message indexes, or None if unusable."""
    from mcap.reader import SeekingReader

    from dmpctl.io.mcap import corruption_errors

    try:
        reader = SeekingReader(binary_stream(data), validate_crcs=True, record_size_limit=len(data))
        summary = reader.get_summary()
        if summary is None or not summary.chunk_indexes:
            return None
        times: dict[int, list[np.ndarray]] = {cid: [] for cid in summary.channels}
        for ci in summary.chunk_indexes:
            if not ci.message_index_offsets:
                return None
            for cid, off in ci.message_index_offsets.items():
                times.setdefault(cid, []).append(_message_index_times(data, off))
    except corruption_errors():
        return None
    return reader, summary, {c: np.concatenate(v) if v else np.empty(0) for c, v in times.items()}


def _inspect_mcap(data: bytes, name: str, topic: str | None) -> dict:
    from dmpctl.io.mcap import scan
    from dmpctl.io.msgdecode import Factories, extract
    from dmpctl.io.topics import channel_kind_of, type_name

    found = _times_from_summary(data)
    sc = None
    if found is not None:
        reader, summary, times = found
        channels, schemas = summary.channels, summary.schemas
        header = None
        try:
            header = reader.get_header()
        except Exception:  # noqa: BLE001 - the header is informative only
            pass
    else:
        sc = scan(data, keep=lambda ch, schema: True)
        if sc.bad_magic:
            raise DataError(f"{name}: not an MCAP file (bad magic)")
        if sc.error and not sc.channels:
            raise DataError(
                f"{name}: truncated or corrupt MCAP, nothing could be read ({sc.error})"
            )
        channels, schemas, header = sc.channels, sc.schemas, sc.header
        times = {cid: np.array(v, dtype=np.int64) for cid, v in sc.log_times.items()}

    topics = []
    all_times = []
    for cid, ch in sorted(channels.items(), key=lambda kv: kv[1].topic):
        if topic is not None and ch.topic not in (topic, "/" + topic.lstrip("/")):
            continue
        lt = np.sort(times.get(cid, np.empty(0)).astype(np.int64))
        kind = channel_kind_of(schemas, ch)
        schema = schemas.get(ch.schema_id)
        entry = {
            "topic": ch.topic,
            "type": type_name(schemas, ch),
            "message_encoding": ch.message_encoding,
            "schema_encoding": schema.encoding if schema else None,
            "messages": int(lt.shape[0]),
            "readable": kind is not None,
            "kind": kind,
        }
        if lt.shape[0]:
            all_times.append(lt)
            duration = (int(lt[-1]) - int(lt[0])) / 1e9
            entry["start_ns"] = int(lt[0])
            entry["duration_s"] = duration
            entry["rate_hz"] = (lt.shape[0] - 1) / duration if duration > 0 else None
        if kind == "joint" and lt.shape[0]:
            first = _first_message(data, reader if sc is None else None, sc, ch)
            if first is not None:
                try:
                    ex = extract(
                        kind,
                        ch.message_encoding,
                        schema,
                        np.array([first[0]], dtype=np.int64),
                        [first[1]],
                        None,
                        f"{name}:{ch.topic}",
                        Factories(),
                    )
                    entry["joints"] = list(ex.names)
                except DataError as e:
                    entry["joints_error"] = str(e)
        topics.append(entry)
    if topic is not None and not topics:
        listing = ", ".join(sorted({c.topic for c in channels.values()})) or "none"
        raise DataError(f"{name}: no topic {topic!r}; topics: {listing}")
    out = {
        "summary": sc is None,
        # the summary lists the contents without reading them: complete only once every
        # chunk's CRC has been checked, as learning does
        "complete": (scan(data) if sc is None else sc).error is None,
        "profile": getattr(header, "profile", None),
        "library": getattr(header, "library", None),
        "messages": int(sum(t["messages"] for t in topics)),
        "topics": topics,
    }
    if all_times:
        lt = np.concatenate(all_times)
        out["start_ns"] = int(lt.min())
        out["duration_s"] = (int(lt.max()) - int(lt.min())) / 1e9
    if sc is not None and sc.error:
        out["damage"] = sc.error
    return out


def _first_message(data, reader, sc, ch):
    """(log_time, bytes) of the first message of channel ``ch``, or None."""
    if sc is not None:
        if sc.datas.get(ch.id):
            return sc.log_times[ch.id][0], sc.datas[ch.id][0]
        return None
    from dmpctl.io.mcap import corruption_errors

    try:
        for _, _, msg in reader.iter_messages(topics=[ch.topic]):
            if msg.channel_id == ch.id:
                return msg.log_time, msg.data
    except corruption_errors():
        return None
    return None
