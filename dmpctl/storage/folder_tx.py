"""Writes to a folder library: one new segment per transaction, then the manifest.

A transaction collects its changes in a new segment file (entries put; names removed
from older segments), fsyncs it and atomically replaces the manifest: a writer killed
at any moment leaves the old manifest (and a segment no manifest lists, deleted by the
next writer) or the new one. Merges are tiered: after a write, the newest segments
are merged into one while the segment before them is at most twice their size (and
the result below :data:`MAX_MERGE_BYTES`), so segment sizes at least double going
back in time, a library of n entries has O(log n) segments (plus one per
:data:`MAX_MERGE_BYTES` beyond that), and an entry is copied O(log n) times in its life.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Iterable, Sequence
from contextlib import ExitStack
from pathlib import Path

from dmpctl.errors import LibraryError, UsageError
from dmpctl.storage import atomic
from dmpctl.storage.columns import write_listing
from dmpctl.storage.folder import (
    MANIFEST,
    RANGES,
    REMOVED_ATTR,
    SEGMENT_NAME,
    FolderView,
    Segment,
    not_a_folder,
    open_current,
    read_manifest,
    segment_name,
    span,
    write_manifest,
)
from dmpctl.storage.names import NAMESPACES, check_name, check_namespace
from dmpctl.storage.record import dumps
from dmpctl.storage.transaction import Writes, exists_error, leave_writer

#: The target name of a merge's temp file (``.merging.h5.tmp-<pid>.<host>-...``): a writer
#: deletes those of merges whose process has died.
MERGING = "merging.h5"
#: Merge the newest segments while the one before them is at most this many times their size.
MERGE_RATIO = 2.0
#: ... and while the merged segment stays below this size: merging copies every entry
#: (about a millisecond each), so a fleet's library keeps segments of this size
#: (tens of thousands of primitives each) rather than copying millions again and again.
MAX_MERGE_BYTES = 256 << 20


class FolderTransaction(Writes, FolderView):
    """A locked, mutable view of a folder library (use :meth:`Library.transaction`).

    Reads see the transaction's own changes; leaving the ``with`` block normally
    commits them all at once, an exception discards them all.
    """

    def __init__(self, folder: Path, *, lock_timeout: float, create_folder: bool) -> None:
        super().__init__([], folder)
        self.path = folder
        self.lock_timeout = lock_timeout
        self.create_folder = create_folder
        self._key = os.path.realpath(folder)
        self._stack = ExitStack()
        self._lock: atomic.FileLock | None = None
        self._new: Segment | None = None  # the segment this transaction writes
        self._live: list[str] = []
        self._next = 1
        self._dirty = self._broken = self._merge_all = False
        self._adopted: list = []  # task segments to list at commit (adopt)
        self._due: list[str] = []  # segments to merge once this write is committed

    # -- life cycle -----------------------------------------------------------------

    def _open(self) -> None:
        from dmpctl.storage.jobfiles import clean_dead_jobs

        folder = self._real = Path(self._key)
        make_folder(folder, self.path, self.create_folder)
        self._lock = atomic.FileLock(folder / MANIFEST, self.lock_timeout, shown=self.path)
        self._lock.acquire()
        atomic.clean_stale_temps(folder / MANIFEST)
        atomic.clean_stale_temps(folder / MERGING)
        clean_dead_jobs(folder)
        manifest, self._segments = open_current(folder, self.path, self._stack)
        self._ranges: dict = {}  # the manifest's ranges of segments (folder.RANGES)
        if manifest is not None:
            self._live, self._next = list(manifest["segments"]), manifest["next"]
            self._ranges = dict(manifest.get(RANGES, {}))
        _delete(folder, _debris(folder, self._live))

    def __exit__(self, exc_type, exc, tb) -> None:
        super().__exit__(exc_type, exc, tb)
        if exc_type is None and self._due:
            merge_later(self._real, self._due, self.path, self.lock_timeout)

    def _finish(self) -> None:
        self._stack.close()
        if self._new is not None:
            _delete(self._real, [self._new_name])  # not committed: debris
            self._new = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None
        leave_writer(self._key)

    def _commit(self) -> None:
        if not (self._dirty or self._merge_all):
            return
        folder, live = self._real, list(self._live)
        ranges = dict(self._ranges)
        nxt = self._next
        if self._new is not None:
            ranges[self._new_name] = _seal(self._new)
            live.append(self._new_name)
            nxt += 1
        self._stack.close()  # every segment is re-opened read-only for a merge
        self._new = None
        for part in self._adopted:  # renamed to the next numbers, listed by this manifest
            os.replace(folder / part.file, folder / segment_name(nxt))
            ranges[segment_name(nxt)] = part.span
            live.append(segment_name(nxt))
            nxt += 1
        nxt = max(nxt, self._next + 1)
        # An adopted job's segments wait for a later write's merge (copying them here
        # would put the job's whole size back on the client).
        start = len(live) - 1 if self._adopted else _merge_start(folder, live, self._merge_all)
        old = []
        if self._merge_all:  # asked for: done now, under the lock
            merged = segment_name(nxt)
            nxt += 1
            ranges[merged] = merge_segments(
                folder, live, folder / merged, drop_removed=True, shown=self.path
            )
            old, live = live, [merged]
        elif start < len(live) - 1:
            self._due = live[start:]  # merged after the lock is released
        write_manifest(folder, live, nxt, ranges)
        _delete(folder, old)

    # -- changes --------------------------------------------------------------------

    def _changing(self) -> Segment:
        from dmpctl.storage import codec

        self._check_open()
        if self._new is None:
            self._new_name = segment_name(self._next)
            f = self._stack.enter_context(codec.create_file(self._real / self._new_name))
            self._new = Segment(f, self.path, new=True)
            self._segments = [*self._segments, self._new]
        self._dirty = True
        self._forget()
        return self._new

    def adopt(self, parts: Sequence, names: Iterable[str], *, replace: bool = False) -> None:
        """List the task segments ``parts`` (:class:`~dmpctl.storage.adopt.TaskSegment`,
        files in the folder, primitives ``names`` together) at commit, newest last.

        If any of ``names`` exists and not ``replace``, EntryExistsError names them all
        and nothing is adopted (the caller deletes the files).
        """
        self._check_open()
        if not replace:
            taken = [n for n in names if self.exists(n)]
            if taken:
                raise exists_error(taken, "primitives", self.path)
        if parts:  # nothing learned: nothing written
            self._adopted = [*self._adopted, *parts]
            self._dirty = True

    def compact(self) -> None:
        """Merge every segment into one at commit."""
        self._merge_all = True

    def _check_open(self) -> None:
        if self._lock is None:
            raise UsageError(f"{self.path}: the transaction is not open")

    def _write(self, plan) -> None:
        from dmpctl.storage import codec

        seg = self._changing()
        try:
            codec.write_entries(seg._f, plan, seg._loaded)
        except BaseException:
            self._broken = True
            raise
        for name, _, namespace, _ in plan:
            seg.removed[namespace].discard(name)  # stored again: no longer removed

    def remove_many(self, names: Iterable[str], *, namespace: str = "primitives") -> None:
        """Delete several entries; if any is missing, NotFoundError and nothing is deleted."""
        check_namespace(namespace)
        names = list(dict.fromkeys(names))
        for name in names:
            if not self.exists(check_name(name), namespace=namespace):
                raise self._missing(name, namespace)
        seg = self._changing()
        for name in names:
            if name in seg._loaded[namespace]:
                del seg._f[namespace][name]
                del seg._loaded[namespace][name]
            seg.removed[namespace].add(name)

    def rename(
        self, old: str, new: str, *, namespace: str = "primitives", replace: bool = False
    ) -> None:
        """Rename entry ``old`` to ``new`` (EntryExistsError if ``new`` exists, unless replace)."""
        record, summary = self.read_entry(check_name(old), check_namespace(namespace))
        if check_name(new) == old:
            return
        if self.exists(new, namespace=namespace) and not replace:
            raise exists_error([new], namespace, self.path)
        self.put_many({new: record}, replace=True, index={new: summary})
        self.remove_many([old], namespace=namespace)


def _spans(stored: dict[str, Iterable[str]], removed: dict[str, Iterable[str]]) -> dict:
    """A segment's range in the manifest: first and last name it stores or removes."""
    return {ns: span([*stored[ns], *removed[ns]]) for ns in NAMESPACES}


