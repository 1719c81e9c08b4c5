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
    sources = (meta.get("provenance") or {}).get("sources") or []
    frame = next((s["frame_id"] for s in sources if isinstance(s.get("frame_id"), str)), None)
    start = next((s["start"] for s in sources if isinstance(s.get("start"), dict)), None)
    try:
        ns = None if start is None else int(start["sec"]) * 10**9 + int(start["nanosec"])
    except (KeyError, TypeError, ValueError):
        ns = None  # written by another tool: no start rather than a wrong one
    return frame or None, ns


def recorded_tool(meta: Mapping[str, Any]) -> tuple[str | None, str | None]:
    """``(frame, base)`` of a pose primitive: the link whose pose was demonstrated
    (``learn --frame``) and the frame the poses are expressed in (``--base``, else the
    messages' ``frame_id``); None for what no source records."""
    sources = (meta.get("provenance") or {}).get("sources") or []

    def first(key: str) -> str | None:
        return next((s[key] for s in sources if isinstance(s.get(key), str) and s[key]), None)

    return first("frame"), first("base") or first("frame_id")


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


def checked_entry(name: str, record, index: dict) -> dict:
    """Validate an entry read from outside (``dmpctl import``); return the index to store.

    A primitive must rebuild through its kind (an unknown gate or a weight matrix of the
    wrong shape is refused before it is stored) and gets the index its own fields give:
    the document's index is a listing, not a source of truth. A task must parse as a
    task; its index (durations come from its primitives) is kept.
    """
    from dmpctl.errors import DataError

    if record.namespace == "tasks":
        from dmpctl.tasks.model import task_from_record

        task_from_record(record, name, where=f"task {name!r}")
        return index
    try:
        prim = primitive_from_record(record, where=name)
    except LibraryError as e:
        raise DataError(str(e)) from None  # the document is bad, not the library
    return primitive_index(prim, record)


def load_primitive(library, name: str):
    """Primitive ``name`` from ``library`` (a :class:`dmpctl.storage.Library`)."""
    return load_entry(library, name)[0]


def load_entry(library, name: str):
    """Primitive ``name`` from ``library`` and its stored meta (robot, provenance), from
    one read."""
    record = library.get(name)
    return primitive_from_record(record, where=f"{library.path}: {name}"), record.meta
