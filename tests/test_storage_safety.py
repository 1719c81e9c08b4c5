"""A library from someone else is input like any other (issue 18): it can make dmpctl read
no other file, allocate no more than the file and the caps allow, and leaves writers as
clean as readers; stale temp outputs and a planted lock symlink are handled."""

from __future__ import annotations

import os
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from storage_helpers import sample_record

from dmpctl.errors import DataError, LibraryError
from dmpctl.io.atomic import STALE_AFTER, atomic_path, clean_stale_temps, host_tag
from dmpctl.storage import Library
from dmpctl.storage.jsonfmt import loads_entry

SECRET = b"secret bytes of another file\n" * 4


def make_library(tmp_path: Path) -> Path:
    path = tmp_path / "lib.h5"
    Library(path).put_many({f"p{i}": sample_record(i, n_kernels=10, n_dims=2) for i in range(3)})
    (tmp_path / "secret.txt").write_bytes(SECRET)
    return path


def replace_dataset(g, key: str, **create) -> None:
    del g[key]
    g.create_dataset(key, **create)


def external(g) -> None:
    replace_dataset(g, "x0", shape=(2,), dtype="<f8", external=[("secret.txt", 0, 16)])


def virtual(g) -> None:
    layout = h5py.VirtualLayout(shape=(2,), dtype="<f8")
    layout[:] = h5py.VirtualSource("other.h5", "/data", shape=(2,))
    del g["x0"]
    g.create_virtual_dataset("x0", layout)


def chunked(g) -> None:
    replace_dataset(g, "x0", data=np.zeros(2), chunks=(1,), compression="gzip")


def huge(g) -> None:
    replace_dataset(g, "weights", shape=(2**40, 2), dtype="<f8")  # declared, never allocated


def soft(g) -> None:
    parent = g.parent
    del parent["p1"]
    parent["p1"] = h5py.SoftLink("/primitives/p0")


def external_link(g) -> None:
    parent = g.parent
    del parent["p1"]
    parent["p1"] = h5py.ExternalLink("other.h5", "/primitives/p0")


CASES = {
    external: "/primitives/p1/x0 uses external storage (its data would be read from another file)",
    virtual: "/primitives/p1/x0 is a virtual dataset (its data would come from other files)",
    chunked: "/primitives/p1/x0 uses chunked storage (the format stores compact or contiguous)",
    huge: "/primitives/p1/weights declares shape (1099511627776, 2), 17592186044416 bytes, "
    "more than the whole file",
    soft: "/primitives/p1 is a soft link to /primitives/p0",
    external_link: "/primitives/p1 is an external link to other.h5:/primitives/p0",
}


@pytest.mark.parametrize("damage", CASES, ids=[f.__name__ for f in CASES])
def test_storage_the_format_does_not_allow_is_refused(tmp_path: Path, damage) -> None:
    path = make_library(tmp_path)
    with h5py.File(path, "r+") as f:
        damage(f["primitives/p1"])
    before = path.read_bytes()
    lib = Library(path)
    for op in (lambda: lib.get("p1"), lambda: lib.export_json("p1")):
        with pytest.raises(LibraryError) as info:
            op()
        assert str(info.value).startswith(f"{path}: not a dmpctl library ({CASES[damage]}")
        assert SECRET[:8].decode() not in str(info.value)
    assert lib.get("p0") == sample_record(0, n_kernels=10, n_dims=2)
    assert path.read_bytes() == before


def test_root_links_are_refused_before_anything_is_opened(tmp_path: Path) -> None:
    path = make_library(tmp_path)
    other = tmp_path / "other.h5"
    other.write_bytes(path.read_bytes())
    with h5py.File(path, "r+") as f:
        del f["primitives"]
        f["primitives"] = h5py.ExternalLink(str(other), "/primitives")
    before = path.read_bytes()
    message = (
        f"{path}: not a dmpctl library (/primitives is an external link to {other}:/primitives)"
    )
    for op in (Library(path).names, lambda: Library(path).put("x", sample_record(1))):
        with pytest.raises(LibraryError) as info:
            op()
        assert str(info.value) == message
    assert path.read_bytes() == before


