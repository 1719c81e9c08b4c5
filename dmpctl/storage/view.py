"""Reads over one open library file: the part shared by readers and transactions."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dmpctl.errors import LibraryError, UsageError
from dmpctl.storage.names import NAMESPACES, check_name, check_namespace, namespace_of, not_found
from dmpctl.storage.record import SUMMARY_KEYS, Record


def resolve_namespace(kind: str | None, namespace: str | None) -> str:
    if kind is None:
        return check_namespace(namespace or "primitives")
    from_kind = namespace_of(kind, UsageError)
    if namespace is not None and check_namespace(namespace) != from_kind:
        raise UsageError(f"kind {kind!r} is not in namespace {namespace!r}")
    return from_kind


def summary_row(name: str, entry: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"name": name, "kind": entry.get("kind")}
    out.update({k: entry.get(k, [] if k == "tags" else None) for k in SUMMARY_KEYS})
    out.update({k: v for k, v in entry.items() if k not in out})
    return out


class View:
    """Reads over one open HDF5 file and its index (shared by readers and transactions).

    A reader's index is parsed only when needed (listing, suggestions): ``get``
    and ``exists`` look the name up in the HDF5 group instead, which stays
    fast however large the library is.
    """

    def __init__(self, f, index: dict[str, dict[str, dict]] | None, shown: Path) -> None:
        self._f = f
        self._loaded = index
        self._shown = shown

    @property
    def _index(self) -> dict[str, dict[str, dict]]:
        if self._loaded is None:
            from dmpctl.storage import codec

            self._loaded = codec.load_index(self._f, self._shown)
        return self._loaded

    def _has(self, name: str, namespace: str) -> bool:
        check_name(name)
        check_namespace(namespace)
        if self._loaded is not None:
            return name in self._loaded[namespace]
        try:
            return namespace in self._f and name in self._f[namespace]
        except (OSError, RuntimeError, ValueError, KeyError, TypeError) as exc:
            raise LibraryError(
                f"{self._shown}: not a dmpctl library (corrupt HDF5 file: {exc})"
            ) from None

    def table(self, namespace: str):
        """The listing of ``namespace`` as columns (:func:`dmpctl.storage.columns.to_table`)."""
        from dmpctl.storage.columns import to_table

        return to_table(self._index[check_namespace(namespace)])

    def names(self, kind: str | None = None, *, namespace: str | None = None) -> list[str]:
        """Sorted names of the entries of ``namespace`` (or of ``kind``)."""
        entries = self._index[resolve_namespace(kind, namespace)]
        return sorted(n for n, e in entries.items() if kind is None or e.get("kind") == kind)

    def summaries(
        self, kind: str | None = None, *, namespace: str | None = None
    ) -> list[dict[str, Any]]:
        """One small dict per entry, sorted by name, read from the index only.

        Keys: ``name``, ``kind``, ``n_dims``, ``n_kernels``, ``duration``,
        ``rmse``, ``tags``, ``created`` (None or [] when unknown), then any
        other key of the entry's index.
        """
        entries = self._index[resolve_namespace(kind, namespace)]
        return [
            summary_row(n, entries[n])
            for n in sorted(entries)
            if kind is None or entries[n].get("kind") == kind
        ]

    def summary(self, name: str, *, namespace: str = "primitives") -> dict[str, Any]:
        """The summary of one entry (see :meth:`summaries`)."""
        entries = self._index[check_namespace(namespace)]
        if check_name(name) not in entries:
            raise not_found(name, namespace, self._shown, entries)
        return summary_row(name, entries[name])

    def exists(self, name: str, *, namespace: str = "primitives") -> bool:
        """Whether an entry ``name`` is in ``namespace``."""
        return self._has(name, namespace)

    def get(self, name: str, *, namespace: str = "primitives") -> Record:
        """The record stored as ``name``; NotFoundError with suggestions if there is none."""
        return self.read_entry(name, namespace)[0]

    def read_entry(self, name: str, namespace: str) -> tuple[Record, dict]:
        """``(record, its index)``, raising NotFoundError, or LibraryError for damage."""
        from dmpctl.storage import codec

        if not self._has(name, namespace):
            raise not_found(name, namespace, self._shown, self._index[namespace])
        from dmpctl.storage.checks import Refused, check_link

        word = NAMESPACES[namespace]
        try:
            group = self._f[namespace]
            check_link(group, name)
            entry = group[name]
            if not isinstance(entry, codec.h5py_module().Group):
                raise codec.Malformed("not a group")
            return codec.read_entry(entry, namespace)
        except codec.Malformed as exc:
            raise LibraryError(f"{self._shown}: malformed {word} {name!r} ({exc})") from None
        except Refused as exc:
            raise LibraryError(f"{self._shown}: not a dmpctl library ({exc})") from None
        except (OSError, RuntimeError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise LibraryError(f"{self._shown}: corrupt {word} {name!r} ({exc})") from None
