"""The entry writer (low-level h5py calls) makes the objects h5py's high-level API makes."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from dmpctl.storage import Library
from dmpctl.storage.record import Record, identical

VALUES = {
    "flag": True,
    "off": False,
    "count": -5,
    "gain": -0.0,
    "empty": "",
    "word": "\u00e9t\u00e9",
    "none": (),
    "words": ("a", "bcd"),
    "hollow": np.zeros((0, 3)),
    "point": np.array(2.5),
    "big": np.arange(5000.0),  # 40 kB: contiguous, not compact
    "ints": np.arange(6, dtype=np.int64).reshape(2, 3),
    "odd": np.array([np.nan, -np.inf, -0.0]),
}


def high_level(path: Path) -> None:
    """The same values written by h5py's own high-level API (the independent writer)."""
    with h5py.File(path, "w", libver=("v110", "v110")) as f:  # the format's HDF5 features
        g = f.create_group("e")
        for key, v in VALUES.items():
            if isinstance(v, np.ndarray):
                small = v.ndim > 0 and v.nbytes <= 16384
                g.create_dataset(key, data=v, **({"dcpl": _compact()} if small else {}))
            elif isinstance(v, str):
                raw = v.encode()
                g.attrs[key] = np.array(raw, dtype=h5py.string_dtype("utf-8", max(1, len(raw))))
            elif isinstance(v, tuple):
                raws = [s.encode() for s in v]
                dt = h5py.string_dtype("utf-8", max([1, *map(len, raws)]))
                g.attrs.create(key, np.array(raws, dtype=dt).reshape(len(raws)))
            else:
                g.attrs[key] = {bool: np.bool_, int: np.int64, float: np.float64}[type(v)](v)


def _compact():
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_layout(h5py.h5d.COMPACT)
    return dcpl


def test_entries_hold_the_objects_h5pys_high_level_api_makes(tmp_path: Path) -> None:
    record = Record("discrete", VALUES, {"created": "2026-12-18T00:00:00Z"})
    lib = Library(tmp_path / "lib.h5")
    lib.put("e", record)
    assert identical(lib.get("e"), record)
    high_level(tmp_path / "ref.h5")
    with h5py.File(tmp_path / "lib.h5", "r") as ours, h5py.File(tmp_path / "ref.h5", "r") as ref:
        a, b = ours["primitives/e"], ref["e"]
        assert set(a.attrs) - {"kind", "meta", "index"} == set(b.attrs)
        assert set(a) == set(b)
        for key in b.attrs:
            ta, tb = a.attrs.get_id(key).get_type(), b.attrs.get_id(key).get_type()
            assert ta.equal(tb), key
            assert a.attrs.get_id(key).shape == b.attrs.get_id(key).shape, key
            assert np.asarray(a.attrs[key]).tobytes() == np.asarray(b.attrs[key]).tobytes(), key
        for key in b:
            da, db = a[key], b[key]
            assert da.id.get_type().equal(db.id.get_type()), key
            assert da.shape == db.shape and da[()].tobytes() == db[()].tobytes(), key
            pa, pb = da.id.get_create_plist(), db.id.get_create_plist()
            assert pa.get_layout() == pb.get_layout(), key
            assert pa.get_obj_track_times() == pb.get_obj_track_times(), key
        assert a["big"].id.get_create_plist().get_layout() == h5py.h5d.CONTIGUOUS
        assert a["ints"].id.get_create_plist().get_layout() == h5py.h5d.COMPACT
