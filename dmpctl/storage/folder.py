"""Folder libraries: immutable HDF5 segments and a manifest (docs/library-format.md).

A single-file library copies the whole file on every write (so that a writer killed at
any moment leaves a complete library); at 10,000 primitives that is a quarter of a second
per write and it grows with the library. A folder library writes only what a write adds::

    FOLDER/
      manifest.json             {"format": "dmpctl-library-folder", "format_version": 1,
                                 "next": N, "segments": ["seg-0000000001.h5", ...]}
      seg-0000000001.h5         a library file (format version 1), oldest first
      manifest.json.lock        the writers' lock

Each segment is a complete single-file library holding the entries one write (or one
merge) stored, and, in its root attribute ``removed``, the names (JSON
``{"primitives": [...], "tasks": [...]}``) that it deletes from older segments. A name
resolves to the newest segment that stores or removes it. A write adds one segment and
atomically replaces the manifest; segments that no manifest lists are debris of a killed
writer, deleted by the next one. Merges keep the number of segments logarithmic in the
number of entries (:mod:`dmpctl.storage.folder_tx`).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Iterator, Mapping
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

from dmpctl.errors import LibraryError
from dmpctl.storage.names import NAMESPACES, check_name, check_namespace, not_found
from dmpctl.storage.record import Record
from dmpctl.storage.view import View, resolve_namespace, summary_row

MANIFEST = "manifest.json"
FORMAT = "dmpctl-library-folder"
FORMAT_VERSION = 1
SEGMENT_NAME = re.compile(r"seg-\d{10}\.h5")
#: The root attribute of a segment naming what it removes from older segments.
REMOVED_ATTR = "removed"
#: The manifest's optional key: each segment's first and last name (stored or removed).
RANGES = "ranges"
# A reader whose segments a writer merged away between reading the manifest and
# opening them reads the new manifest: a few tries, then the error.
OPEN_TRIES = 5


def is_folder_library(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` names a folder library: a folder holding a manifest, or a name
    ending in ``/`` (a new one; any other folder is refused as not a library file)."""
    text = os.fspath(path)
    return text.endswith(("/", os.sep)) or os.path.isfile(os.path.join(text, MANIFEST))


def not_a_folder(shown: object) -> LibraryError:
    """The error for a folder library's path (``x/``) that is a library file."""
    return LibraryError(f"{shown}: is a library file, not a folder library (drop the trailing /)")


def segment_name(number: int) -> str:
    return f"seg-{number:010d}.h5"


