"""Mutated libraries through every library operation the commands use (issue 18).

Each case damages a copy of the shipped library (bit flips, truncation, h5py edits of
shapes, dtypes, layouts, external storage, virtual datasets, soft and external links)
and runs open, names, get, put, put_many, remove, rename, export, import and
``primitive_from_record`` of every record: only dmpctl errors may escape, a failed write
leaves the file byte for byte, and no other file's bytes are ever read.
"""

from __future__ import annotations

import random
import shutil
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from dmpctl.catalog import primitive_from_record
from dmpctl.errors import DmpctlError
from dmpctl.storage import Library

SHIPPED = Path(__file__).resolve().parent.parent / "library" / "primitives.h5"
SECRET = np.array([1234.5678, -8765.4321])  # another file's numbers: never to come back


def _entry(f, rng: random.Random):
    names = sorted(f["primitives"])
    return f["primitives"][rng.choice(names)]


def _dataset_key(g, rng: random.Random) -> str:
    return rng.choice(sorted(k for k in g if isinstance(g[k], h5py.Dataset)))


def _replace(g, key: str, **create) -> None:
    del g[key]
    g.create_dataset(key, **create)


def edit_shape(f, rng, tmp):
    g = _entry(f, rng)
    key = _dataset_key(g, rng)
    shape = rng.choice([(), (0,), (3,), (2**27, 2), (2**40, 2), (1,) * 33, (5, 5, 5)])
    if len(shape) > 32:
        shape = (7, 0)
    _replace(g, key, shape=shape, dtype="<f8")


def edit_dtype(f, rng, tmp):
    g = _entry(f, rng)
    key = _dataset_key(g, rng)
    value = g[key][()]
    dtype = rng.choice(["<f4", ">f8", "<i4", "u1", "c16", "S8", "<i8"])
    with np.errstate(invalid="ignore"):
        _replace(g, key, data=np.asarray(value).astype(dtype))


def edit_attribute(f, rng, tmp):
    g = _entry(f, rng)
    key = rng.choice(sorted(g.attrs))
    value = rng.choice([np.float32(1), np.arange(3.0), "1.5", np.int64(-1), np.float64(0), b"x"])
    del g.attrs[key]
    g.attrs[key] = value


def edit_layout(f, rng, tmp):
    g = _entry(f, rng)
    key = _dataset_key(g, rng)
    value = np.asarray(g[key][()])
    if value.ndim == 0:
        value = value.reshape(1)
    _replace(g, key, data=value, chunks=True, compression=rng.choice([None, "gzip"]))


def external_storage(f, rng, tmp):
    g = _entry(f, rng)
    key = _dataset_key(g, rng)
    (tmp / "secret.bin").write_bytes(SECRET.tobytes() * 4096)
    shape = np.asarray(g[key]).shape or (2,)
    n = int(np.prod(shape))
    _replace(g, key, shape=shape, dtype="<f8", external=[("secret.bin", 0, 8 * n)])


def virtual_dataset(f, rng, tmp):
    with h5py.File(tmp / "secret.h5", "w") as other:
        other["data"] = np.resize(SECRET, 64)
    g = _entry(f, rng)
    key = _dataset_key(g, rng)
    layout = h5py.VirtualLayout(shape=(2,), dtype="<f8")
    layout[:] = h5py.VirtualSource(str(tmp / "secret.h5"), "/data", shape=(64,))[:2]
    del g[key]
    g.create_virtual_dataset(key, layout)


def links(f, rng, tmp):
    shutil.copyfile(SHIPPED, tmp / "other.h5")
    where = rng.choice(["entry", "member", "root"])
    if where == "root":
        del f["primitives"]
        target = h5py.ExternalLink(str(tmp / "other.h5"), "/primitives")
        f["primitives"] = rng.choice([target, h5py.SoftLink("/tasks")])
        return
    g = _entry(f, rng)
    if where == "entry":
        parent, name = g.parent, g.name.rsplit("/", 1)[1]
        del parent[name]
        other = sorted(n for n in parent if n != name)[0]
        link = rng.choice(
            [
                h5py.SoftLink(f"/primitives/{other}"),
                h5py.ExternalLink(str(tmp / "other.h5"), f"/primitives/{other}"),
                h5py.SoftLink("/nowhere"),
            ]
        )
        parent[name] = link
        return
    key = _dataset_key(g, rng)
    del g[key]
    g[key] = h5py.ExternalLink(str(tmp / "other.h5"), f"{g.name}/{key}")


