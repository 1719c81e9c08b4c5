"""The one atomic writer (dmpctl.io.atomic): modes, umask, failures, stdout, threads."""

from __future__ import annotations

import os
import re
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from dmpctl.errors import DataError, LibraryError, UsageError
from dmpctl.io import atomic
from dmpctl.io.atomic import PendingFile, atomic_output, atomic_path, current_umask, temp_pattern


def mode_of(path: Path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def umask():
    """Set the process umask for one test (set before any thread starts), then restore it."""
    old = os.umask(0o022)
    yield os.umask
    os.umask(old)


@pytest.fixture(params=["proc", "probe"])
def umask_source(request, monkeypatch):
    """Run a test with the umask read from /proc, and again through the probe fallback."""
    if request.param == "probe":
        monkeypatch.setattr(atomic, "_proc_umask", lambda: None)
    elif atomic._proc_umask() is None:
        pytest.skip("no Umask: line in /proc/self/status")
    return request.param


@pytest.fixture
def fast_switching():
    """Switch threads as often as possible, so that races show up in a short test."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    yield
    sys.setswitchinterval(old)


def test_current_umask_reads_without_changing(umask, umask_source, tmp_path) -> None:
    for mask in (0o022, 0o027, 0o002, 0o077, 0o000):
        umask(mask)
        assert current_umask() == mask
        assert current_umask(tmp_path) == mask
        assert os.umask(mask) == mask  # still set
    assert os.listdir(tmp_path) == []  # the probe cleans up after itself


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o002, 0o077])
def test_new_file_mode_respects_umask(tmp_path, umask, umask_source, mask) -> None:
    umask(mask)
    with atomic_output(tmp_path / "a.txt") as f:
        f.write("x")
    with atomic_path(tmp_path / "b.h5") as temp:
        temp.write_bytes(b"y")
    with atomic_path(tmp_path / "c.h5", new_mode=0o644) as temp:
        temp.write_bytes(b"z")
    plain = tmp_path / "plain"
    plain.write_text("")  # what open() gives a new file
    assert mode_of(tmp_path / "a.txt") == mode_of(plain) == 0o666 & ~mask
    assert mode_of(tmp_path / "b.h5") == 0o666 & ~mask
    assert mode_of(tmp_path / "c.h5") == 0o644 & ~mask


@pytest.mark.parametrize("old_mode", [0o640, 0o604, 0o600, 0o755])
def test_mode_kept_when_replacing(tmp_path, umask, old_mode) -> None:
    umask(0o077)  # would give 0600 to a new file: the old mode must win
    for name, write in (
        ("a.txt", lambda p: atomic_output(p)),
        ("b.bin", lambda p: atomic_output(p, "wb")),
    ):
        p = tmp_path / name
        p.write_bytes(b"old")
        os.chmod(p, old_mode)
        with write(p) as f:
            f.write("new" if name.endswith(".txt") else b"new")
        assert p.read_bytes() == b"new"
        assert mode_of(p) == old_mode
    p = tmp_path / "c.h5"
    p.write_bytes(b"old")
    os.chmod(p, old_mode)
    with atomic_path(p, new_mode=0o644) as temp:
        temp.write_bytes(b"new")
    assert p.read_bytes() == b"new" and mode_of(p) == old_mode


def test_temp_file_is_beside_the_target_and_named_for_it(tmp_path) -> None:
    target = tmp_path / "out.rrd"
    with atomic_path(target) as temp:
        assert temp.parent == tmp_path and temp.exists() and temp.stat().st_size == 0
        assert temp_pattern(target).fullmatch(temp.name)
        assert not temp_pattern(tmp_path / "other.rrd").fullmatch(temp.name)
        assert not target.exists()  # nothing there until the block succeeds
        temp.write_bytes(b"data")
    assert target.read_bytes() == b"data"
    assert os.listdir(tmp_path) == ["out.rrd"]


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
@pytest.mark.parametrize("api", ["output", "path"])
def test_exception_leaves_target_untouched_and_no_temp(tmp_path, exc, api) -> None:
    old = tmp_path / "old.txt"
    old.write_text("old content")
    os.chmod(old, 0o640)
    for target in (old, tmp_path / "new.txt"):
        with pytest.raises(type(exc)):
            if api == "output":
                with atomic_output(target) as f:
                    f.write("half")
                    raise exc
            else:
                with atomic_path(target) as temp:
                    temp.write_text("half")
                    raise exc
    assert old.read_text() == "old content" and mode_of(old) == 0o640
    assert os.listdir(tmp_path) == ["old.txt"]


def test_failed_rename_removes_the_temp_file(tmp_path, monkeypatch) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")

    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", refuse)
    with pytest.raises(OSError, match="No space"):
        with atomic_output(target) as f:
            f.write("new")
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["out.txt"]


def test_fsyncs_the_file_then_the_folder(tmp_path, monkeypatch) -> None:
    synced: list[str] = []
    real_fsync = os.fsync

    def fsync(fd: int) -> None:
        synced.append("folder" if stat.S_ISDIR(os.fstat(fd).st_mode) else "file")
        real_fsync(fd)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    with atomic_output(tmp_path / "out.txt") as f:
        f.write("x")
    assert synced == ["file", "folder"]


def test_stdout_text_and_binary(tmp_path, monkeypatch, capsysbinary) -> None:
    monkeypatch.chdir(tmp_path)
    with atomic_output("-") as f:
        f.write("hello\n")
    with atomic_output("-", "wb") as f:
        f.write(b"\x89MCAP")
    assert capsysbinary.readouterr().out == b"hello\n\x89MCAP"
    assert os.listdir(tmp_path) == []  # no temp file, no file named "-"


def test_errors_name_the_target_and_create_nothing(tmp_path) -> None:
    missing = tmp_path / "nope" / "out.csv"
    with pytest.raises(DataError, match=f"^{re.escape(str(missing))}: folder does not exist$"):
        with atomic_output(missing):
            pass
    with pytest.raises(DataError, match=f"^{re.escape(str(tmp_path))}: is a folder$"):
        with atomic_path(tmp_path):
            pass
    with pytest.raises(LibraryError, match="^lib.h5: folder does not exist$"):
        PendingFile(missing, error=LibraryError, shown="lib.h5")
    with pytest.raises(UsageError, match="mode must be 'w' or 'wb'"):
        with atomic_output(tmp_path / "x", "a"):
            pass
    assert os.listdir(tmp_path) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in read-only folders")
def test_unwritable_folder(tmp_path) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        message = f"{folder / 'x'}: cannot write in folder {folder} ("
        with pytest.raises(DataError, match=re.escape(message)):
            with atomic_path(folder / "x"):
                pass
    finally:
        folder.chmod(0o700)


def test_pending_file_commit_and_discard(tmp_path) -> None:
    target = tmp_path / "lib.h5"
    kept = PendingFile(target, new_mode=0o644)
    kept.path.write_bytes(b"one")
    dropped = PendingFile(target)
    dropped.path.write_bytes(b"two")
    dropped.discard()
    dropped.discard()  # twice is harmless
    kept.commit()
    assert target.read_bytes() == b"one"
    assert os.listdir(tmp_path) == ["lib.h5"]
    with pytest.raises(UsageError, match="already committed or discarded"):
        kept.commit()


def test_many_threads_get_the_right_mode(tmp_path, umask, umask_source, fast_switching) -> None:
    # Reading the umask by setting it (os.umask(0); os.umask(old)) would, for a moment,
    # give files created by other threads 0666: plain open()s running alongside the
    # atomic writers must see the known umask every time, and so must the writers.
    # (fast_switching makes that race show up: such a reader failed 8 of 10 runs.)
    umask(0o037)
    want = 0o666 & ~0o037
    n_threads, per_thread = 12, 25
    barrier = threading.Barrier(2 * n_threads)
    errors: list[BaseException] = []

    def writer(k: int) -> None:
        try:
            barrier.wait()
            for i in range(per_thread):
                with atomic_output(tmp_path / f"atomic_{k}_{i}.txt") as f:
                    f.write("x")
        except BaseException as exc:  # reported below: pytest does not see thread errors
            errors.append(exc)

    def plain(k: int) -> None:
        try:
            barrier.wait()
            for i in range(per_thread * 4):
                (tmp_path / f"plain_{k}_{i}.txt").write_text("x")
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(n_threads)]
    threads += [threading.Thread(target=plain, args=(k,)) for k in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors, errors
    files = sorted(tmp_path.iterdir())
    assert len(files) == n_threads * per_thread * 5  # and no temp file left
    wrong = {p.name: oct(mode_of(p)) for p in files if mode_of(p) != want}
    assert not wrong
    assert os.umask(0o037) == 0o037


def test_import_is_cheap() -> None:
    code = "import sys, dmpctl.io.atomic; print('numpy' in sys.modules, 'h5py' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
