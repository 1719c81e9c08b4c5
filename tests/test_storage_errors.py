"""Bad files and bad requests: the exact message, and the library left byte for byte."""

from __future__ import annotations

import os
import random
from pathlib import Path

import h5py
import numpy as np
import pytest
from storage_helpers import sample_record

from dmpctl.errors import DmpctlError, LibraryError, NotFoundError, UsageError
from dmpctl.storage import EntryExistsError, Library, Record


def make_library(path: Path, n: int = 3) -> Library:
    lib = Library(path)
    lib.put_many({f"p{i}": sample_record(i) for i in range(n)} | {"reach": sample_record(9)})
    return lib


def every_operation(lib: Library) -> list:
    """Reads and writes a user might attempt on a library file."""
    record = sample_record(1)
    return [
        lib.names,
        lib.summaries,
        lambda: lib.get("reach"),
        lambda: lib.exists("reach"),
        lambda: lib.export_json("reach"),
        lambda: lib.put("new", record),
        lambda: lib.put_many({"n1": record, "n2": record}),
        lambda: lib.remove("reach"),
        lambda: lib.rename("reach", "other"),
        lambda: lib.import_json(Library(lib.path.parent / "src.h5").export_json("x")),
    ]


@pytest.fixture
def source(tmp_path: Path) -> Library:
    src = Library(tmp_path / "src.h5")
    src.put("x", sample_record(5))
    return src


def refuses_everything(path: Path, message: str) -> None:
    """Every operation raises LibraryError(message); the file and folder are unchanged."""
    before = path.read_bytes()
    listing = sorted(p for p in os.listdir(path.parent) if not p.endswith(".lock"))
    for op in every_operation(Library(path)):
        with pytest.raises(LibraryError) as info:
            op()
        assert str(info.value) == message
    assert path.read_bytes() == before
    assert sorted(p for p in os.listdir(path.parent) if not p.endswith(".lock")) == listing


def test_not_hdf5(tmp_path: Path, source: Library) -> None:
    path = tmp_path / "lib.h5"
    path.write_text("name,kind\nreach,discrete\n")
    refuses_everything(path, f"{path}: not a dmpctl library (not an HDF5 file)")


def test_empty_file(tmp_path: Path, source: Library) -> None:
    path = tmp_path / "lib.h5"
    path.write_bytes(b"")
    refuses_everything(path, f"{path}: not a dmpctl library (not an HDF5 file)")


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9, 0.999])
def test_truncated(tmp_path: Path, source: Library, fraction: float) -> None:
    path = tmp_path / "lib.h5"
    make_library(path)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])
    refuses_everything(path, f"{path}: not a dmpctl library (truncated HDF5 file)")


def test_hdf5_without_format_attribute(tmp_path: Path, source: Library) -> None:
    path = tmp_path / "lib.h5"
    with h5py.File(path, "w") as f:
        f["weights"] = np.zeros(3)
    refuses_everything(
        path, f"{path}: not a dmpctl library (an HDF5 file without the 'format' attribute)"
    )


def test_wrong_format_name(tmp_path: Path, source: Library) -> None:
    path = tmp_path / "lib.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "something-else"
        f.attrs["format_version"] = 1
    refuses_everything(
        path,
        f"{path}: not a dmpctl library (its format attribute is 'something-else', "
        "not 'dmpctl-library')",
    )


def test_missing_version(tmp_path: Path, source: Library) -> None:
    path = tmp_path / "lib.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "dmpctl-library"
    refuses_everything(
        path, f"{path}: not a dmpctl library (no integer 'format_version' attribute)"
    )


def test_wrong_version(tmp_path: Path, source: Library) -> None:
    path = tmp_path / "lib.h5"
    make_library(path)
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = np.int64(99)
    refuses_everything(
        path, f"{path}: library format version 99 is not supported (this dmpctl reads version 1)"
    )