EDITS = [edit_shape, edit_dtype, edit_attribute, edit_layout, external_storage,
         virtual_dataset, links]  # fmt: skip


def mutate(path: Path, rng: random.Random, tmp: Path) -> str:
    """Damage ``path`` in one random way; return what was done."""
    how = rng.choice(["flip", "truncate", "edit", "edit", "edit"])
    if how == "edit":
        edit = rng.choice(EDITS)
        with h5py.File(path, "r+") as f:
            edit(f, rng, tmp)
        return edit.__name__
    data = bytearray(path.read_bytes())
    if how == "truncate":
        path.write_bytes(bytes(data[: rng.randrange(len(data))]))
        return how
    for _ in range(rng.randint(1, 8)):
        data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    path.write_bytes(bytes(data))
    return how


def operations(lib: Library, donor: Library, rng: random.Random):
    record = donor.get("s_1")
    exported = donor.export_json("s_1")
    yield "names", lib.names
    yield "summaries", lib.summaries
    names = lib.names()
    # Every entry of some cases, a few of the others: bounded time, all entries covered.
    for name in names if rng.random() < 0.1 else rng.sample(names, min(4, len(names))):
        yield f"get {name}", lambda name=name: _load(lib, name)
        yield f"export {name}", lambda name=name: lib.export_json(name)
    yield "put", lambda: lib.put("fuzz_new", record)
    yield "put_many", lambda: lib.put_many({"fuzz_a": record, "fuzz_b": record}, replace=True)
    yield "remove", lambda: lib.remove("s_2")
    yield "rename", lambda: lib.rename("s_3", "fuzz_renamed")
    yield "import", lambda: lib.import_json(exported, name="fuzz_imported")


def _load(lib: Library, name: str):
    record = lib.get(name)
    primitive_from_record(record, where=name)
    return [v for v in record.data.values() if isinstance(v, np.ndarray)]


def _leaks(result) -> bool:
    """Whether ``result`` holds the other file's numbers."""
    if isinstance(result, str):
        return "1234.5678" in result
    arrays = [a for a in result or () if isinstance(a, np.ndarray) and a.dtype == np.float64]
    return any(np.isin(SECRET, a).any() for a in arrays)


def run_case(path: Path, donor: Library, what: str, rng: random.Random) -> None:
    lib = Library(path, lock_timeout=5)
    listing = lib.names
    try:
        listing()
    except DmpctlError:
        pass
    ops = operations(lib, donor, rng)
    while True:
        before = path.read_bytes()
        try:
            label, op = next(ops)
        except StopIteration:
            return
        except DmpctlError:  # names() inside the generator failed: the rest cannot be listed
            return
        try:
            result = op()
        except DmpctlError as exc:
            assert str(exc), (what, label)
            assert path.read_bytes() == before, f"{what}: failed {label} changed the file"
            continue
        except Exception as exc:  # pragma: no cover - the failure being looked for
            pytest.fail(f"{what}: {label} raised {type(exc).__name__}: {exc}")
        assert not _leaks(result), f"{what}: {label} returned another file's data"


def test_mutated_libraries_raise_only_dmpctl_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("os.fsync", lambda fd: None)  # durability is not under test: speed
    donor_path = tmp_path / "donor" / "lib.h5"
    donor_path.parent.mkdir()
    shutil.copyfile(SHIPPED, donor_path)
    donor = Library(donor_path)
    rng = random.Random(20261218)
    work = tmp_path / "work"
    work.mkdir()
    path = work / "lib.h5"
    counts: dict[str, int] = {}
    start = time.monotonic()
    cases = 0
    # 200 cases take about 40 s; on a loaded machine the clock ends it first.
    while cases < 200 and time.monotonic() - start < 55:
        shutil.copyfile(SHIPPED, path)
        what = mutate(path, rng, work)
        counts[what] = counts.get(what, 0) + 1
        run_case(path, donor, f"case {cases} ({what})", rng)
        cases += 1
    assert cases >= 50, (cases, counts)
    assert set(counts) >= {"flip", "truncate", "external_storage", "links", "edit_shape"}


def test_names_that_are_not_strings_are_refused():
    # found by the fuzz with other seeds: a float where the names belong
    from dmpctl.core.mapping import MappingReader
    from dmpctl.errors import DataError

    with pytest.raises(DataError, match=r"^lib: s: names must be strings, got 1.5$"):
        MappingReader({"names": 1.5}, "discrete", "lib: s").names("names", 2)
