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


def inspect_file(
    path: PathOrStream, *, fmt: str | None = None, topic: str | None = None, **layout
) -> dict:
    """Summarize a CSV or MCAP demonstration file as a JSON-serializable dict.

    Parameters
    ----------
    path : str, path-like or file object
    fmt : {'csv', 'mcap'}, optional
        Default: from the extension, else sniffed.
    topic : str, optional
        MCAP: describe this topic only.
    **layout
        CSV: ``columns``, ``time_column``, ``time_unit``, read as :func:`dmpctl.io.csv.
        read_csv` reads them (a file without a header row needs ``columns``).

    Returns
    -------
    dict
        CSV: ``columns``, ``time_column``, ``dimensions``, ``samples``, ``duration_s``,
        ``rate_hz`` and one entry per demonstration in ``demos``. MCAP: ``topics``, each
        with ``topic``, ``type`` (message type), ``message_encoding``, ``messages`` (count),
        ``duration_s``
        and ``rate_hz`` (log times, from the summary and message indexes without decoding
        when the file has them), ``readable``, ``kind`` and, for joint topics, ``joints``
        (the set read by default) and, when several publishers share the topic,
        ``joint_sets`` (each set of joint names with its messages and rate); ``tf``: every
        link of the TF tree (``parent``, ``child``, ``static``, ``transforms``,
        ``rate_hz``, ``topic``). A ROS bag (folder, ``.db3``, ``.bag``): the same, plus
        ``storage``, ``files``, ``compression`` and the bag's ``duration_s``.
    """
    from dmpctl.io.readers import FORMATS, detect_format
    from dmpctl.io.rosbag import is_bag

    if fmt is not None and fmt not in FORMATS:
        raise UsageError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if fmt == "rosbag" or (fmt is None and is_bag(path)):
        return inspect_bag(path, topic)
    data, name = load_source(path)
    fmt = fmt or detect_format(path, data)
    base = {
        "path": name,
        "format": fmt,
        "size_bytes": len(data),
        "sha256": sha256_of(data),
    }
    if fmt == "csv":
        return {**base, **_inspect_csv(data, name, layout)}
    if any(v is not None for v in layout.values()):
        given = " and ".join(k for k, v in layout.items() if v is not None)
        raise UsageError(f"{name}: {given} describe a CSV file, not {fmt}")
    if isinstance(data, str):
        raise DataError(f"{name}: an MCAP file must be read as bytes, not text")
    return {**base, **_inspect_mcap(data, name, topic)}


def _inspect_csv(data, name: str, layout: dict) -> dict:
    from dmpctl.io.csv import decode_text, parse_table, read_csv

    demos = read_csv(name, **layout, _data=data, _name=name)
    # a file without a header row is named by ``columns``, as read_csv reads it
    table = parse_table(decode_text(data, name), name, names=layout.get("columns"))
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


def _detail(ch, schema) -> bool:
    """Channels whose messages inspect decodes: joint states (their joint sets) and TF."""
    from dmpctl.io.msgdecode import channel_kind

    return schema is not None and channel_kind(
        ch.message_encoding, schema.name, schema.encoding
    ) in ("joint", "tf")


def _topic_entries(rec, times: dict, topic: str | None) -> list[dict]:
    """One entry per channel of ``rec`` (``times``: channel id -> log times, int64 ns)."""
    from dmpctl.io.topics import channel_kind_of, type_name, wanted_topics

    sc, wanted = rec.scan, wanted_topics(topic)
    entries = []
    for cid, ch in sorted(sc.channels.items(), key=lambda kv: kv[1].topic):
        if wanted is not None and ch.topic not in wanted:
            continue
        lt = np.sort(np.asarray(times.get(cid, []), dtype=np.int64))
        kind = channel_kind_of(sc.schemas, ch)
        schema = sc.schemas.get(ch.schema_id)
        entry = {
            "topic": ch.topic,
            "type": type_name(sc.schemas, ch),
            "message_encoding": ch.message_encoding,
            "schema_encoding": schema.encoding if schema else None,
            "messages": int(lt.shape[0]) if lt.shape[0] else int(sc.counts.get(cid, 0)),
            "readable": kind is not None,
            "kind": kind,
        }
        if lt.shape[0]:
            duration = (int(lt[-1]) - int(lt[0])) / 1e9
            entry["start_ns"] = int(lt[0])
            entry["duration_s"] = duration
            entry["rate_hz"] = (lt.shape[0] - 1) / duration if duration > 0 else None
        if kind == "joint" and sc.datas.get(cid):
            entry.update(_joint_sets(rec, ch))
        entries.append(entry)
    if topic is not None and not entries:
        listing = ", ".join(sorted({c.topic for c in sc.channels.values()})) or "none"
        raise DataError(f"{rec.name}: no topic {topic!r}; topics: {listing}")
    return entries


