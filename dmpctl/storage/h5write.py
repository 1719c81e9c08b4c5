"""Writing one entry's values as HDF5 objects, through h5py's low-level API.

h5py's high-level ``attrs[key] = value`` converts, checks and looks the attribute up on
every call, which was two thirds of a record's write (``bench/bench_speed.py``, "write"):
here the types and property lists are made once per process and every value is one
``H5Acreate``/``H5Dcreate`` and one write. The objects are the ones h5py's high-level API
makes for these values (the types of :mod:`dmpctl.storage.codec`'s table, no object
times, ASCII link names), so the files hold the same bytes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dmpctl.storage.record import Record, dumps

# Arrays up to this size live in the object header (one read, covered by its checksum).
COMPACT_MAX_BYTES = 16384


def _h5py():
    import h5py

    return h5py


class _Types:
    """HDF5 types and property lists of the values an entry stores, made once per process."""

    def __init__(self) -> None:
        h5py = _h5py()
        self.scalar = h5py.h5s.create(h5py.h5s.SCALAR)
        self.f64, self.i64 = h5py.h5t.IEEE_F64LE, h5py.h5t.STD_I64LE
        self.bool = h5py.h5t.py_create(np.dtype(np.bool_), logical=True)
        self.compact = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
        self.compact.set_layout(h5py.h5d.COMPACT)
        self.compact.set_obj_track_times(False)
        self.contiguous = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
        self.contiguous.set_obj_track_times(False)
        self.lcpl = h5py.h5p.create(h5py.h5p.LINK_CREATE)
        self.lcpl.set_create_intermediate_group(True)
        self._strings: dict[int, Any] = {}

    def string(self, size: int):
        """Fixed-length UTF-8, NUL-padded, ``size`` bytes (at least 1)."""
        if size not in self._strings:
            h5py = _h5py()
            tid = h5py.h5t.C_S1.copy()
            tid.set_size(size)
            tid.set_strpad(h5py.h5t.STR_NULLPAD)
            tid.set_cset(h5py.h5t.CSET_UTF8)
            self._strings[size] = tid
        return self._strings[size]


_TYPES: list[_Types] = []


def _types() -> _Types:
    if not _TYPES:
        _TYPES.append(_Types())
    return _TYPES[0]


def _put_attr(gid, key: str, value: np.ndarray, tid, space) -> None:
    h5py = _h5py()
    attr = h5py.h5a.create(gid, key.encode(), tid, space)
    try:
        attr.write(value, mtype=tid)
    finally:
        attr.close()


def _put_strings(gid, key: str, texts: tuple[str, ...] | str) -> None:
    """A scalar string attribute (``str``) or a 1-D one (tuple of str)."""
    h5py = _h5py()
    types = _types()
    raws = [texts.encode()] if isinstance(texts, str) else [t.encode() for t in texts]
    size = max([1, *map(len, raws)])
    data = np.array(raws, dtype=f"S{size}")
    if isinstance(texts, str):
        _put_attr(gid, key, data.reshape(()), types.string(size), types.scalar)
    else:
        space = h5py.h5s.create_simple((len(raws),))
        _put_attr(gid, key, data, types.string(size), space)


def _put_dataset(gid, key: str, value: np.ndarray) -> None:
    h5py = _h5py()
    types = _types()
    tid = types.f64 if value.dtype == np.float64 else types.i64
    space = h5py.h5s.create_simple(value.shape) if value.ndim else types.scalar
    small = value.nbytes <= COMPACT_MAX_BYTES and value.ndim > 0
    dcpl = types.compact if small else types.contiguous
    dset = h5py.h5d.create(gid, key.encode(), tid, space, dcpl=dcpl, lcpl=types.lcpl)
    try:
        if value.size:
            dset.write(h5py.h5s.ALL, h5py.h5s.ALL, np.ascontiguousarray(value), mtype=tid)
    finally:
        dset.close()


def write_entry(group, record: Record, index: dict) -> None:
    """Store ``record`` (and its summary ``index``) in the empty group ``group``."""
    types = _types()
    gid = group.id
    _put_strings(gid, "kind", record.kind)
    _put_strings(gid, "meta", dumps(dict(record.meta)))
    _put_strings(gid, "index", dumps(index))
    for key, value in record.data.items():
        if isinstance(value, np.ndarray):
            _put_dataset(gid, key, value)
        elif isinstance(value, bool):
            _put_attr(gid, key, np.array(value, np.bool_), types.bool, types.scalar)
        elif isinstance(value, int):
            _put_attr(gid, key, np.array(value, np.int64), types.i64, types.scalar)
        elif isinstance(value, float):
            _put_attr(gid, key, np.array(value, np.float64), types.f64, types.scalar)
        else:  # str, or tuple of str (Record validated it)
            _put_strings(gid, key, value)