def _seal(seg: Segment) -> dict:
    """Write a new segment's index and removals, close and fsync it; return its range."""
    return seal(seg._f, seg._loaded, {ns: sorted(seg.removed[ns]) for ns in NAMESPACES})


def seal(f, index: dict, removed: dict[str, list[str]]) -> dict:
    """Write the open new segment ``f``'s ``index``, listing and ``removed`` names, close
    and fsync it; return its range (for the manifest)."""
    from dmpctl.storage import codec

    codec.write_index(f, index)
    write_listing(f, index)
    f.attrs[REMOVED_ATTR] = codec.fixed_str(dumps(removed))
    path = f.filename
    f.close()
    _fsync(path)
    return _spans(index, removed)


def make_folder(folder: Path, shown: object, create_folder: bool) -> None:
    """Make the folder of a new folder library (its parent must exist unless
    ``create_folder``); LibraryError if ``folder`` is a file."""
    if folder.exists() and not folder.is_dir():
        raise not_a_folder(shown)
    if not folder.is_dir():
        atomic.check_folder(folder, create_folder)
        try:
            folder.mkdir(exist_ok=True)  # another first writer may have made it
        except OSError as exc:
            raise LibraryError(f"{shown}: cannot create the folder ({exc.strerror})") from None


def _merge_start(folder: Path, live: list[str], merge_all: bool) -> int:
    """The first of the newest segments to merge (``len(live) - 1``: none)."""
    if merge_all:
        return 0
    size = [os.path.getsize(folder / n) for n in live]
    start = len(live) - 1
    total = size[start] if live else 0
    while (
        start > 0
        and size[start - 1] <= MERGE_RATIO * total
        and total + size[start - 1] <= MAX_MERGE_BYTES
    ):
        start -= 1
        total += size[start]
    return start


