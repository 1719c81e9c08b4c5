"""Records <-> HDF5 groups, the root format attributes and the index (docs/library-format.md).

Every value maps to one plain HDF5 object whose type says what it is, so the
file reads the same from h5dump, HDFView or another language:

=================  ==========================================================
Python value       HDF5 object in the entry group
=================  ==========================================================
float              scalar attribute, 64-bit IEEE float
int                scalar attribute, 64-bit signed integer
bool               scalar attribute, enum {FALSE=0, TRUE=1} of int8
str                scalar attribute, fixed-length UTF-8 string
tuple of str       1-D attribute of fixed-length UTF-8 strings (may be empty)
float64 array      dataset, 64-bit float, same shape (compact layout if small)
int64 array        dataset, 64-bit signed integer, same shape
=================  ==========================================================

Strings are fixed-length, not variable-length: variable-length data lives in
the HDF5 global heap, which is never reclaimed when entries are replaced.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from dmpctl.errors import DmpctlError, LibraryError
from dmpctl.storage.checks import Refused, check_attribute, check_dataset, check_link
from dmpctl.storage.h5write import write_entry
from dmpctl.storage.names import KINDS, NAMESPACES, RESERVED_KEYS
from dmpctl.storage.record import Record, dumps

FORMAT_NAME = "dmpctl-library"
FORMAT_VERSION = 1
INDEX_PATH = "index"
# v110 gives metadata checksums and persistent free-space tracking; HDF5 >= 1.10 reads it.
LIBVER = ("v110", "v110")
# Persistent free-space tracking lets replaced entries' space be reused by
# later writes instead of growing the file forever.
CREATE_OPTIONS: dict[str, Any] = {"fs_strategy": "fsm", "fs_persist": True, "fs_threshold": 1}


def h5py_module():
    """Import h5py on first use (it costs ~0.15 s; ``dmpctl --help`` must not pay it)."""
    import h5py

    return h5py


def fixed_str(text: str) -> np.ndarray:
    h5py = h5py_module()
    raw = text.encode("utf-8")
    # HDF5 fixed strings have length >= 1; NUL padding reads back as "".
    return np.array(raw, dtype=h5py.string_dtype("utf-8", max(1, len(raw))))


def _fixed_strs(texts: tuple[str, ...]) -> np.ndarray:
    h5py = h5py_module()
    raws = [t.encode("utf-8") for t in texts]
    length = max([1, *map(len, raws)])
    return np.array(raws, dtype=h5py.string_dtype("utf-8", length)).reshape(len(raws))


def decode_str(raw: Any) -> str:
    if isinstance(raw, bytes):
        return raw.decode("utf-8")
    return str(raw)


# -- files ---------------------------------------------------------------------------


def describe_open_error(exc: BaseException) -> str:
    """The ``(...)`` part of "<path>: not a dmpctl library (...)" for an h5py open error."""
    text = str(exc)
    if "file signature not found" in text:
        return "not an HDF5 file"
    if "truncated file" in text:
        return "truncated HDF5 file"
    return f"corrupt HDF5 file: {text}"


# How h5py words the OSErrors of HDF5 calls (a damaged header: "Unable to synchronously
# open object (incorrect metadata checksum ...)").
_H5PY_OS_ERRORS = ("Unable to", "Can't ", "Not a ")


@contextmanager
def damage_as_library_error(shown: object) -> Iterator[None]:
    """Turn what h5py raises on a damaged or non-conforming file into one LibraryError.

    h5py raises many types for damaged metadata (KeyError for a bad checksum
    in a delete, ValueError in a group creation, ...); a file that reaches
    here was already opened as HDF5, so any of them means the file is bad.
    """
    try:
        yield
    except DmpctlError:
        raise
    except Refused as exc:
        raise LibraryError(f"{shown}: not a dmpctl library ({exc})") from None
    except OSError as exc:
        if not str(exc).startswith(_H5PY_OS_ERRORS):
            raise  # the system's own (a full disk), not the file's
        raise LibraryError(f"{shown}: not a dmpctl library (corrupt HDF5 file: {exc})") from None
    except Exception as exc:
        raise LibraryError(f"{shown}: not a dmpctl library (corrupt HDF5 file: {exc})") from None


def open_file(path: Path, mode: str, shown: object):
    """Open ``path`` with h5py without HDF5's own file locking.

    HDF5's locks fail at once (``BlockingIOError``) instead of waiting, and are
    not needed: the live file is only ever read; writers build a new file.
    """
    h5py = h5py_module()
    # Objects created in a reopened file follow the libver of the open, not of
    # the file: without this, new entries get old headers (no checksums) and the
    # name index of /primitives grows ~40x larger.
    options: dict[str, Any] = {} if mode == "r" else {"libver": LIBVER}
    try:
        try:
            return h5py.File(path, mode, locking=False, **options)
        except OSError as exc:
            # This process already has the file open with other locking flags
            # (h5py's default); HDF5 insists that they match.
            if "file locking flag values don't match" not in str(exc):
                raise
        try:
            return h5py.File(path, mode, **options)
        except OSError as exc:
            if "file locking flag values don't match" not in str(exc):
                raise
        return h5py.File(path, mode, locking="best-effort", **options)
    except FileNotFoundError:
        raise LibraryError(f"{shown}: no such library file") from None
    except IsADirectoryError:
        raise LibraryError(f"{shown}: is a folder, not a library file") from None
    except PermissionError:
        raise LibraryError(f"{shown}: cannot read the library (permission denied)") from None
    except (OSError, RuntimeError, ValueError) as exc:
        raise LibraryError(f"{shown}: not a dmpctl library ({describe_open_error(exc)})") from None


def create_file(path: Path):
    """Create an empty library at ``path`` (which must not be open elsewhere)."""
    h5py = h5py_module()
    f = h5py.File(path, "w", libver=LIBVER, locking=False, **CREATE_OPTIONS)
    try:
        f.attrs["format"] = fixed_str(FORMAT_NAME)
        f.attrs["format_version"] = np.int64(FORMAT_VERSION)
        for namespace in NAMESPACES:
            f.create_group(namespace)
    except BaseException:
        f.close()
        raise
    return f


def check_format(f, shown: object) -> None:
    """Refuse a file that is not a dmpctl library of a version this code reads.

    Every link at the root must be a hard link (a soft or external
    ``/primitives`` would lead into another file) before anything is opened.
    """
    with damage_as_library_error(shown):
        attrs = f.attrs
        if "format" not in attrs:
            raise LibraryError(
                f"{shown}: not a dmpctl library (an HDF5 file without the 'format' attribute)"
            )
        check_attribute(f, "format")
        name = decode_str(attrs["format"])
        if name != FORMAT_NAME:
            raise LibraryError(
                f"{shown}: not a dmpctl library (its format attribute is {name!r}, "
                f"not {FORMAT_NAME!r})"
            )
        if "format_version" in attrs:
            check_attribute(f, "format_version")
        version = attrs.get("format_version")
        for key in f:
            check_link(f, key)
        groups = {ns: f.get(ns, getclass=True) for ns in NAMESPACES}
    is_int = version is not None and np.ndim(version) == 0
    if is_int:
        is_int = np.issubdtype(np.asarray(version).dtype, np.integer)
    if not is_int:
        raise LibraryError(f"{shown}: not a dmpctl library (no integer 'format_version' attribute)")
    if int(version) != FORMAT_VERSION:
        raise LibraryError(
            f"{shown}: library format version {int(version)} is not supported "
            f"(this dmpctl reads version {FORMAT_VERSION})"
        )
    for namespace, cls in groups.items():
        if cls is not None and cls is not h5py_module().Group:
            raise LibraryError(f"{shown}: malformed library ('/{namespace}' is not a group)")


# -- entries -------------------------------------------------------------------------


def create_entry_group(parent, name: str):
    """Create the (empty) group of one entry under ``parent``."""
    h5py = h5py_module()
    gcpl = h5py.h5p.create(h5py.h5p.GROUP_CREATE)
    # Keep up to 64 attributes in the object header: HDF5's default (8) moves an
    # entry's ~15 attributes to "dense" storage, which costs ~2 KB per entry.
    # Attributes too large for the header still go dense automatically.
    gcpl.set_attr_phase_change(64, 48)
    return h5py.Group(h5py.h5g.create(parent.id, name.encode(), gcpl=gcpl))


def write_entries(f, plan, index: dict[str, dict[str, dict]]) -> None:
    """Store ``plan``'s ``(name, record, namespace, summary)`` in ``f`` (replacing entries of
    those names) and list them in ``index``."""
    for name, record, namespace, summary in plan:
        group = f[namespace]
        if name in group:
            del group[name]
        write_entry(create_entry_group(group, name), record, summary)
        index[namespace][name] = {**summary, "kind": record.kind}


class Malformed(Exception):
    """An entry group that does not follow the format; the message says why."""


def _read_attr(obj, key: str) -> Any:
    h5py = h5py_module()
    check_attribute(obj, key)
    attrs = obj.attrs
    aid = attrs.get_id(key)
    dtype, shape = aid.dtype, aid.shape
    string = h5py.check_string_dtype(dtype)
    if string is not None:
        if string.length is None:
            raise Malformed(
                f"string attribute {key!r} is variable-length (the format stores fixed-length)"
            )
        raw = attrs[key]
        try:
            if shape == ():
                return decode_str(raw)
            if shape is not None and len(shape) == 1:
                return tuple(decode_str(s) for s in raw)
        except UnicodeDecodeError:
            raise Malformed(f"string attribute {key!r} is not valid UTF-8") from None
        raise Malformed(f"string attribute {key!r} has shape {shape}")
    if shape != ():
        raise Malformed(f"attribute {key!r} has shape {shape}, not a scalar")
    value = attrs[key]
    if dtype == np.bool_:
        return bool(value)
    if dtype == np.float64:
        return float(value)
    if dtype == np.int64:
        return int(value)
    raise Malformed(f"attribute {key!r} has unsupported type {dtype}")


def _read_dataset(dset) -> np.ndarray:
    dtype = dset.dtype
    if dtype != np.float64 and dtype != np.int64:
        raise Malformed(f"dataset {dset.name.rsplit('/', 1)[-1]!r} has unsupported type {dtype}")
    if dset.shape is None:
        raise Malformed(f"dataset {dset.name.rsplit('/', 1)[-1]!r} has no dataspace")
    check_dataset(dset)  # before allocating: the shape may be a lie
    out = np.empty(dset.shape, dtype=dtype.newbyteorder("="))
    if out.size:
        dset.read_direct(out)
    return out


def _json_attr(obj, key: str) -> dict:
    if key not in obj.attrs:
        raise Malformed(f"no {key!r} attribute")
    text = _read_attr(obj, key)
    if not isinstance(text, str):
        raise Malformed(f"attribute {key!r} is not a string")
    try:
        value = json.loads(text)
    except (ValueError, RecursionError):  # RecursionError: nested thousands deep
        raise Malformed(f"attribute {key!r} is not valid JSON") from None
    if not isinstance(value, dict):
        raise Malformed(f"attribute {key!r} is not a JSON object")
    return value


def read_entry(group, namespace: str) -> tuple[Record, dict]:
    """Decode an entry group: ``(record, index)``.

    Raises :class:`Malformed` for what breaks the entry layout and
    :class:`~dmpctl.storage.checks.Refused` for storage the format does not allow.
    """
    h5py = h5py_module()
    attrs = group.attrs
    if "kind" not in attrs:
        raise Malformed("no 'kind' attribute")
    kind = _read_attr(group, "kind")
    if not isinstance(kind, str) or kind not in KINDS:
        raise Malformed(f"unknown kind {kind!r}")
    if KINDS[kind] != namespace:
        raise Malformed(f"kind {kind!r} does not belong in /{namespace}")
    meta = _json_attr(group, "meta")
    index = _json_attr(group, "index")
    data: dict[str, Any] = {}
    for key in attrs:
        if key not in RESERVED_KEYS:
            data[key] = _read_attr(group, key)
    for key in group.keys():
        check_link(group, key)
        obj = group[key]  # raises on damage, where Group.items() would yield None
        if not isinstance(obj, h5py.Dataset):
            what = "group" if isinstance(obj, h5py.Group) else "object"
            raise Malformed(f"unexpected {what} {key!r}; entries hold only attributes and datasets")
        if key in data:
            raise Malformed(f"{key!r} is both an attribute and a dataset")
        data[key] = _read_dataset(obj)
    try:
        record = Record(kind, data, meta)
    except Exception as exc:
        raise Malformed(str(exc)) from None
    return record, index


# -- the index -----------------------------------------------------------------------


def read_index(f) -> dict[str, dict[str, dict]] | None:
    """The stored index ``{namespace: {name: summary}}``, or None if absent or stale.

    Stale means an entry count differs from the groups (the file was edited
    by another tool); callers then rebuild it from the groups.
    """
    if INDEX_PATH not in f:
        return None
    _check_index_storage(f)
    try:
        raw = f[INDEX_PATH][()]
        index = json.loads(decode_str(raw))
    except (ValueError, TypeError, KeyError, RecursionError):
        return None
    if not isinstance(index, dict):
        return None
    out = {}
    for namespace in NAMESPACES:
        entries = index.get(namespace, {})
        if not isinstance(entries, dict):
            return None
        held = len(f[namespace]) if namespace in f else 0
        if held != len(entries):
            return None
        out[namespace] = entries
    return out


def build_index(f, shown: object) -> dict[str, dict[str, dict]]:
    """Rebuild the index from the entry groups' ``kind`` and ``index`` attributes (slow)."""
    h5py = h5py_module()
    out: dict[str, dict[str, dict]] = {}
    for namespace in NAMESPACES:
        entries: dict[str, dict] = {}
        if namespace in f:
            parent = f[namespace]
            for name in parent:
                check_link(parent, name)
                group = parent[name]  # raises on damage, where items() would yield None
                try:
                    if not isinstance(group, h5py.Group):
                        raise Malformed("not a group")
                    summary = _json_attr(group, "index")
                    summary["kind"] = _read_attr(group, "kind")
                except Malformed as exc:
                    word = NAMESPACES[namespace]
                    raise LibraryError(f"{shown}: malformed {word} {name!r} ({exc})") from None
                entries[name] = summary
        out[namespace] = entries
    return out