def read_manifest(folder: Path, shown: object) -> dict[str, Any] | None:
    """The manifest of ``folder`` (None: no manifest yet, an empty library), checked."""
    path = folder / MANIFEST
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise LibraryError(f"{shown}: cannot read {MANIFEST} ({exc})") from None
    try:
        manifest = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise LibraryError(f"{shown}: {MANIFEST} is not JSON ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise LibraryError(f"{shown}: not a dmpctl folder library ({MANIFEST} has no format)")
    version = manifest.get("format_version")
    if version != FORMAT_VERSION:
        raise LibraryError(
            f"{shown}: folder library format version {version!r} is not supported "
            f"(this dmpctl reads version {FORMAT_VERSION})"
        )
    segments, nxt = manifest.get("segments"), manifest.get("next")
    if (
        not isinstance(segments, list)
        or not all(isinstance(s, str) and SEGMENT_NAME.fullmatch(s) for s in segments)
        or len(set(segments)) != len(segments)
        or not isinstance(nxt, int)
        or isinstance(nxt, bool)
    ):
        raise LibraryError(f"{shown}: {MANIFEST} is malformed (segments or next)")
    if not _good_ranges(manifest.get(RANGES, {})):
        raise LibraryError(f"{shown}: {MANIFEST} is malformed ({RANGES})")
    return manifest


def _good_ranges(ranges: object) -> bool:
    """``{segment: {namespace: [first, last] or None}}``, every namespace given."""

    def good(span: object) -> bool:
        return span is None or (
            isinstance(span, list) and len(span) == 2 and all(isinstance(n, str) for n in span)
        )

    return isinstance(ranges, dict) and all(
        isinstance(r, dict) and set(r) == set(NAMESPACES) and all(map(good, r.values()))
        for r in ranges.values()
    )


def in_range(ranges: Mapping | None, namespace: str, names: Iterable[str]) -> bool:
    """Whether a segment whose manifest range is ``ranges`` (None: not known) may store
    or remove one of ``names`` of ``namespace``."""
    if ranges is None:
        return True
    first_last = ranges[namespace]
    return first_last is not None and any(first_last[0] <= n <= first_last[1] for n in names)


def span(names: Iterable[str]) -> list[str] | None:
    """``[first, last]`` of ``names`` in sorted order (None: there are none)."""
    names = list(names)
    return [min(names), max(names)] if names else None


def read_removed(f, shown: object) -> dict[str, set[str]]:
    """The names a segment removes from older ones, by namespace."""
    from dmpctl.storage import codec

    out: dict[str, set[str]] = {ns: set() for ns in NAMESPACES}
    if REMOVED_ATTR not in f.attrs:
        return out
    try:
        removed = json.loads(codec.decode_str(f.attrs[REMOVED_ATTR]))
        for ns, names in removed.items():
            out[check_namespace(ns)] = {check_name(n, LibraryError) for n in names}
    except (ValueError, TypeError, AttributeError, RecursionError) as exc:
        raise LibraryError(f"{shown}: malformed attribute {REMOVED_ATTR!r} ({exc})") from None
    return out


class Segment(View):
    """One open segment: a :class:`View` of its file, the names it removes, its listing.

    Its format is checked when it is first consulted, not when it is opened: a lookup
    that a newer segment decides never reads the older ones.
    """

    def __init__(self, f, shown: object, *, new: bool = False, names=None) -> None:
        super().__init__(f, {ns: {} for ns in NAMESPACES} if new else None, shown)
        self.span: dict[str, list[str] | None] | None = names  # the manifest's range
        empty: dict[str, set[str]] = {ns: set() for ns in NAMESPACES}
        self._removed: dict[str, set[str]] | None = empty if new else None
        self._tables: dict[str, Any] = {}
        self._new = new

    def _check(self) -> None:
        if self._removed is None:
            from dmpctl.storage import codec

            codec.check_format(self._f, f"{self._shown}/{os.path.basename(self._f.filename)}")
            self._removed = read_removed(self._f, self._shown)

    @property
    def removed(self) -> dict[str, set[str]]:
        self._check()
        return self._removed

    @property
    def _index(self) -> dict[str, dict[str, dict]]:
        self._check()
        return super()._index

    def _has(self, name: str, namespace: str) -> bool:
        self._check()
        return super()._has(name, namespace)

    def summary(self, name: str, *, namespace: str = "primitives") -> dict[str, Any]:
        """The entry's listing row, from its own group (not the segment's whole index)."""
        if self._loaded is not None:
            return super().summary(name, namespace=namespace)
        record, index = self.read_entry(name, namespace)
        return summary_row(name, {**index, "kind": record.kind})

    def decides(self, name: str, namespace: str) -> bool:
        """Whether this segment stores or removes ``name`` (so older ones do not matter)."""
        if not in_range(self.span, namespace, (name,)):  # outside its range: not read at all
            return False
        return name in self.removed[namespace] or self._has(name, namespace)

    def table(self, namespace: str):
        """The listing rows of ``namespace`` (:mod:`~dmpctl.storage.columns`): the stored
        ``/listing`` if it is there and current, else made from the JSON index."""
        from dmpctl.storage import codec, columns

        if self._new:  # being written: its entries change
            return columns.to_table(self._index[namespace])
        if self.span is not None and self.span[namespace] is None:
            return columns.to_table({})  # its manifest range: it holds none of them
        if namespace not in self._tables:
            self._check()
            with codec.damage_as_library_error(self._shown):
                stored = columns.read_listing(self._f, namespace)
            if stored is None:
                stored = columns.to_table(self._index[namespace])
            self._tables[namespace] = stored
        return self._tables[namespace]


class FolderView(View):
    """Reads over a folder library's segments, the newest deciding (the methods of View).

    A view of only the segments that may decide some names (``partial``: the folder,
    :func:`reading`'s ``only``) answers ``get``, ``exists`` and ``summary`` for those
    names; a name it does not find is looked up in a full view for the suggestions.
    """

    def __init__(self, segments: list[Segment], shown: Path, partial: Path | None = None):
        super().__init__(None, None, shown)
        self._segments = segments
        self._partial = partial
        self._forget()

    def _forget(self) -> None:
        """Drop what was derived from the segments (a transaction changed them)."""
        self._merged: dict[str, dict[str, dict]] | None = None
        self._listing: dict[str, Any] = {}

    def table(self, namespace: str):
        """The live entries' listing rows of ``namespace``, sorted by name."""
        from dmpctl.storage.columns import merged

        if self._partial is not None:
            raise RuntimeError("a folder view opened for some names does not list")
        if namespace not in self._listing:
            segments = self._segments
            self._listing[namespace] = merged(
                [seg.table(namespace) for seg in segments],
                [seg.removed[namespace] for seg in segments],
            )
        return self._listing[namespace]

    @property
    def _index(self) -> dict[str, dict[str, dict]]:
        if self._merged is None:
            from dmpctl.storage.columns import entries

            self._merged = {ns: entries(self.table(ns)) for ns in NAMESPACES}
        return self._merged

    def names(self, kind: str | None = None, *, namespace: str | None = None) -> list[str]:
        from dmpctl.storage.columns import names

        table = self.table(resolve_namespace(kind, namespace))
        if kind is not None:
            table = table[table["kind"] == kind.encode()]
        return names(table)

    def _owner(self, name: str, namespace: str) -> Segment | None:
        check_name(name)
        check_namespace(namespace)
        for seg in reversed(self._segments):
            if seg.decides(name, namespace):
                return None if name in seg.removed[namespace] else seg
        return None

    def _missing(self, name: str, namespace: str):
        if self._partial is not None:  # the close names come from every segment
            with reading(self._partial, self._shown) as full:
                return full._missing(name, namespace)
        return not_found(name, namespace, self._shown, self.names(namespace=namespace))

    def exists(self, name: str, *, namespace: str = "primitives") -> bool:
        return self._owner(name, namespace) is not None

    def summary(self, name: str, *, namespace: str = "primitives") -> dict[str, Any]:
        seg = self._owner(name, namespace)
        if seg is None:
            raise self._missing(name, namespace)
        return seg.summary(name, namespace=namespace)

    def read_entry(self, name: str, namespace: str) -> tuple[Record, dict]:
        seg = self._owner(name, namespace)
        if seg is None:
            raise self._missing(name, namespace)
        return seg.read_entry(name, namespace)


def open_segments(
    folder: Path, names: list[str], shown: object, stack: ExitStack, ranges: Mapping = {}
) -> list:
    """The segments ``names`` of ``folder``, open read-only, closed with ``stack``; each
    is checked when first consulted, and knows its range (``ranges``) if given."""
    from dmpctl.storage import codec

    with ExitStack() as opened:  # closes what was opened if one fails
        segments = []
        for name in names:  # opened now: a snapshot, whatever merges do meanwhile
            f = opened.enter_context(codec.open_file(folder / name, "r", f"{shown}/{name}"))
            segments.append(Segment(f, shown, names=ranges.get(name)))
        stack.enter_context(opened.pop_all())
    return segments


def open_current(
    folder: Path, shown: object, stack: ExitStack, only: tuple[str, Iterable[str]] | None = None
) -> tuple[dict | None, list]:
    """The manifest in force and its segments (retried if a writer's merge raced the read);
    with ``only`` (a namespace and names), only the segments that may decide those names,
    by their ranges in the manifest."""
    for attempt in range(OPEN_TRIES):
        manifest = read_manifest(folder, shown)
        names = [] if manifest is None else manifest["segments"]
        ranges = {} if manifest is None else manifest.get(RANGES, {})
        if only is not None:
            names = [n for n in names if in_range(ranges.get(n), *only)]
        try:
            return manifest, open_segments(folder, names, shown, stack, ranges)
        except LibraryError:
            if attempt + 1 < OPEN_TRIES and not all((folder / n).exists() for n in names):
                continue  # merged away after the manifest was read: read the new one
            raise
    raise AssertionError("unreachable")


@contextmanager
def reading(
    folder: Path, shown: Path, only: tuple[str, Iterable[str]] | None = None
) -> Iterator[FolderView]:
    """A :class:`FolderView` of the library in force; with ``only`` (a namespace and some
    names), a partial one, of the segments that may decide them (a lookup opens one
    segment of many)."""
    if not folder.is_dir():
        if folder.exists():
            raise not_a_folder(shown)
        raise LibraryError(f"{shown}: no such library folder")
    with ExitStack() as stack:
        _, segments = open_current(folder, shown, stack, only)
        yield FolderView(segments, shown, None if only is None else folder)


def write_manifest(folder: Path, segments: list[str], nxt: int, ranges: Mapping = {}) -> None:
    """Atomically replace the manifest (temp file, fsync, rename, fsync of the folder);
    ``ranges``: the known ranges of some segments (:data:`RANGES`)."""
    from dmpctl.storage.atomic import new_temp

    manifest = {"format": FORMAT, "format_version": FORMAT_VERSION, "next": nxt}
    manifest["segments"] = segments
    known = {seg: ranges[seg] for seg in segments if seg in ranges}
    if known:
        manifest[RANGES] = known
    pending = new_temp(folder / MANIFEST, shown=folder)
    try:
        text = json.dumps(manifest, indent=1)
        with open(pending.path, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")
    except BaseException:
        pending.discard()
        raise
    pending.commit()


def sizes(folder: Path, names: list[str]) -> Mapping[str, int]:
    """Bytes of each segment."""
    return {n: os.path.getsize(folder / n) for n in names}