def _joint_sets(rec, ch) -> dict:
    """``joints`` (the set read by default) and ``joint_sets`` (each with its rate)."""
    from dmpctl.io.jointsets import joint_sets
    from dmpctl.io.msgdecode import joint_groups

    sc = rec.scan
    lt = np.array(sc.log_times[ch.id], dtype=np.int64)
    schema = sc.schemas[ch.schema_id]
    where = f"{rec.name}:{ch.topic}"
    try:
        groups, _, _ = joint_groups(
            ch.message_encoding, schema, lt, sc.datas[ch.id], where, rec.factories
        )
    except DataError as e:
        return {"joints_error": str(e)}
    sets = joint_sets(groups, lt)
    out = {"joints": list(sets[0].names)}
    if len(sets) > 1:
        out["joint_sets"] = [
            {"joints": list(js.names), "messages": js.messages, "rate_hz": js.rate_hz}
            for js in sets
        ]
    return out


def _tf_tree(rec) -> dict:
    from dmpctl.io.tf import tree

    try:
        links = tree(rec)
    except DataError as e:
        return {"tf_error": str(e)}
    return {"tf": links} if links else {}


def _inspect_mcap(data: bytes, name: str, topic: str | None) -> dict:
    from dmpctl.io.mcap import scan
    from dmpctl.io.msgdecode import Factories
    from dmpctl.io.recording import Recording

    found = _times_from_summary(data)
    # the contents are complete only once every chunk's CRC has been checked, as learning
    # does; this scan also keeps the joint and TF messages inspect decodes
    sc = scan(data, keep=_detail)
    if found is not None:
        reader, summary, times = found
        sc.channels, sc.schemas = summary.channels, summary.schemas
        header = None
        try:
            header = reader.get_header()
        except Exception:  # noqa: BLE001 - the header is informative only
            pass
    else:
        full = scan(data, keep=lambda ch, schema: True)
        if full.bad_magic:
            raise DataError(f"{name}: not an MCAP file (bad magic)")
        if full.error and not full.channels:
            raise DataError(
                f"{name}: truncated or corrupt MCAP, nothing could be read ({full.error})"
            )
        header = full.header
        times = {cid: np.array(v, dtype=np.int64) for cid, v in full.log_times.items()}
    rec = Recording(sc, name, "", "mcap", Factories())
    topics = _topic_entries(rec, times, topic)
    out = {
        "summary": found is not None,
        "complete": sc.error is None,
        "profile": getattr(header, "profile", None),
        "library": getattr(header, "library", None),
        "messages": int(sum(t["messages"] for t in topics)),
        "topics": topics,
    }
    _add_span(out, times)
    if found is None and sc.error:
        out["damage"] = sc.error
    return {**out, **_tf_tree(rec)}


def _add_span(out: dict, times: dict) -> None:
    all_times = [np.asarray(v, dtype=np.int64) for v in times.values() if len(v)]
    if all_times:
        lt = np.concatenate(all_times)
        out["start_ns"] = int(lt.min())
        out["duration_s"] = (int(lt.max()) - int(lt.min())) / 1e9


def inspect_bag(path, topic: str | None = None) -> dict:
    """Summarize a ROS bag (:mod:`dmpctl.io.rosbag`) as :func:`inspect_file` does an MCAP
    file, plus its ``storage``, ``files`` and ``compression``."""
    from dmpctl.io.common import display_name
    from dmpctl.io.recording import Recording
    from dmpctl.io.rosbag import scan_bag

    name = display_name(path)
    sc, info, decoders = scan_bag(path, keep=_detail, all_times=True)
    fmt = "rosbag1" if info["storage"] == "rosbag1" else "rosbag2"
    rec = Recording(sc, name, info["sha256"], fmt, decoders)
    topics = _topic_entries(rec, sc.all_times, topic)
    out = {"path": name, "format": fmt, **{k: v for k, v in info.items() if k != "sha256"}}
    out["sha256"] = info["sha256"]
    out["topics"] = topics
    return {**out, **_tf_tree(rec)}