def load_index(f, shown: object) -> dict[str, dict[str, dict]]:
    """The index, rebuilt from the groups if stale; LibraryError for a damaged file."""
    with damage_as_library_error(shown):
        return read_index(f) or build_index(f, shown)


def _check_index_storage(f) -> None:
    # The index is read and overwritten in place: it must live in this file.
    check_link(f, INDEX_PATH)
    dset = f[INDEX_PATH]
    if isinstance(dset, h5py_module().Dataset):
        check_dataset(dset)


def _index_type(capacity: int):
    h5py = h5py_module()
    tid = h5py.h5t.C_S1.copy()
    tid.set_size(capacity)
    tid.set_strpad(h5py.h5t.STR_NULLTERM)  # h5dump then stops at the end of the JSON
    tid.set_cset(h5py.h5t.CSET_UTF8)
    return tid


def write_index(f, index: dict[str, dict[str, dict]]) -> None:
    """Store the JSON of ``index`` (keys sorted) in ``/index``.

    The dataset is a NUL-terminated string with spare room, overwritten in
    place while the JSON fits and otherwise recreated at the next power of two
    bytes: recreating it at its exact size every write would leave a hole a
    little too small for the next, slightly longer index, and grow the file by
    the whole index at each write.
    """
    h5py = h5py_module()
    raw = dumps(index).encode("utf-8")
    if INDEX_PATH in f:
        _check_index_storage(f)
        dset = f[INDEX_PATH]
        tid = dset.id.get_type()
        fits = (
            dset.shape == ()
            and isinstance(tid, h5py.h5t.TypeStringID)
            and not tid.is_variable_str()
            and tid.get_strpad() == h5py.h5t.STR_NULLTERM
            and len(raw) < tid.get_size()
        )
        if fits:
            dset.id.write(h5py.h5s.ALL, h5py.h5s.ALL, np.array(raw, f"S{tid.get_size()}"), tid)
            return
        del f[INDEX_PATH]
    capacity = max(4096, 1 << len(raw).bit_length())  # > len(raw): room for the NUL
    tid = _index_type(capacity)
    dset = h5py.h5d.create(f.id, INDEX_PATH.encode(), tid, h5py.h5s.create(h5py.h5s.SCALAR))
    dset.write(h5py.h5s.ALL, h5py.h5s.ALL, np.array(raw, f"S{capacity}"), tid)