def test_variable_length_strings_are_malformed(tmp_path: Path) -> None:
    path = make_library(tmp_path)
    with h5py.File(path, "r+") as f:
        f["primitives/p1"].attrs["formulation"] = "pastor"  # h5py's default: variable-length
    with pytest.raises(LibraryError) as info:
        Library(path).get("p1")
    assert str(info.value) == (
        f"{path}: malformed primitive 'p1' (string attribute 'formulation' is variable-length "
        "(the format stores fixed-length))"
    )


def test_array_cap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = make_library(tmp_path)
    monkeypatch.setenv("DMPCTL_MAX_ARRAY_ELEMENTS", "10")
    with pytest.raises(LibraryError) as info:
        Library(path).get("p1")
    assert str(info.value) == (
        f"{path}: not a dmpctl library (/primitives/p1/weights has shape (10, 2): 20 elements, "
        "more than the cap of 10 (raise it with DMPCTL_MAX_ARRAY_ELEMENTS))"
    )
    monkeypatch.setenv("DMPCTL_MAX_ARRAY_ELEMENTS", "20")
    assert Library(path).get("p1") == sample_record(1, n_kernels=10, n_dims=2)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("[" * 100_000,
         "lists and objects: nested too deep: 100000 levels, more than the cap of 64"),
        ('{"format": "dmpctl-entry", "format_version": 1, "name": "a", "kind": "discrete", '
         '"meta": {}, "data": {"w": {"type": "array", "dtype": "float64", "shape": '
         + str([1] * 40) + ', "values": [1.0]}}}',
         f"data.w has shape {tuple([1] * 40)}: 40 dimensions, more than the cap of 32"),
        ('{"format": "dmpctl-entry", "format_version": 1, "name": "a", "kind": "discrete", '
         '"meta": {}, "data": {"w": {"type": "array", "dtype": "int64", "shape": [0, '
         + str(2**62) + '], "values": []}}}',
         f"data.w has shape (0, {2**62}): 4.61e+18 elements, more than the cap of 16777216 "
         "(raise it with DMPCTL_MAX_ARRAY_ELEMENTS)"),
    ],
)  # fmt: skip
def test_import_caps(text: str, reason: str) -> None:
    with pytest.raises(DataError) as info:
        loads_entry(text)
    assert str(info.value) == f"not a dmpctl entry JSON document ({reason})"


def test_writers_on_a_damaged_library_fail_like_readers(tmp_path: Path) -> None:
    """A bad checksum in any object header: every writer succeeds or raises one LibraryError,
    and a failed write leaves the file byte for byte."""
    path = make_library(tmp_path)
    good = path.read_bytes()
    headers = [i for i in range(len(good)) if good.startswith(b"OHDR", i)]
    assert len(headers) > 5
    failed, lib = 0, Library(path)
    for at in headers:
        data = bytearray(good)
        data[at + 6] ^= 0xFF
        for op in (
            lambda: lib.put("new", sample_record(1), replace=True),
            lambda: lib.remove("p0"),
            lambda: lib.rename("p1", "q"),
            lambda: lib.put_many({"a": sample_record(1), "b": sample_record(2)}, replace=True),
        ):
            path.write_bytes(bytes(data))
            try:
                op()
            except LibraryError as exc:
                assert str(exc).startswith(f"{path}: "), exc
                assert path.read_bytes() == bytes(data)
                failed += 1
        assert sorted(os.listdir(tmp_path)) == ["lib.h5", "lib.h5.lock", "secret.txt"]
    assert failed >= len(headers)  # each damaged header fails some write


def test_lock_symlink_is_not_followed(tmp_path: Path) -> None:
    path = make_library(tmp_path)
    victim = tmp_path / "victim"
    os.unlink(tmp_path / "lib.h5.lock")
    os.symlink(victim, tmp_path / "lib.h5.lock")
    with pytest.raises(LibraryError) as info:
        Library(path).put("x", sample_record(1))
    assert str(info.value) == (
        f"{path}: the lock file {path}.lock is a symbolic link (refused: it could lead to any file)"
    )
    assert not victim.exists()


