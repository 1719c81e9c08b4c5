"""Primitives as library records: conversion, provenance and loading.

A learned primitive becomes a :class:`dmpctl.storage.Record` whose ``data`` is
exactly the primitive's ``to_mapping()`` and whose ``meta`` holds provenance,
fit quality and tags. Loading dispatches on the record's kind through the registry
(:mod:`dmpctl.kinds`); nothing named in a file is ever imported.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from typing import Any

from dmpctl.errors import LibraryError
from dmpctl.version import __version__


def created_timestamp() -> str:
    """UTC creation time; ``SOURCE_DATE_EPOCH`` makes it reproducible (as for builds)."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    t = float(epoch) if epoch else time.time()
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t))


def provenance(demos: Sequence, options: Mapping[str, Any]) -> dict:
    """Where a primitive came from: its demonstrations and the learn options.

    A source records the frame its messages were recorded in (``frame_id``) and when the
    demonstration started (``start``: ``{"sec", "nanosec"}`` since the epoch, the
    recording's start plus the first kept sample's time) when its reader knows them.
    """
    sources = []
    for d in demos:
        entry = {"source": d.source}
        for key in (
            "path",
            "sha256",
            "topic",
            "columns",
            "type",
            "demo",
            "time_unit",
            "frame_id",
            "storage",
            "frame",
            "base",
        ):
            if key in d.meta:
                entry[key] = d.meta[key]
        if "t0_ns" in d.meta and d.n_steps:
            start = int(d.meta["t0_ns"]) + round(float(d.t[0]) * 1e9)
            entry["start"] = {"sec": start // 10**9, "nanosec": start % 10**9}
        sources.append(entry)
    return {
        "sources": sources,
        "options": dict(options),
        "dmpctl_version": __version__,
    }


def recorded_origin(meta: Mapping[str, Any]) -> tuple[str | None, int | None]:
    """``(frame_id, start in ns since the epoch)`` of a primitive's first demonstration.

    Read from the provenance of a record's ``meta``: the first source that names a frame,
    and the first that has a start; None for what no source records (a CSV file has
    neither, nor has a primitive stored before dmpctl recorded them).
    """
    start = _first_source(meta, "start", dict)
    try:
        ns = None if start is None else int(start["sec"]) * 10**9 + int(start["nanosec"])
    except (KeyError, TypeError, ValueError):
        ns = None  # written by another tool: no start rather than a wrong one
    return _first_source(meta, "frame_id"), ns


def recorded_tool(meta: Mapping[str, Any]) -> tuple[str | None, str | None]:
    """``(frame, base)`` of a pose primitive: the link whose pose was demonstrated
    (``learn --frame``) and the frame the poses are expressed in (``--base``, else the
    messages' ``frame_id``); None for what no source records."""
    base = _first_source(meta, "base") or _first_source(meta, "frame_id")
    return _first_source(meta, "frame"), base


def _first_source(meta: Mapping[str, Any], key: str, kind: type = str) -> Any:
    """``key`` of the first provenance source that records it (a non-empty ``kind``)."""
    sources = (meta.get("provenance") or {}).get("sources") or []
    return next((s[key] for s in sources if isinstance(s.get(key), kind) and s[key]), None)


def record_from_primitive(prim, *, meta: Mapping[str, Any]):
    """The library record of a primitive (``data`` = ``prim.to_mapping()``)."""
    from dmpctl.storage import Record

    return Record(kind=prim.kind, data=prim.to_mapping(), meta=dict(meta))


def primitive_from_record(record, where: str = ""):
    """Rebuild a primitive from its record; LibraryError for anything malformed."""
    from dmpctl import kinds
    from dmpctl.errors import DataError

    if not kinds.known(record.kind):
        raise LibraryError(f"{where}: primitive kind {record.kind!r} is not supported")
    try:
        return kinds.get(record.kind).primitive.from_mapping(record.data, where=where)
    except DataError as e:
        raise LibraryError(str(e)) from None


def primitive_index(prim, record) -> dict[str, Any]:
    """The listing fields of a primitive's library entry, derived from the primitive."""
    from dmpctl.storage import default_index

    index = {**default_index(record), "n_dims": prim.n_dims, "n_kernels": prim.n_kernels}
    return {**index, **prim.listing()}


def load_primitive(library, name: str):
    """Primitive ``name`` from ``library`` (a :class:`dmpctl.storage.Library`)."""
    return load_entry(library, name)[0]


def load_entry(library, name: str):
    """Primitive ``name`` from ``library`` and its stored meta (robot, provenance), from
    one read."""
    record = library.get(name)
    return primitive_from_record(record, where=f"{library.path}: {name}"), record.meta