def test_folder_instead_of_file(tmp_path: Path, source: Library) -> None:
    path = tmp_path / "lib.h5"
    path.mkdir()
    for op in every_operation(Library(path)):
        with pytest.raises(LibraryError) as info:
            op()
        assert str(info.value) == f"{path}: is a folder, not a library file"


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        (lambda g: g.attrs.__delitem__("kind"), "no 'kind' attribute"),
        (lambda g: g.attrs.__delitem__("meta"), "no 'meta' attribute"),
        (lambda g: g.attrs.modify("kind", "dmp"), "unknown kind 'dmp'"),
        (lambda g: g.attrs.modify("kind", "task"), "kind 'task' does not belong in /primitives"),
        (lambda g: g.attrs.modify("meta", "{not json"), "attribute 'meta' is not valid JSON"),
        (lambda g: (g.attrs.__delitem__("K"), g.attrs.create("K", np.float32(1))),
         "attribute 'K' has unsupported type float32"),
        (lambda g: g.create_group("sub"),
         "unexpected group 'sub'; entries hold only attributes and datasets"),
        (lambda g: g.create_dataset("w8", data=np.zeros(2, np.int8)),
         "dataset 'w8' has unsupported type int8"),
    ],
)  # fmt: skip
def test_malformed_entry(tmp_path: Path, damage, reason: str) -> None:
    path = tmp_path / "lib.h5"
    lib = make_library(path)
    with h5py.File(path, "r+") as f:
        damage(f["primitives/reach"])
    before = path.read_bytes()
    with pytest.raises(LibraryError) as info:
        lib.get("reach")
    assert str(info.value) == f"{path}: malformed primitive 'reach' ({reason})"
    with pytest.raises(LibraryError):
        lib.export_json("reach")
    assert lib.get("p0") == sample_record(0)  # the other entries still read
    assert path.read_bytes() == before


def test_random_damage_is_an_error_or_harmless(tmp_path: Path) -> None:
    """Flipped bytes anywhere: a LibraryError naming the file, never another exception."""
    path = tmp_path / "lib.h5"
    make_library(path, 8)
    good = path.read_bytes()
    rng = random.Random(1234)
    damaged = tmp_path / "damaged.h5"
    outcomes = {"ok": 0, "error": 0}
    for _ in range(150):
        data = bytearray(good)
        for _ in range(rng.randint(1, 4)):
            data[rng.randrange(len(data))] ^= rng.randrange(1, 256)
        damaged.write_bytes(bytes(data))
        lib = Library(damaged)
        try:
            lib.summaries()
            for name in lib.names():
                lib.get(name)
            outcomes["ok"] += 1
        except LibraryError as exc:
            assert str(exc).startswith(f"{damaged}: "), exc
            outcomes["error"] += 1
        assert damaged.read_bytes() == bytes(data)
    assert outcomes["error"] > 100  # metadata checksums catch most damage


def test_missing_library_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.h5"
    lib = Library(path)
    for op in (lib.names, lib.summaries, lambda: lib.get("x"), lambda: lib.export_json("x")):
        with pytest.raises(LibraryError) as info:
            op()
        assert str(info.value) == f"{path}: no such library file"
    assert lib.exists("x") is False
    for op in (lambda: lib.remove("x"), lambda: lib.rename("x", "y")):
        with pytest.raises(NotFoundError) as info:
            op()
        assert (
            str(info.value) == f"no primitive named 'x' in {path} (the library holds no primitives)"
        )
    assert not path.exists()


def test_not_found_suggests_close_names(tmp_path: Path) -> None:
    path = tmp_path / "lib.h5"
    lib = make_library(path)
    lib.put("reach2", sample_record(4))
    before = path.read_bytes()
    cases = {
        "reahc": f"no primitive named 'reahc' in {path} (did you mean 'reach' or 'reach2'?)",
        "p_1": f"no primitive named 'p_1' in {path} (did you mean 'p1'?)",
        "zzzz": f"no primitive named 'zzzz' in {path}",
    }
    for name, message in cases.items():
        for op in (
            lambda name=name: lib.get(name),
            lambda name=name: lib.remove(name),
            lambda name=name: lib.remove_many(["reach", name]),
            lambda name=name: lib.rename(name, "q"),
            lambda name=name: lib.export_json(name),
            lambda name=name: lib.copy_to(tmp_path / "other.h5", ["reach", name]),
        ):
            with pytest.raises(NotFoundError) as info:
                op()
            assert str(info.value) == message
    with pytest.raises(NotFoundError) as info:
        lib.get("reach", namespace="tasks")
    assert str(info.value) == f"no task named 'reach' in {path} (the library holds no tasks)"
    assert path.read_bytes() == before
    assert not (tmp_path / "other.h5").exists()


