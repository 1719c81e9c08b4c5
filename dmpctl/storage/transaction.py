"""Transactions: every change to a library, made on a copy under a lock, then swapped in."""

from __future__ import annotations

import os
import shutil
import stat
import threading
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from dmpctl.errors import LibraryError, UsageError
from dmpctl.io.atomic import PendingFile
from dmpctl.storage import atomic
from dmpctl.storage.names import NAMESPACES, check_name, check_namespace, list_names, not_found
from dmpctl.storage.record import Index, Indexes, Record, Records, check_index, default_index
from dmpctl.storage.view import View

#: Compact (rewrite) the file at commit when this much of it is free space.
COMPACT_FRACTION = 0.5
COMPACT_MIN_BYTES = 4 << 20


class EntryExistsError(LibraryError):
    """An entry of that name exists and ``replace`` was not given."""


# One writer per library per process at a time: threads queue on a lock, and a
# transaction nested in another on the same file (which would wait on its own
# flock forever) is refused.
_GUARD = threading.Lock()
_THREAD_LOCKS: dict[str, threading.Lock] = {}
_OWNERS: dict[str, int] = {}


def enter_writer(key: str, shown: object, timeout: float) -> None:
    """Wait (up to ``timeout`` s) until no other thread of this process writes library ``key``."""
    with _GUARD:
        if _OWNERS.get(key) == threading.get_ident():
            raise UsageError(f"{shown}: a transaction on this library is already open")
        thread_lock = _THREAD_LOCKS.setdefault(key, threading.Lock())
    if not thread_lock.acquire(timeout=timeout):
        raise LibraryError(f"{shown}: timed out waiting for another thread's write")
    _OWNERS[key] = threading.get_ident()


def leave_writer(key: str) -> None:
    """Let the next thread write library ``key`` (if this thread holds it)."""
    with _GUARD:
        if _OWNERS.get(key) == threading.get_ident():
            del _OWNERS[key]
            _THREAD_LOCKS[key].release()


def check_records(records: Mapping[str, Record], index: Mapping[str, Mapping[str, Any]] | None):
    """``[(name, record, namespace, summary)]`` of a ``put_many``, checked before any write."""
    index = index or {}
    plan = []
    for name, record in records.items():
        check_name(name)
        if not isinstance(record, Record):
            raise UsageError(f"{name!r}: expected a Record, got {type(record).__name__}")
        summary = check_index(index[name]) if name in index else default_index(record)
        plan.append((name, record, record.namespace, summary))
    return plan


class Writes:
    """What both kinds of transaction do alike: the ``with`` block (commit, or discard all
    on an exception) and the one-entry changes. Subclasses provide ``_open``, ``_commit``,
    ``_finish``, ``put_many`` and ``remove_many``, and the attributes set in ``__init__``."""

    path: Path
    lock_timeout: float
    _key: str
    _broken: bool

    def __enter__(self):
        enter_writer(self._key, self.path, self.lock_timeout)
        try:
            self._open()
        except BaseException:
            self._finish()
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                if self._broken:
                    raise LibraryError(
                        f"{self.path}: nothing was written (a change in this "
                        "transaction failed part-way)"
                    )
                self._commit()
        finally:
            self._finish()

    def put(self, name: str, record: Record, *, replace: bool = False, index: Index = None) -> None:
        """Store ``record`` as ``name`` in its kind's namespace (see :meth:`Library.put`)."""
        self.put_many(
            {name: record}, replace=replace, index=None if index is None else {name: index}
        )

    def put_many(self, records: Records, *, replace: bool = False, index: Indexes = None) -> None:
        """Store several records (see :meth:`Library.put_many`)."""
        self._check_open()
        plan = check_records(records, index)
        for namespace in NAMESPACES:
            taken = [n for n, _, ns, _ in plan if ns == namespace and self.exists(n, namespace=ns)]
            if taken and not replace:
                raise exists_error(taken, namespace, self.path)
        self._write(plan)

    def remove(self, name: str, *, namespace: str = "primitives") -> None:
        """Delete one entry; NotFoundError if there is none."""
        self.remove_many([name], namespace=namespace)


