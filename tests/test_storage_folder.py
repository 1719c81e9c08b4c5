"""Folder libraries: segments and a manifest behave as one library file does."""

from __future__ import annotations

import json
import math
import os
import random
import warnings
from pathlib import Path

import pytest
from cli_helpers import REPO, run
from storage_helpers import sample_record

from dmpctl.errors import LibraryError, NotFoundError
from dmpctl.storage import EntryExistsError, Library
from dmpctl.storage.folder import MANIFEST
from dmpctl.storage.record import identical

SHIPPED = REPO / "library" / "primitives.h5"


def folder_library(tmp_path: Path, name: str = "fleet") -> Library:
    return Library(f"{tmp_path / name}/")


def manifest(lib: Library) -> dict:
    return json.loads((lib.path / MANIFEST).read_text())


def test_put_get_round_trips_bit_for_bit(tmp_path: Path) -> None:
    lib = folder_library(tmp_path)
    lib.put("a", sample_record(1))
    lib.put_many({"b": sample_record(2), "c": sample_record(3)})
    again = Library(lib.path)  # once written, the folder is found without the "/"
    assert again.is_folder
    for name, seed in [("a", 1), ("b", 2), ("c", 3)]:
        assert identical(again.get(name), sample_record(seed))
    assert again.names() == ["a", "b", "c"]
    assert [r["n_kernels"] for r in again.summaries()] == [50, 50, 50]


def test_a_write_adds_a_segment_and_merges_keep_them_few(tmp_path: Path) -> None:
    lib = folder_library(tmp_path)
    for i in range(300):
        lib.put(f"p{i}", sample_record(i, n_kernels=5, n_dims=2))
        segments = manifest(lib)["segments"]
        # sizes at least double going back: at most log2(n) + 2 segments
        assert len(segments) <= math.log2(i + 1) + 2, (i, segments)
    assert lib.names() == sorted(f"p{i}" for i in range(300))
    files = sorted(p for p in os.listdir(lib.path) if p.startswith("seg-"))
    assert files == sorted(segments)  # merged-away segments are deleted


def test_same_results_as_a_library_file(tmp_path: Path) -> None:
    """Random puts, replaces, removes and renames give the same library in both forms."""
    rng = random.Random(7)
    file_lib, folder_lib = Library(tmp_path / "lib.h5"), folder_library(tmp_path)
    names = [f"n{i}" for i in range(12)]
    for step in range(120):
        op, name, other = rng.random(), rng.choice(names), rng.choice(names)
        for lib in (file_lib, folder_lib):
            try:
                if op < 0.5:
                    lib.put(name, sample_record(step, n_kernels=3, n_dims=2), replace=op < 0.3)
                elif op < 0.75:
                    lib.remove(name)
                elif op < 0.9:
                    lib.rename(name, other, replace=op < 0.85)
                else:
                    with lib.transaction() as tx:  # several changes in one write
                        record = sample_record(1000 + step, n_kernels=3, n_dims=2)
                        tx.put(name, record, replace=True)
                        tx.rename(name, other, replace=True)
                        tx.remove(other)
                        if op < 0.95:  # removed, then stored again
                            tx.put(other, record)
            except (EntryExistsError, NotFoundError) as exc:
                outcome = type(exc)
            else:
                outcome = None
            if lib is file_lib:
                expected = outcome
            assert outcome == expected, (step, lib)
        assert folder_lib.names() == file_lib.names(), step
        assert folder_lib.summaries() == file_lib.summaries(), step
        assert [folder_lib.exists(n) for n in names] == [file_lib.exists(n) for n in names]
    for name in file_lib.names():
        assert identical(folder_lib.get(name), file_lib.get(name))
    folder_lib.compact()
    assert len(manifest(folder_lib)["segments"]) == 1
    assert folder_lib.summaries() == file_lib.summaries()


def test_a_failed_transaction_writes_nothing(tmp_path: Path) -> None:
    lib = folder_library(tmp_path)
    lib.put("a", sample_record(1))
    before = sorted(os.listdir(lib.path)), manifest(lib)
    with pytest.raises(RuntimeError), lib.transaction() as tx:
        tx.put("b", sample_record(2))
        raise RuntimeError("stop")
    assert (sorted(os.listdir(lib.path)), manifest(lib)) == before
    assert lib.names() == ["a"]