def test_put_refuses_existing_names(tmp_path: Path) -> None:
    path = tmp_path / "lib.h5"
    lib = make_library(path)
    before = path.read_bytes()
    with pytest.raises(EntryExistsError) as info:
        lib.put("reach", sample_record(1))
    assert str(info.value) == (
        f"primitive 'reach' already exists in {path} (replace=True overwrites it)"
    )
    with pytest.raises(EntryExistsError) as info:
        lib.put_many({"new": sample_record(1), "p1": sample_record(1), "p0": sample_record(1)})
    assert str(info.value) == (
        f"primitives 'p0' and 'p1' already exist in {path} (replace=True overwrites them)"
    )
    with pytest.raises(EntryExistsError) as info:
        lib.rename("p0", "p1")
    assert str(info.value) == (
        f"primitive 'p1' already exists in {path} (replace=True overwrites it)"
    )
    assert path.read_bytes() == before
    assert isinstance(info.value, LibraryError) and info.value.exit_code == 1


def test_bad_namespace_and_kind(tmp_path: Path) -> None:
    lib = make_library(tmp_path / "lib.h5")
    with pytest.raises(UsageError) as info:
        lib.names(namespace="things")
    assert str(info.value) == "unknown namespace 'things' (known namespaces: primitives, tasks)"
    with pytest.raises(UsageError) as info:
        lib.names("dmp")
    assert (
        str(info.value)
        == "unknown kind 'dmp' (known kinds: cartesian, discrete, parameterized, rhythmic, task)"
    )
    with pytest.raises(UsageError) as info:
        lib.names("task", namespace="primitives")
    assert str(info.value) == "kind 'task' is not in namespace 'primitives'"
    with pytest.raises(UsageError) as info:
        lib.put("x", {"kind": "discrete"})  # type: ignore[arg-type]
    assert str(info.value) == "'x': expected a Record, got dict"


def test_missing_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "no" / "such" / "lib.h5"
    with pytest.raises(LibraryError) as info:
        Library(path).put("x", sample_record(0))
    assert str(info.value) == f"{path}: folder {path.parent} does not exist"
    assert not (tmp_path / "no").exists()
    # The default library's folder is created on the first write.
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DMPCTL_LIBRARY", raising=False)
    lib = Library()
    assert str(lib.path) == os.path.join("library", "primitives.h5")
    lib.put("x", sample_record(0))
    assert (tmp_path / "library" / "primitives.h5").is_file()


def test_errors_are_dmpctl_errors(tmp_path: Path) -> None:
    """The CLI turns DmpctlError into one line; nothing here may escape as another type."""
    with pytest.raises(DmpctlError):
        Record("discrete", {"w": object()}, {})
    with pytest.raises(DmpctlError):
        Library(tmp_path / "lib.h5").put("x", sample_record(0), index={"name": "y"})
    with pytest.raises(DmpctlError):
        Library(tmp_path / "lib.h5").put("x", sample_record(0), index={"tags": "x" * 5000})


def test_damaged_weights_are_detected_not_returned(tmp_path: Path) -> None:
    """Small arrays live in checksummed object headers, also for entries added later."""
    path = tmp_path / "lib.h5"
    lib = make_library(path)
    record = sample_record(77)
    lib.put("later", record)  # written in a second session of the file
    data = bytearray(path.read_bytes())
    at = data.find(record.data["weights"].tobytes())
    assert at > 0
    data[at + 1000] ^= 0x01  # one bit of one weight
    path.write_bytes(bytes(data))
    with pytest.raises(LibraryError) as info:
        lib.get("later")
    assert str(info.value).startswith(f"{path}: corrupt primitive 'later' (")
    assert "checksum" in str(info.value)
    assert lib.get("p0") == sample_record(0)