class Transaction(Writes, View):
    """A locked, mutable view of a library (use :meth:`Library.transaction`).

    All reads see the transaction's own changes. Leaving the ``with`` block
    normally commits every change at once; an exception discards them all.

    Parameters
    ----------
    path : Path
        The library file (as the user named it: messages show it).
    lock_timeout : float
        Seconds to wait for another writer.
    create_folder : bool
        Create a missing parent folder instead of failing.
    """

    def __init__(self, path: Path, *, lock_timeout: float, create_folder: bool) -> None:
        super().__init__(None, {}, path)
        self.path = path
        self.lock_timeout = lock_timeout
        self.create_folder = create_folder
        self._dirty = False
        self._broken = False
        self._force_compact = False
        self._lock: atomic.FileLock | None = None
        self._temp: PendingFile | None = None
        self._key = os.path.realpath(path)

    # -- life cycle -----------------------------------------------------------------

    def _open(self) -> None:
        from dmpctl.storage import codec

        shown = self.path
        atomic.check_folder(shown, self.create_folder)
        # Write through a symlink to its target (replacing would turn the link
        # into a file), and lock beside the target so all its links share a lock.
        self._real = real = Path(os.path.realpath(shown))
        self._lock = atomic.FileLock(real, self.lock_timeout, shown=shown)
        self._lock.acquire()
        atomic.clean_stale_temps(real)
        try:
            st = os.stat(real)
        except FileNotFoundError:
            st = None
        except OSError as exc:
            raise LibraryError(f"{shown}: cannot read the library ({exc.strerror})") from None
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise LibraryError(f"{shown}: is a folder, not a library file")
        self._temp = atomic.new_temp(real, shown=shown)
        if st is None:
            self._f = codec.create_file(self._temp.path)
            self._loaded = {ns: {} for ns in NAMESPACES}
            return
        # Check the live file read-only first: HDF5 opens some non-HDF5 files
        # (an empty one) for writing as if they were new files.
        with codec.open_file(real, "r", shown) as live:
            codec.check_format(live, shown)
        try:
            # Copying the bytes and changing the copy is much faster than rewriting.
            shutil.copyfile(real, self._temp.path)
        except OSError as exc:
            raise LibraryError(f"{shown}: cannot read the library ({exc.strerror})") from None
        self._f = codec.open_file(self._temp.path, "r+", shown)
        codec.check_format(self._f, shown)
        with codec.damage_as_library_error(shown):
            for namespace in NAMESPACES:
                if namespace not in self._f:
                    self._f.create_group(namespace)
        self._loaded = codec.load_index(self._f, shown)

    def _commit(self) -> None:
        from dmpctl.storage import codec

        if not (self._dirty or self._force_compact):
            return
        with codec.damage_as_library_error(self.path):
            codec.write_index(self._f, self._index)
            free = self._f.id.get_freespace()
            self._f.close()
            self._f = None
            size = os.path.getsize(self._temp.path)
            if self._force_compact or free > max(COMPACT_MIN_BYTES, COMPACT_FRACTION * size):
                self._compact()
        temp, self._temp = self._temp, None
        temp.commit()  # deletes the temp file itself if it fails

    def _compact(self) -> None:
        """Rewrite the temp file with only its live objects (space is otherwise reused).

        Every object copied is checked first (:func:`~dmpctl.storage.checks.check_tree`):
        a copy must not pull another file's data into the library.
        """
        from dmpctl.storage import codec
        from dmpctl.storage.checks import check_tree

        fresh = atomic.new_temp(self._real, shown=self.path)
        try:
            src = codec.open_file(self._temp.path, "r", self.path)
            with src, codec.create_file(fresh.path) as dst:
                for key in src.attrs:
                    if key not in dst.attrs:  # keep other tools' root attributes
                        dst.attrs.create(key, src.attrs[key], dtype=src.attrs.get_id(key).dtype)
                check_tree(src)
                for key in src:
                    if key in NAMESPACES:
                        for name in src[key]:
                            src.copy(src[key][name], dst[key], name=name)
                    else:
                        src.copy(src[key], dst, name=key)
        except BaseException:
            fresh.discard()
            raise
        self._temp.discard()
        self._temp = fresh

    def _finish(self) -> None:
        if self._f is not None:
            try:
                self._f.close()
            except Exception:
                pass
            self._f = None
        if self._temp is not None:
            self._temp.discard()
            self._temp = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None
        leave_writer(self._key)

    def _check_open(self) -> None:
        if self._f is None:
            raise UsageError(f"{self.path}: the transaction is not open")

    @contextmanager
    def _changing(self) -> Iterator[None]:
        from dmpctl.storage import codec

        self._check_open()
        try:
            with codec.damage_as_library_error(self.path):
                yield
        except BaseException:
            self._broken = True
            raise
        self._dirty = True

    # -- changes --------------------------------------------------------------------

    def compact(self) -> None:
        """Rewrite the file with only live data at commit, even if nothing else changed."""
        self._check_open()
        self._force_compact = True

    def _write(self, plan) -> None:
        from dmpctl.storage import codec

        with self._changing():
            codec.write_entries(self._f, plan, self._index)

    def remove_many(self, names: Iterable[str], *, namespace: str = "primitives") -> None:
        """Delete several entries; if any is missing, NotFoundError and nothing is deleted."""
        self._check_open()
        entries = self._index[check_namespace(namespace)]
        names = list(dict.fromkeys(names))
        for name in names:
            if check_name(name) not in entries:
                raise not_found(name, namespace, self.path, entries)
        with self._changing():
            for name in names:
                del self._f[namespace][name]
                del entries[name]

    def rename(
        self, old: str, new: str, *, namespace: str = "primitives", replace: bool = False
    ) -> None:
        """Rename entry ``old`` to ``new`` (EntryExistsError if ``new`` exists, unless replace)."""
        self._check_open()
        entries = self._index[check_namespace(namespace)]
        if check_name(old) not in entries:
            raise not_found(old, namespace, self.path, entries)
        if check_name(new) == old:
            return
        if new in entries and not replace:
            raise exists_error([new], namespace, self.path)
        with self._changing():
            group = self._f[namespace]
            if new in group:
                del group[new]
            group.move(old, new)
            entries[new] = entries.pop(old)


def exists_error(names: list[str], namespace: str, path: Path) -> EntryExistsError:
    """The error for writing ``names`` that already exist (without replacing them)."""
    if len(names) == 1:
        return EntryExistsError(
            f"{NAMESPACES[namespace]} {names[0]!r} already exists in {path} "
            "(replace=True overwrites it)"
        )
    return EntryExistsError(
        f"{namespace} {list_names(sorted(names))} already exist in {path} "
        "(replace=True overwrites them)"
    )
