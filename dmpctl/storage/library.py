"""The movement library: named primitives and tasks (docs/library-format.md).

A library is one HDF5 file, or a folder of HDF5 segments (:mod:`dmpctl.storage.folder`)
for libraries too large to copy on every write. Reads open the current file read-only.
Every write to a file runs in a :class:`Transaction`: it takes the lock
``<library>.lock``, copies the file beside itself, changes the copy, fsyncs it and
renames it over the library, so a reader, or a writer killed at any moment, only ever
sees a complete library. A folder's writes add a segment and replace its manifest
(:class:`~dmpctl.storage.folder_tx.FolderTransaction`), with the same guarantees.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dmpctl.errors import UsageError
from dmpctl.storage.folder import is_folder_library
from dmpctl.storage.names import check_name, check_namespace
from dmpctl.storage.record import Index, Indexes, Record, Records
from dmpctl.storage.view import View

if TYPE_CHECKING:  # the write path: imported by the first write, not by reads
    from dmpctl.storage.transaction import Transaction

DEFAULT_LIBRARY = Path("library/primitives.h5")
ENV_VAR = "DMPCTL_LIBRARY"


def _check_args(names: Iterable[str], namespace: str) -> None:
    # Refuse bad arguments before opening (and, for writes, copying) the file.
    for name in names:
        check_name(name)
    check_namespace(namespace)


def default_library_path() -> Path:
    """``$DMPCTL_LIBRARY`` if set and not empty, else ``library/primitives.h5`` (relative)."""
    return Path(os.environ.get(ENV_VAR) or DEFAULT_LIBRARY)


class Library:
    """A movement library file: named primitives and tasks.

    Parameters
    ----------
    path : path-like, optional
        The HDF5 file; default :func:`default_library_path`. It is created by
        the first write.
    create_folder : bool, optional
        Create a missing parent folder on the first write. Default: only for
        the default location ``library/primitives.h5``; any other missing
        folder is an error (a typo should not scatter libraries around).
    lock_timeout : float
        Seconds a write waits for another writer before LibraryError.

    Notes
    -----
    Names are checked (:data:`~dmpctl.storage.names.NAME_RULE`); unknown names
    raise NotFoundError with close-name suggestions. Reading a file that does
    not exist raises ``LibraryError('<path>: no such library file')``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | None = None,
        *,
        create_folder: bool | None = None,
        lock_timeout: float = 60.0,
    ) -> None:
        self.path = Path(path) if path is not None else default_library_path()
        # Path() drops a trailing "/", which asks for a new folder library: look at the raw text.
        raw = path if path is not None else (os.environ.get(ENV_VAR) or DEFAULT_LIBRARY)
        self.is_folder = is_folder_library(raw)
        self.create_folder = (
            (self.path == DEFAULT_LIBRARY) if create_folder is None else create_folder
        )
        self.lock_timeout = lock_timeout

    def __repr__(self) -> str:
        return f"Library({str(self.path)!r})"

    @contextmanager
    def _reading(self, namespace: str | None = None, *names: str) -> Iterator[View]:
        """A view of the library; given a namespace and names, one that needs only answer
        for them (of a folder library, only the segments whose ranges hold them)."""
        from dmpctl.storage import codec

        if self.is_folder:
            from dmpctl.storage.folder import reading

            only = None if namespace is None else (namespace, names)
            with reading(self.path, self.path, only) as view:
                yield view
            return
        with codec.open_file(self.path, "r", self.path) as f:
            codec.check_format(f, self.path)
            yield View(f, None, self.path)

    def transaction(self) -> Transaction:
        """A locked, mutable view, committed atomically when the ``with`` block ends.

        Use it to read, check and write under one lock, e.g. refuse to remove
        a primitive that a task uses::

            with lib.transaction() as tx:
                if any(uses(tx.get(t, namespace="tasks"), "reach") for t in
                       tx.names(namespace="tasks")):
                    raise UsageError("...")
                tx.remove("reach")
        """
        if self.is_folder:
            from dmpctl.storage.folder_tx import FolderTransaction

            return FolderTransaction(
                self.path, lock_timeout=self.lock_timeout, create_folder=self.create_folder
            )
        from dmpctl.storage.transaction import Transaction

        return Transaction(
            self.path, lock_timeout=self.lock_timeout, create_folder=self.create_folder
        )

    # -- reads ----------------------------------------------------------------------

    def names(self, kind: str | None = None, *, namespace: str | None = None) -> list[str]:
        """Sorted entry names of ``namespace`` (default primitives), or only of ``kind``."""
        with self._reading() as view:
            return view.names(kind, namespace=namespace)

    def summaries(
        self, kind: str | None = None, *, namespace: str | None = None
    ) -> list[dict[str, Any]]:
        """Listing rows from the index (no entry is opened); see :meth:`View.summaries`."""
        with self._reading() as view:
            return view.summaries(kind, namespace=namespace)

    def listing(self) -> dict[str, list[dict[str, Any]]]:
        """The listing rows of every namespace (``{"primitives": [...], "tasks": [...]}``),
        from one read of the index."""
        from dmpctl.storage.names import NAMESPACES

        with self._reading() as view:
            return {ns: view.summaries(namespace=ns) for ns in NAMESPACES}

    def listing_columns(self) -> dict[str, Any]:
        """The listing of every namespace as columns, from one read: ``{namespace: rows}``,
        each a structured numpy array sorted by name (:mod:`dmpctl.storage.columns`;
        ``columns.entries(rows)`` gives the index entries). A folder library's segments
        store them, so this reads no per-entry JSON."""
        from dmpctl.storage.names import NAMESPACES

        with self._reading() as view:
            return {ns: view.table(ns) for ns in NAMESPACES}

    def summary(self, name: str, *, namespace: str = "primitives") -> dict[str, Any]:
        """The listing row of one entry."""
        _check_args([name], namespace)
        with self._reading(namespace, name) as view:
            return view.summary(name, namespace=namespace)

    def check_new(self, names: list[str], *, namespace: str = "primitives") -> None:
        """EntryExistsError if any of ``names`` exists: a clash found before the work, not after."""
        _check_args(names, namespace)
        if not self.path.exists():
            return
        with self._reading(namespace, *names) as view:  # one open for all the names
            taken = [n for n in names if view.exists(n, namespace=namespace)]
        if taken:
            from dmpctl.storage.transaction import exists_error

            raise exists_error(taken, namespace, self.path)

    def exists(self, name: str, *, namespace: str = "primitives") -> bool:
        """Whether ``name`` is in ``namespace``; False when the library file does not exist."""
        _check_args([name], namespace)
        if not self.path.exists():
            return False
        with self._reading(namespace, name) as view:
            return view.exists(name, namespace=namespace)

    def get(self, name: str, *, namespace: str = "primitives") -> Record:
        """The record stored as ``name`` (bit for bit what was put)."""
        _check_args([name], namespace)
        with self._reading(namespace, name) as view:
            return view.get(name, namespace=namespace)

    def export_json(self, name: str, *, namespace: str = "primitives") -> str:
        """One entry as a JSON document that :meth:`import_json` restores bit for bit."""
        from dmpctl.storage.jsonfmt import dumps_entry

        _check_args([name], namespace)
        with self._reading(namespace, name) as view:
            record, index = view.read_entry(name, namespace)
            return dumps_entry(namespace, name, record, index)

    # -- writes ---------------------------------------------------------------------

    def put(self, name: str, record: Record, *, replace: bool = False, index: Index = None) -> None:
        """Store ``record`` as ``name`` in the namespace of its kind.

        Parameters
        ----------
        name : str
            Entry name.
        record : Record
            What to store.
        replace : bool
            Overwrite an existing entry; otherwise EntryExistsError.
        index : mapping, optional
            Small JSON values listed by :meth:`summaries` (<= 4096 bytes of
            JSON); default :func:`~dmpctl.storage.record.default_index`.
        """
        _check_args([name], "primitives")
        with self.transaction() as tx:
            tx.put(name, record, replace=replace, index=index)

    def put_many(self, records: Records, *, replace: bool = False, index: Indexes = None) -> None:
        """Store many records in ONE atomic write: all are committed, or none.

        ``index`` maps some or all names to their index (see :meth:`put`). If
        any name exists and not ``replace``, EntryExistsError names them all
        and nothing is written.
        """
        _check_args(records, "primitives")
        with self.transaction() as tx:
            tx.put_many(records, replace=replace, index=index)

    @contextmanager
    def writing_job(self, wanted: bool = True) -> Iterator[Any]:
        """A :class:`~dmpctl.storage.adopt.SegmentJob` whose tasks write task segments
        into this folder library, for :meth:`adopt`; None for a library file (or when not
        ``wanted``). An exception in the block deletes the job's task files."""
        if not (wanted and self.is_folder):
            yield None
            return
        from dmpctl.storage.adopt import segment_job

        with segment_job(
            self.path, self.path, create_folder=self.create_folder, lock_timeout=self.lock_timeout
        ) as job:
            yield job

    def adopt(self, segments: list, names: list[str], *, replace: bool = False) -> None:
        """List a job's task segments (holding primitives ``names``) in ONE write.

        If any name exists and not ``replace``, EntryExistsError names them all and
        nothing is adopted (a :meth:`writing_job` block then deletes the files).
        """
        _check_args(names, "primitives")
        with self.transaction() as tx:
            tx.adopt(segments, names, replace=replace)

    def remove(self, name: str, *, namespace: str = "primitives") -> None:
        """Delete one entry."""
        _check_args([name], namespace)
        with self.transaction() as tx:
            tx.remove(name, namespace=namespace)

    def remove_many(self, names: Iterable[str], *, namespace: str = "primitives") -> None:
        """Delete several entries in one write (all or none)."""
        names = list(names)
        _check_args(names, namespace)
        with self.transaction() as tx:
            tx.remove_many(names, namespace=namespace)

    def rename(
        self, old: str, new: str, *, namespace: str = "primitives", replace: bool = False
    ) -> None:
        """Rename an entry (EntryExistsError if ``new`` exists, unless ``replace``)."""
        _check_args([old, new], namespace)
        with self.transaction() as tx:
            tx.rename(old, new, namespace=namespace, replace=replace)

    def copy_to(
        self,
        other: Library | str | os.PathLike[str],
        names: Iterable[str] | None = None,
        *,
        namespace: str = "primitives",
        replace: bool = False,
    ) -> int:
        """Copy entries (with their index) into ``other`` in one write there; return how
        many. ``names=None`` copies every primitive and task (to convert a library file
        into a folder library, or back)."""
        other = other if isinstance(other, Library) else Library(other)
        if names is None:
            wanted = {ns: self.names(namespace=ns) for ns in ("primitives", "tasks")}
        else:
            wanted = {namespace: list(dict.fromkeys(names))}
        for ns, entries in wanted.items():
            _check_args(entries, ns)
        if other.path.exists() and self.path.exists() and os.path.samefile(self.path, other.path):
            raise UsageError(f"{other.path}: cannot copy entries into the library they come from")
        with self._reading() as view:
            read = {
                ns: {n: view.read_entry(n, ns) for n in entries} for ns, entries in wanted.items()
            }
        with other.transaction() as tx:
            for entries in read.values():
                records = {n: record for n, (record, _) in entries.items()}
                index = {n: entry_index for n, (_, entry_index) in entries.items()}
                tx.put_many(records, replace=replace, index=index)
        return sum(map(len, read.values()))

    def import_json(
        self,
        text: str,
        name: str | None = None,
        *,
        replace: bool = False,
        check: Callable[[str, Record, dict], dict] | None = None,
    ) -> str:
        """Store the entry of a JSON document of :meth:`export_json`; return its name.

        ``name`` overrides the name in the document. Malformed documents raise
        DataError ``not a dmpctl entry JSON document (<reason>)``. ``check(name, record,
        index)``, when given, validates the entry before anything is written and returns
        the index to store: the storage layer knows records, not primitive kinds, so a
        caller that knows them (:func:`dmpctl.importing.checked_entry`) rebuilds the entry.
        """
        from dmpctl.storage.jsonfmt import loads_entry

        stored, record, index = loads_entry(text)
        name = stored if name is None else check_name(name)
        if check is not None:
            index = check(name, record, index)
        self.put(name, record, replace=replace, index=index)
        return name

    def compact(self) -> None:
        """Rewrite the file with only live data (commits also do it once half is free)."""
        with self.transaction() as tx:
            tx.compact()


__all__ = ["Library", "default_library_path"]
