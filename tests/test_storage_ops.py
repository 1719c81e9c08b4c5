"""Library operations: put/replace, remove, rename, copy, transactions, index, files."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import h5py
import numpy as np
import pytest
from storage_helpers import sample_record

from dmpctl.errors import DataError, LibraryError, UsageError
from dmpctl.storage import Library, Record, default_library_path
from dmpctl.storage import codec as codec_module

TASK = Record("task", {"primitives": ("reach", "place"), "goal_x": 0.5}, {"tags": ["pick"]})


def temp_files(folder: Path) -> list[str]:
    return sorted(p for p in os.listdir(folder) if ".tmp-" in p)


def test_put_get_replace(tmp_path: Path) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put("reach", sample_record(1))
    lib.put("reach", sample_record(2), replace=True)
    assert lib.get("reach") == sample_record(2)
    assert lib.names() == ["reach"]
    assert lib.summary("reach")["rmse"] == sample_record(2).meta["fit"]["rmse"]


def test_put_many_is_one_write(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put("keep", sample_record(0))
    before = lib.path.read_bytes()
    inode = os.stat(lib.path).st_ino
    calls = []
    real = codec_module.write_entry

    def failing(group, record, index):
        calls.append(group.name)
        if len(calls) == 3:
            raise OSError("disk on fire")
        real(group, record, index)

    monkeypatch.setattr(codec_module, "write_entry", failing)
    with pytest.raises(OSError, match="disk on fire"):
        lib.put_many({f"n{i}": sample_record(i) for i in range(5)})
    assert lib.path.read_bytes() == before and os.stat(lib.path).st_ino == inode
    assert temp_files(tmp_path) == []
    monkeypatch.setattr(codec_module, "write_entry", real)
    lib.put_many({f"n{i}": sample_record(i) for i in range(5)})
    assert lib.names() == ["keep", "n0", "n1", "n2", "n3", "n4"]
    assert os.stat(lib.path).st_ino != inode  # replaced, not modified in place


def test_remove_rename(tmp_path: Path) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put_many({n: sample_record(i) for i, n in enumerate(["a", "b", "c", "d"])})
    lib.remove("a")
    lib.remove_many(["b", "c"])
    assert lib.names() == ["d"]
    lib.rename("d", "e")
    assert lib.names() == ["e"] and lib.get("e") == sample_record(3)
    assert lib.summary("e")["n_kernels"] == 50
    lib.put("f", sample_record(7))
    lib.rename("e", "f", replace=True)
    assert lib.names() == ["f"] and lib.get("f") == sample_record(3)
    lib.rename("f", "f")
    assert lib.names() == ["f"]


def test_copy_to(tmp_path: Path) -> None:
    src = Library(tmp_path / "src.h5")
    src.put_many({"a": sample_record(1), "b": sample_record(2)}, index={"a": {"note": "x"}})
    src.put("t", TASK)
    dst_path = tmp_path / "dst.h5"
    src.copy_to(dst_path, ["a", "b"])
    dst = Library(dst_path)
    assert dst.names() == ["a", "b"] and dst.get("a") == sample_record(1)
    assert dst.summary("a") == src.summary("a")
    src.copy_to(dst, ["t"], namespace="tasks")
    assert dst.get("t", namespace="tasks") == TASK
    with pytest.raises(LibraryError, match="already exists"):
        src.copy_to(dst, ["a"])
    src.put("a", sample_record(9), replace=True)
    src.copy_to(dst, ["a"], replace=True)
    assert dst.get("a") == sample_record(9)
    with pytest.raises(UsageError) as info:
        src.copy_to(Library(tmp_path / "." / "src.h5"), ["a"])
    assert (
        str(info.value)
        == f"{tmp_path / 'src.h5'}: cannot copy entries into the library they come from"
    )


def test_tasks_have_their_own_namespace(tmp_path: Path) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put("reach", sample_record(0))
    lib.put("reach", TASK)  # same name, other namespace
    assert lib.names() == ["reach"] and lib.names(namespace="tasks") == ["reach"]
    assert lib.names("task") == ["reach"] and lib.names("rhythmic") == []
    assert lib.get("reach", namespace="tasks") == TASK
    assert lib.summaries(namespace="tasks")[0]["tags"] == ["pick"]
    lib.remove("reach", namespace="tasks")
    assert lib.names(namespace="tasks") == [] and lib.names() == ["reach"]
    with h5py.File(lib.path, "r") as f:
        assert sorted(f) == ["index", "primitives", "tasks"]


def test_summaries_and_index(tmp_path: Path) -> None:
    lib = Library(tmp_path / "lib.h5")
    rhythmic = Record("rhythmic", {"weights": np.zeros((20, 2))}, {})
    lib.put_many(
        {"r": sample_record(3), "w": rhythmic, "x": sample_record(4)},
        index={"x": {"n_dims": 7, "rmse": 0.5, "source": "demo.csv", "tags": ["t"]}},
    )
    rows = lib.summaries()
    assert [r["name"] for r in rows] == ["r", "w", "x"]
    assert rows[0] == {
        "name": "r", "kind": "discrete", "n_dims": 7, "n_kernels": 50, "duration": 2.0,
        "rmse": 0.003, "tags": ["sample", "seed3"], "created": "2026-01-01T00:00:00Z",
    }  # fmt: skip
    assert rows[1] == {
        "name": "w", "kind": "rhythmic", "n_dims": 2, "n_kernels": 20, "duration": None,
        "rmse": None, "tags": [], "created": None,
    }  # fmt: skip
    assert rows[2] == {
        "name": "x", "kind": "discrete", "n_dims": 7, "n_kernels": None, "duration": None,
        "rmse": 0.5, "tags": ["t"], "created": None, "source": "demo.csv",
    }  # fmt: skip
    assert [r["name"] for r in lib.summaries("rhythmic")] == ["w"]
    with pytest.raises(DataError) as info:
        lib.put("y", sample_record(0), index={"kind": "x"})
    assert str(info.value) == "index: key 'kind' is reserved (it is filled in by the library)"
    with pytest.raises(DataError) as info:
        lib.put("y", sample_record(0), index={"blob": "x" * 5000})
    assert str(info.value) == "index: 5011 bytes of JSON, more than the 4096 allowed"


def test_index_rebuilt_when_missing_or_stale(tmp_path: Path) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put_many({f"p{i}": sample_record(i) for i in range(4)})
    expected = lib.summaries()
    with h5py.File(lib.path, "r+") as f:
        del f["index"]
    assert lib.summaries() == expected
    with h5py.File(lib.path, "r+") as f:  # another tool adds an entry without the index
        f.copy(f["primitives/p0"], f["primitives"], name="p9")
    assert [r["name"] for r in lib.summaries()] == ["p0", "p1", "p2", "p3", "p9"]
    lib.put("new", sample_record(5))  # any write stores the rebuilt index
    with h5py.File(lib.path, "r") as f:
        assert codec_module.read_index(f) is not None


def test_transaction_read_check_write(tmp_path: Path) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put("reach", sample_record(0))
    lib.put("pick", TASK)

    def remove_unless_used(name: str, force: bool = False) -> None:
        with lib.transaction() as tx:
            users = [
                t for t in tx.names(namespace="tasks")
                if name in tx.get(t, namespace="tasks").data["primitives"]
            ]  # fmt: skip
            if users and not force:
                raise UsageError(f"primitive {name!r} is used by task {users[0]!r}")
            tx.remove(name)

    with pytest.raises(UsageError, match="used by task 'pick'"):
        remove_unless_used("reach")
    assert lib.names() == ["reach"]
    remove_unless_used("reach", force=True)
    assert lib.names() == []


def test_transaction_sees_its_changes_and_discards_on_error(tmp_path: Path) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put("a", sample_record(0))
    before = lib.path.read_bytes()
    with pytest.raises(RuntimeError), lib.transaction() as tx:
        tx.put("b", sample_record(1))
        tx.rename("a", "c")
        assert tx.names() == ["b", "c"] and tx.get("b") == sample_record(1)
        assert lib.names() == ["a"]  # readers still see the committed library
        raise RuntimeError("changed my mind")
    assert lib.path.read_bytes() == before and temp_files(tmp_path) == []
    with pytest.raises(UsageError) as info, lib.transaction():
        lib.put("x", sample_record(2))  # would wait on its own lock forever
    assert str(info.value) == f"{lib.path}: a transaction on this library is already open"
    inode = os.stat(lib.path).st_ino
    with lib.transaction() as tx:  # reads only: nothing rewritten
        assert tx.exists("a")
    assert os.stat(lib.path).st_ino == inode


def test_failed_change_inside_transaction_commits_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put("a", sample_record(0))
    before = lib.path.read_bytes()

    def broken(group, record, index):
        raise OSError("boom")

    with pytest.raises(LibraryError) as info, lib.transaction() as tx:
        tx.put("b", sample_record(1))
        monkeypatch.setattr(codec_module, "write_entry", broken)
        with pytest.raises(OSError):
            tx.put("c", sample_record(2))
    assert "nothing was written" in str(info.value)
    assert lib.path.read_bytes() == before


def test_permissions_kept(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        lib = Library(tmp_path / "new.h5")
        lib.put("a", sample_record(0))
        assert stat.S_IMODE(os.stat(lib.path).st_mode) == 0o640
    finally:
        os.umask(old)
    os.chmod(lib.path, 0o604)
    lib.put("b", sample_record(1))
    lib.remove("a")
    assert stat.S_IMODE(os.stat(lib.path).st_mode) == 0o604
    old = os.umask(0o022)
    try:
        other = Library(tmp_path / "other.h5")
        other.put("a", sample_record(0))
        assert stat.S_IMODE(os.stat(other.path).st_mode) == 0o644
    finally:
        os.umask(old)


def test_stale_temp_files_cleaned(tmp_path: Path) -> None:
    lib = Library(tmp_path / "lib.h5")
    lib.put("a", sample_record(0))
    stale = [".lib.h5.tmp-abcd1234", ".lib.h5.tmp-zz_99xy0"]
    unrelated = [".lib.h5.tmp-short", ".other.h5.tmp-abcd1234", "lib.h5.tmp-abcd1234",
                 ".lib.h5.x.tmp-abcd1234"]  # fmt: skip
    for name in stale + unrelated:
        (tmp_path / name).write_bytes(b"half a library")
    assert lib.names() == ["a"]  # reads do not touch them
    assert all((tmp_path / n).exists() for n in stale)
    lib.put("b", sample_record(1))
    assert temp_files(tmp_path) == sorted(unrelated)


def test_default_library_path(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("DMPCTL_LIBRARY", raising=False)
    assert default_library_path() == Path("library/primitives.h5")
    monkeypatch.setenv("DMPCTL_LIBRARY", "")
    assert default_library_path() == Path("library/primitives.h5")
    monkeypatch.setenv("DMPCTL_LIBRARY", str(tmp_path / "mine.h5"))
    assert default_library_path() == tmp_path / "mine.h5"
    assert Library().path == tmp_path / "mine.h5"
    assert Library(tmp_path / "x.h5").path == tmp_path / "x.h5"


def test_space_is_reused(tmp_path: Path) -> None:
    """Replacing entries over and over does not grow the file without bound."""
    lib = Library(tmp_path / "lib.h5")
    expected = {f"p{i}": i for i in range(50)}
    lib.put_many({name: sample_record(seed) for name, seed in expected.items()})
    sizes = []
    for round_ in range(30):
        batch = {f"p{(round_ * 5 + k) % 50}": round_ + k for k in range(5)}
        lib.put_many({name: sample_record(seed) for name, seed in batch.items()}, replace=True)
        expected.update(batch)
        sizes.append(os.path.getsize(lib.path))
    assert max(sizes) < 2.5 * sizes[0], sizes
    size = os.path.getsize(lib.path)
    lib.compact()
    assert os.path.getsize(lib.path) <= size
    assert all(lib.get(name) == sample_record(seed) for name, seed in expected.items())


def test_readers_do_not_lock(tmp_path: Path) -> None:
    """An open reader (e.g. HDFView, h5py) neither blocks writers nor sees their temp file."""
    lib = Library(tmp_path / "lib.h5")
    lib.put("a", sample_record(0))
    with h5py.File(lib.path, "r") as reader:
        lib.put("b", sample_record(1))
        assert sorted(reader["primitives"]) == ["a"]  # still the old, complete file
    assert lib.names() == ["a", "b"]


def test_symlinked_library_stays_a_symlink(tmp_path: Path) -> None:
    real = tmp_path / "real.h5"
    Library(real).put("a", sample_record(0))
    link = tmp_path / "link.h5"
    link.symlink_to(real)
    Library(link).put("b", sample_record(1))
    assert link.is_symlink() and Library(real).names() == ["a", "b"]
    assert not (tmp_path / "link.h5.lock").exists()  # the lock is the target's


def test_threads_queue_for_the_write_lock(tmp_path: Path) -> None:
    import threading

    lib = Library(tmp_path / "lib.h5")
    errors: list[BaseException] = []

    def writer(t: int) -> None:
        try:
            for i in range(10):
                Library(lib.path).put(f"t{t}_{i}", sample_record(i))
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(t,)) for t in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == [] and len(lib.names()) == 40


def test_lock_timeout(tmp_path: Path) -> None:
    import fcntl

    lib = Library(tmp_path / "lib.h5", lock_timeout=0.2)
    lib.put("a", sample_record(0))
    before = lib.path.read_bytes()
    with open(tmp_path / "lib.h5.lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)  # another writer, as far as flock can tell
        with pytest.raises(LibraryError) as info:
            lib.put("b", sample_record(1))
    assert str(info.value) == (
        f"{lib.path}: another process is writing the library "
        f"(waited 0.2 s for the lock on {lib.path}.lock)"
    )
    assert lib.path.read_bytes() == before
    assert lib.names() == ["a"]  # reads need no lock
    lib.put("b", sample_record(1))


def test_automatic_compaction(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from dmpctl.storage import transaction

    lib = Library(tmp_path / "lib.h5")
    lib.put_many({f"p{i}": sample_record(i) for i in range(60)})
    full = os.path.getsize(lib.path)
    monkeypatch.setattr(transaction, "COMPACT_MIN_BYTES", 0)
    lib.remove_many([f"p{i}" for i in range(50)])
    assert os.path.getsize(lib.path) < full / 3
    assert lib.names() == [f"p{i}" for i in range(50, 60)]
    assert all(lib.get(f"p{i}") == sample_record(i) for i in range(50, 60))
    with h5py.File(lib.path, "r") as f:
        assert f.attrs["format"] == b"dmpctl-library" and f.attrs["format_version"] == 1


def test_record_pickles() -> None:
    import pickle

    record = sample_record(2)
    assert pickle.loads(pickle.dumps(record)) == record


def test_single_puts_grow_the_file_by_about_one_entry(tmp_path: Path) -> None:
    """The index is rewritten in place, not leaked at each write (~140 kB here)."""
    lib = Library(tmp_path / "lib.h5")
    lib.put_many({f"p{i}": sample_record(i) for i in range(1000)})
    lib.put("first", sample_record(0))
    start = os.path.getsize(lib.path)
    for i in range(10):
        lib.put(f"a{i}", sample_record(i))
    per_put = (os.path.getsize(lib.path) - start) / 10
    assert per_put < 10_000, per_put  # one entry is ~6.6 kB