def test_a_segment_no_manifest_lists_is_ignored_then_deleted(tmp_path: Path) -> None:
    lib = folder_library(tmp_path)
    lib.put("a", sample_record(1))
    debris = lib.path / "seg-0000000099.h5"
    debris.write_bytes(b"half a segment of a killed writer")
    assert lib.names() == ["a"]
    lib.put("b", sample_record(2))
    assert not debris.exists()
    assert lib.names() == ["a", "b"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "manifest.json is not JSON"),
        ('{"format": "x"}', "not a dmpctl folder library (manifest.json has no format)"),
        (
            '{"format": "dmpctl-library-folder", "format_version": 9}',
            "folder library format version 9 is not supported (this dmpctl reads version 1)",
        ),
        (
            '{"format": "dmpctl-library-folder", "format_version": 1, "next": 2,'
            ' "segments": ["../lib.h5"]}',
            "manifest.json is malformed (segments or next)",
        ),
    ],
)
def test_a_bad_manifest_is_one_error(tmp_path: Path, text: str, message: str) -> None:
    lib = folder_library(tmp_path)
    lib.put("a", sample_record(1))
    (lib.path / MANIFEST).write_text(text)
    for op in (lib.names, lambda: lib.get("a"), lambda: lib.put("b", sample_record(2))):
        with pytest.raises(LibraryError) as info:
            op()
        assert str(info.value).startswith(f"{lib.path}: {message}")


def test_a_missing_segment_is_one_error(tmp_path: Path) -> None:
    lib = folder_library(tmp_path)
    lib.put("a", sample_record(1))
    (lib.path / manifest(lib)["segments"][0]).unlink()
    with pytest.raises(LibraryError, match="no such library file"):
        lib.names()


def test_a_library_file_is_converted_with_copy_to(tmp_path: Path) -> None:
    old = Library(tmp_path / "lib.h5")
    old.put_many({f"p{i}": sample_record(i) for i in range(20)})
    fleet = folder_library(tmp_path)
    assert old.copy_to(fleet) == 20
    assert fleet.summaries() == old.summaries()
    assert all(identical(fleet.get(n), old.get(n)) for n in old.names())


def test_cp_all_converts_the_shipped_library(tmp_path: Path) -> None:

    fleet = f"{tmp_path / 'fleet'}/"
    done = run("cp", "--all", "--to", fleet, "--library", str(SHIPPED))
    assert done.exit_code == 0, done.output
    shipped, folder = Library(SHIPPED), Library(fleet)
    assert folder.summaries() == shipped.summaries()
    assert folder.names(namespace="tasks") == shipped.names(namespace="tasks")
    assert len(manifest(folder)["segments"]) == 1  # one write
    a = run("rollout", "arm_reach", "--goal", "panda_joint1=0.3", "--library", str(SHIPPED))
    b = run("rollout", "arm_reach", "--goal", "panda_joint1=0.3", "--library", fleet)
    assert a.exit_code == b.exit_code == 0 and a.output == b.output


def test_cp_wants_names_or_all(tmp_path: Path) -> None:

    done = run("cp", "--to", str(tmp_path / "x.h5"), "--library", str(SHIPPED))
    assert done.exit_code == 2
    assert done.stderr == "Error: give the names of the primitives to copy, or --all\n"


def test_a_library_file_named_as_a_folder_is_one_error(tmp_path: Path) -> None:
    Library(tmp_path / "f1").put("a", sample_record(1))
    lib = Library(f"{tmp_path / 'f1'}/")
    for op in (lib.names, lambda: lib.put("b", sample_record(2))):
        with pytest.raises(LibraryError) as info:
            op()
        assert str(info.value) == (
            f"{lib.path}: is a library file, not a folder library (drop the trailing /)"
        )


def test_a_merge_overtaken_by_another_writer_changes_nothing(tmp_path: Path) -> None:
    from dmpctl.storage.folder_tx import merge_later

    lib = folder_library(tmp_path)
    for i in range(6):
        lib.put(f"p{i}", sample_record(i, n_kernels=3, n_dims=2))
    before = manifest(lib), sorted(os.listdir(lib.path))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        merge_later(lib.path, ["seg-0000000001.h5", "seg-0000000002.h5"], lib.path, 5.0)
    assert (manifest(lib), sorted(os.listdir(lib.path))) == before
    assert lib.names() == [f"p{i}" for i in range(6)]


def test_merges_run_after_the_lock_is_released(tmp_path: Path, monkeypatch) -> None:
    """A write's merge happens once its lock is free: another writer can commit meanwhile."""
    from dmpctl.storage import folder_tx
    from dmpctl.storage.atomic import FileLock

    lib = folder_library(tmp_path)
    lib.put("a", sample_record(1, n_kernels=3, n_dims=2))
    seen = []
    real = folder_tx.merge_segments

    def merge_with_a_writer_in_between(*args, **kwargs):
        lock = FileLock(lib.path / MANIFEST, 0.5)  # would time out if the write held it
        lock.acquire()
        lock.release()
        seen.append(len(manifest(lib)["segments"]))
        return real(*args, **kwargs)

    monkeypatch.setattr(folder_tx, "merge_segments", merge_with_a_writer_in_between)
    lib.put("b", sample_record(2, n_kernels=3, n_dims=2))  # two equal segments: merged
    assert seen == [2]
    assert len(manifest(lib)["segments"]) == 1
    assert lib.names() == ["a", "b"]