def merge_segments(
    folder: Path, names: list[str], path: Path, *, drop_removed: bool, shown
) -> dict:
    """Write the segment file ``path`` holding what ``names`` (oldest first) hold together;
    return its range (for the manifest).

    With ``drop_removed`` (the oldest segment is among them) removals are applied and
    forgotten; otherwise the merged segment keeps removing them from older segments.
    Every object copied is checked first (:func:`~dmpctl.storage.checks.check_tree`).
    """
    from dmpctl.storage import codec
    from dmpctl.storage.checks import check_tree
    from dmpctl.storage.folder import open_segments

    with ExitStack() as stack:
        segments = open_segments(folder, names, shown, stack)
        owner: dict[str, dict[str, Segment]] = {ns: {} for ns in NAMESPACES}
        removed: dict[str, set[str]] = {ns: set() for ns in NAMESPACES}
        for seg in segments:
            check_tree(seg._f)
            for ns in NAMESPACES:
                for name in seg.removed[ns]:
                    owner[ns].pop(name, None)
                    removed[ns].add(name)
                for name in seg._index[ns]:
                    owner[ns][name] = seg
                    removed[ns].discard(name)
        try:
            with codec.create_file(path) as dst:
                index = {ns: {} for ns in NAMESPACES}
                for ns in NAMESPACES:
                    for name, seg in owner[ns].items():
                        seg._f.copy(seg._f[ns][name], dst[ns], name=name)
                        index[ns][name] = seg._index[ns][name]
                codec.write_index(dst, index)
                write_listing(dst, index)
                kept = {} if drop_removed else {ns: sorted(removed[ns]) for ns in NAMESPACES}
                dst.attrs[REMOVED_ATTR] = codec.fixed_str(dumps(kept))
            _fsync(path)
            return _spans(index, {ns: kept.get(ns, []) for ns in NAMESPACES})
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(path)
            raise


def merge_later(folder: Path, names: list[str], shown, timeout: float) -> None:
    """Merge segments ``names`` of a committed write without holding the lock, then swap
    the merged segment in under the lock if they are all still listed, in order.

    Other writers go on meanwhile (a merge copies every entry, about a millisecond each).
    A merge overtaken by another writer's changes nothing; one that fails only warns.
    """
    pending = atomic.new_temp(folder / MERGING, shown=shown)
    try:
        first = _position(folder, names, shown)
        if first is None:
            return
        merged_range = merge_segments(
            folder, names, pending.path, drop_removed=first == 0, shown=shown
        )
        lock = atomic.FileLock(folder / MANIFEST, timeout, shown=shown)
        lock.acquire()
        try:
            first = _position(folder, names, shown)
            if first is None:
                return  # another writer merged them meanwhile
            manifest = read_manifest(folder, shown)
            live, merged = manifest["segments"], segment_name(manifest["next"])
            os.replace(pending.path, folder / merged)
            live = [*live[:first], merged, *live[first + len(names) :]]
            ranges = {**manifest.get(RANGES, {}), merged: merged_range}
            write_manifest(folder, live, manifest["next"] + 1, ranges)
        finally:
            lock.release()
        _delete(folder, names)
    except (LibraryError, OSError) as exc:
        if _position(folder, names, shown) is not None:  # not just overtaken
            message = f"{shown}: segments not merged (the write is committed): {exc}"
            warnings.warn(message, stacklevel=3)
    finally:
        pending.discard()


def _position(folder: Path, names: list[str], shown) -> int | None:
    """Where the run ``names`` starts in the manifest in force (None: no longer listed)."""
    try:
        manifest = read_manifest(folder, shown)
    except LibraryError:
        return None
    live = manifest["segments"] if manifest else []
    first = live.index(names[0]) if names[0] in live else -1
    return first if first >= 0 and live[first : first + len(names)] == names else None


def _debris(folder: Path, live: list[str]) -> list[str]:
    """Segment files no manifest lists: left by a writer killed before its manifest."""
    listed = set(live)
    return [n for n in os.listdir(folder) if SEGMENT_NAME.fullmatch(n) and n not in listed]


def _delete(folder: Path, names: list[str]) -> None:
    for name in names:
        try:
            os.unlink(folder / name)
        except FileNotFoundError:
            pass


def _fsync(path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