def dead_pid() -> int:
    pid = os.fork()
    if pid == 0:
        os._exit(0)
    os.waitpid(pid, 0)
    return pid  # reaped: no process has it (until the kernel reuses it)


def test_stale_outputs_of_dead_writers_are_cleaned(tmp_path: Path) -> None:
    old = time.time() - STALE_AFTER - 60
    tag = host_tag()
    other_tag = ("0" if tag[0] != "0" else "1") + tag[1:]
    names = {
        "dead_old": f".out.h5.tmp-{dead_pid()}.{tag}-abcd1234",
        "dead_young": f".out.h5.tmp-{dead_pid()}.{tag}-abcd1235",
        "alive_old": f".big.rrd.tmp-{os.getppid()}.{tag}-abcd1236",
        "other_host": f".out.h5.tmp-{dead_pid()}.{other_tag}-zz_99xy0",
        "no_pid": ".out.h5.tmp-abcd1237",
    }
    for key, name in names.items():
        (tmp_path / name).write_bytes(b"half an output")
        if key != "dead_young":
            os.utime(tmp_path / name, (old, old))
    os.symlink(tmp_path / "target", tmp_path / f".x.csv.tmp-{dead_pid()}.{tag}-abcd1238")
    with atomic_path(tmp_path / "next.csv") as temp:  # the next run in the same folder
        temp.write_bytes(b"a,b\n")
    left = sorted(p for p in os.listdir(tmp_path) if ".tmp-" in p)
    assert names["dead_old"] not in left
    assert all(names[k] in left for k in ("dead_young", "alive_old", "other_host", "no_pid"))
    assert len(left) == 5  # and the symlink is left alone
    assert clean_stale_temps(tmp_path, now=time.time() + STALE_AFTER + 1) == [
        tmp_path / names["dead_young"]
    ]


def test_compaction_copies_nothing_from_other_files(tmp_path: Path) -> None:
    """Other tools' objects are kept, but a rewrite never pulls another file's data in."""
    path = make_library(tmp_path)
    with h5py.File(path, "r+") as f:
        f.create_group("notes").create_dataset("plain", data=np.arange(3.0))
    Library(path).compact()
    with h5py.File(path, "r") as f:
        assert f["notes/plain"][()].tolist() == [0.0, 1.0, 2.0]
    with h5py.File(path, "r+") as f:
        f["notes"].create_dataset("leak", shape=(2,), dtype="<f8", external=[("secret.txt", 0, 16)])
    before = path.read_bytes()
    with pytest.raises(LibraryError) as info:
        Library(path).compact()
    assert str(info.value) == (
        f"{path}: not a dmpctl library (/notes/leak uses external storage (its data would be "
        "read from another file))"
    )
    assert path.read_bytes() == before


def test_learn_and_rm_on_a_damaged_library_print_one_error(tmp_path: Path) -> None:
    """Through the dmpctl command: one ``Error:`` line, exit 1, the library byte for byte."""
    from cli_helpers import SAMPLES, run

    path = make_library(tmp_path)
    good = path.read_bytes()
    damaged = None
    for at in (i for i in range(len(good)) if good.startswith(b"OHDR", i)):
        data = bytearray(good)
        data[at + 6] ^= 0xFF
        path.write_bytes(bytes(data))
        try:
            Library(path).put("probe", sample_record(1))
        except LibraryError:
            damaged = bytes(data)  # a header every write needs
            break
        path.write_bytes(good)
    assert damaged is not None
    demo = SAMPLES / "strokes" / "s_1.csv"
    for args in (["learn", demo, "--name", "new"], ["rm", "p0"]):
        r = run(*args, "--library", path)
        assert r.exit_code == 1, r.stderr
        assert r.stderr.count("\n") == 1 and r.stderr.startswith(f"Error: {path}: "), r.stderr
        assert path.read_bytes() == damaged
