"""The unit of storage: a :class:`Record` of plain values, and its summary for the index."""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from dmpctl.core.caps import ARRAY_RANK
from dmpctl.errors import DataError
from dmpctl.storage.names import check_key, namespace_of

INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
#: Largest serialized per-entry index, in bytes (the index is read whole by listings).
MAX_INDEX_BYTES = 4096
#: Keys every summary has (``None``, or ``[]`` for tags, when unknown).
SUMMARY_KEYS = ("n_dims", "n_kernels", "duration", "rmse", "tags", "created")
_SUPPORTED = "float, int, bool, str, tuple of str, or a float64/int64 numpy array"


#: An entry's listing fields as given to a write (None: the default, :func:`default_index`).
Index = Mapping[str, Any] | None
#: The listing fields of some of a batch's entries, by name.
Indexes = Mapping[str, Mapping[str, Any]] | None


@dataclass(frozen=True, eq=False)
class Record:
    """One library entry (a primitive or a task) as plain values.

    Parameters
    ----------
    kind : str
        ``'discrete'``, ``'rhythmic'``, ``'cartesian'`` (primitives) or ``'task'``.
    data : mapping of str to value
        Each value is a float, int (64-bit), bool, str (no NUL), tuple of str,
        or a native-order float64/int64 numpy array of any shape. Values come
        back from the library bit for bit and type for type. Keys are 1-64
        letters, digits and ``_``; ``kind``, ``meta`` and ``index`` are reserved.
    meta : mapping of str to JSON value
        Provenance, fit quality, tags. Stored as JSON: it comes back as
        JSON-decoded values (tuples become lists); floats must be finite.

    Notes
    -----
    Subclasses of float, int and str (``numpy.float64``, ``numpy.str_``) are
    converted to the plain type on construction. ``==`` compares bit for bit
    (so a NaN equals the same NaN). Arrays are not copied: do not modify them.
    """

    kind: str
    data: Mapping[str, Any]
    meta: Mapping[str, Any]

    def __post_init__(self) -> None:
        namespace_of(self.kind, DataError)
        if not isinstance(self.data, Mapping):
            raise DataError(f"record data must be a mapping, not {type(self.data).__name__}")
        data = {check_key(k, DataError): _check_value(k, v) for k, v in self.data.items()}
        meta = _check_meta(self.meta)
        object.__setattr__(self, "data", MappingProxyType(data))
        object.__setattr__(self, "meta", MappingProxyType(meta))

    @property
    def namespace(self) -> str:
        """``'primitives'`` or ``'tasks'``: the group this record is stored in."""
        return namespace_of(self.kind, DataError)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Record):
            return NotImplemented
        return identical(self, other)

    __hash__ = None  # type: ignore[assignment]  # holds arrays

    def __reduce__(self):
        # mappingproxy cannot be pickled; records may cross process boundaries.
        return (Record, (self.kind, dict(self.data), dict(self.meta)))


def _check_value(key: str, value: Any) -> Any:
    import numpy as np

    if isinstance(value, bool):  # before int: bool is an int subclass
        return value
    if type(value) is np.ndarray:
        # == np.float64 holds only for native byte order, which is what is stored.
        if value.dtype != np.float64 and value.dtype != np.int64:
            raise DataError(
                f"data {key!r}: unsupported array dtype {value.dtype.str} (use float64 or int64)"
            )
        ARRAY_RANK.check(value.ndim, f"data {key!r}", DataError)  # HDF5 could not store it
        return value
    if isinstance(value, float):
        return float(value)
    if isinstance(value, int) and not isinstance(value, bool):
        if not INT64_MIN <= value <= INT64_MAX:
            raise DataError(f"data {key!r}: int {value} does not fit in 64 bits")
        return int(value)
    if isinstance(value, str):
        return _check_str(key, str(value))
    if isinstance(value, tuple):
        if not all(isinstance(s, str) for s in value):
            raise DataError(f"data {key!r}: a tuple must hold only str")
        return tuple(_check_str(key, str(s)) for s in value)
    raise DataError(
        f"data {key!r}: unsupported value type {type(value).__name__} (use {_SUPPORTED})"
    )


