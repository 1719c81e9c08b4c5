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
    """Where a primitive came from: its demonstrations and the learn options."""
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
            "storage",
            "frame",
            "base",
        ):
            if key in d.meta:
                entry[key] = d.meta[key]
        sources.append(entry)
    return {
        "sources": sources,
        "options": dict(options),
        "dmpctl_version": __version__,
    }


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


def load_primitive(library, name: str):
    """Primitive ``name`` from ``library`` (a :class:`dmpctl.storage.Library`)."""
    record = library.get(name)
    return primitive_from_record(record, where=f"{library.path}: {name}")