def _check_str(key: str, s: str) -> str:
    # HDF5 strings end at a NUL, and must be valid UTF-8.
    if "\x00" in s:
        raise DataError(f"data {key!r}: strings cannot contain NUL characters")
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        raise DataError(f"data {key!r}: string is not valid Unicode (lone surrogate)") from None
    return s


def _check_json(value: Any, where: str) -> Any:
    """Return ``value`` as plain JSON types, raising DataError for anything else."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise DataError(f"{where}: {value!r} is not allowed (JSON has no NaN or infinity)")
        return float(value)
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise DataError(f"{where}: keys must be str, not {type(k).__name__} ({k!r})")
            out[k] = _check_json(v, f"{where}.{k}")
        return out
    if isinstance(value, list | tuple):
        return [_check_json(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise DataError(f"{where}: {type(value).__name__} is not JSON-serializable")


def _check_meta(meta: Any) -> dict:
    if not isinstance(meta, Mapping):
        raise DataError(f"record meta must be a mapping, not {type(meta).__name__}")
    return _check_json(meta, "meta")


def check_index(index: Any) -> dict:
    """Validate a per-entry index: a small mapping of JSON values (<= 4096 bytes)."""
    if not isinstance(index, Mapping):
        raise DataError(f"index must be a mapping, not {type(index).__name__}")
    out = _check_json(index, "index")
    for reserved in ("name", "kind"):
        if reserved in out:
            raise DataError(f"index: key {reserved!r} is reserved (it is filled in by the library)")
    size = len(dumps(out).encode())
    if size > MAX_INDEX_BYTES:
        raise DataError(f"index: {size} bytes of JSON, more than the {MAX_INDEX_BYTES} allowed")
    return out


def dumps(value: Any) -> str:
    """Canonical compact JSON (sorted keys, UTF-8 text, no NaN)."""
    return json.dumps(
        value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
    )


def default_index(record: Record) -> dict:
    """The summary fields the library derives from a record when no index is given.

    ``n_dims`` from ``data['names']`` (else the columns of ``data['weights']``),
    ``n_kernels`` from ``data['centers']`` (else the rows of ``weights``),
    ``duration`` from ``data['tau']``, ``rmse`` from ``meta['fit']['rmse']``,
    ``tags`` from ``meta['tags']``, ``created`` from ``meta['created']``;
    fields that cannot be derived are left out.
    """
    data, meta = record.data, record.meta
    weights, names, centers = data.get("weights"), data.get("names"), data.get("centers")
    shape = getattr(weights, "shape", ())
    n_dims = n_kernels = None
    if isinstance(names, tuple):
        n_dims = len(names)
    elif len(shape) == 2:
        n_dims = int(shape[1])
    if getattr(centers, "ndim", 0) == 1:
        n_kernels = int(centers.shape[0])
    elif len(shape) == 2:
        n_kernels = int(shape[0])
    tau, fit, tags, created = (
        data.get("tau"),
        meta.get("fit"),
        meta.get("tags"),
        meta.get("created"),
    )
    out = {
        "n_dims": n_dims,
        "n_kernels": n_kernels,
        "duration": tau if isinstance(tau, float) else None,
        "rmse": fit.get("rmse") if isinstance(fit, Mapping) else None,
        "tags": [t for t in tags if isinstance(t, str)] if isinstance(tags, list) else [],
        "created": created if isinstance(created, str) else None,
    }
    # Unknown fields are left out (summaries show them as None): a smaller index.
    return {k: v for k, v in out.items() if v is not None}


def _float_bits(x: float) -> bytes:
    return struct.pack("<d", x)


def identical(a: Record, b: Record) -> bool:
    """True if two records are equal bit for bit and type for type.

    Floats compare by their 64 bits (NaN payloads and -0.0 included), arrays by
    dtype, shape and bytes, ``meta`` as JSON.
    """
    import numpy as np

    if a.kind != b.kind or set(a.data) != set(b.data):
        return False
    for key, x in a.data.items():
        y = b.data[key]
        if type(x) is not type(y):
            return False
        if isinstance(x, np.ndarray):
            if x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
                return False
        elif isinstance(x, float):
            if _float_bits(x) != _float_bits(y):
                return False
        elif x != y:
            return False
    return dumps(dict(a.meta)) == dumps(dict(b.meta))


#: A batch of entries to write, by name.
Records = Mapping[str, Record]
