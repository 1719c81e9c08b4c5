"""learn --each into a folder library on Dask: the workers write segments, the client
adopts them in one transaction (dmpctl.storage.adopt). Against the serial run."""

from __future__ import annotations

import json
import os
import time

import pytest

distributed = pytest.importorskip("distributed")

import test_parallel_local  # noqa: E402
from cli_helpers import run  # noqa: E402
from test_parallel_local import EPOCH, write_demos  # noqa: E402

from dmpctl.storage import Library  # noqa: E402
from dmpctl.storage.adopt import TASK_FILE, SegmentJob, clean_dead_jobs  # noqa: E402
from dmpctl.storage.transaction import EntryExistsError  # noqa: E402

cluster = test_parallel_local.cluster  # its module's fixture: a local cluster of 2 workers


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    return write_demos(tmp_path_factory.mktemp("demos"), 60, seed=3)


@pytest.fixture(scope="module")
def serial(demos, tmp_path_factory):
    lib = tmp_path_factory.mktemp("serial") / "lib"
    r = run("learn", "--library", f"{lib}/", "--each", *demos, env=EPOCH)
    assert r.exit_code == 0, r.stderr
    return lib, r.stderr


def folder_state(folder) -> dict:
    """Every file of a folder library and its bytes (the lock file aside)."""
    return {
        n: (folder / n).read_bytes() for n in sorted(os.listdir(folder)) if not n.endswith(".lock")
    }


def assert_same_entries(a, b) -> None:
    la, lb = Library(f"{a}/"), Library(f"{b}/")
    assert la.names() == lb.names()
    assert la.summaries() == lb.summaries()  # the listing, column for column
    for n in la.names():
        assert la.get(n) == lb.get(n), n  # Record ==: bit for bit
        assert la.export_json(n) == lb.export_json(n), n


def learn(lib, files, *extra):
    return run("learn", "--library", f"{lib}/", "--each", *files, *extra, env=EPOCH)


def test_segments_written_by_workers_read_as_the_serial_library(cluster, demos, serial, tmp_path):
    lib = tmp_path / "lib"
    r = learn(lib, demos, "--scheduler", cluster, "--chunk-size", "4")
    assert r.exit_code == 0, r.stderr
    assert r.stderr == serial[1]  # the same "stored ..." lines, in file order
    assert_same_entries(serial[0], lib)
    manifest = json.loads((lib / "manifest.json").read_text())
    # 15 tasks merged on the 2 workers into 2 segments, listed in file order
    assert manifest["segments"] == ["seg-0000000001.h5", "seg-0000000002.h5"]
    first = [manifest["ranges"][s]["primitives"] for s in manifest["segments"]]
    assert first == [["demo_0000", "demo_0031"], ["demo_0032", "demo_0059"]]
    # no task file nor job lock is left
    assert sorted(os.listdir(lib)) == ["manifest.json", "manifest.json.lock", *manifest["segments"]]


def test_adopted_into_a_library_with_entries_and_replace(cluster, demos, serial, tmp_path):
    lib = tmp_path / "lib"
    assert learn(lib, demos[:10]).exit_code == 0  # serially: one segment
    r = learn(lib, demos[5:], "--scheduler", cluster, "--chunk-size", "8")
    assert r.exit_code == 1
    assert r.stderr.startswith("Error: primitives 'demo_0005', ") and "already exist" in r.stderr
    r = learn(lib, demos[5:], "--scheduler", cluster, "--chunk-size", "8", "--replace")
    assert r.exit_code == 0, r.stderr
    assert_same_entries(serial[0], lib)
    assert len(json.loads((lib / "manifest.json").read_text())["segments"]) == 3
    assert Library(f"{lib}/").get("demo_0003") == Library(f"{serial[0]}/").get("demo_0003")


def test_failed_job_leaves_the_library_untouched(cluster, demos, tmp_path):
    lib = tmp_path / "lib"
    assert learn(lib, demos[:3]).exit_code == 0
    before = folder_state(lib)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0,1\n0.1,abc\n0.2,3\n")
    files = [*demos[3:40], str(bad), *demos[40:]]
    r = learn(lib, files, "--scheduler", cluster, "--chunk-size", "2")
    assert r.exit_code == 1
    assert r.stderr == f"Error: {bad}:3: column 'x': not a number: 'abc'\n"
    # the tasks that finished wrote task segments: all deleted, nothing adopted; a task
    # still running when the job failed deletes what it writes (wait for it to end)
    deadline = time.monotonic() + 30
    while folder_state(lib) != before and time.monotonic() < deadline:
        time.sleep(0.1)
    assert folder_state(lib) == before
    assert Library(f"{lib}/").names() == ["demo_0000", "demo_0001", "demo_0002"]


def test_keep_going_adopts_the_good_files(cluster, demos, serial, tmp_path):
    lib = tmp_path / "lib"
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0,1\n0.1,abc\n0.2,3\n")
    files = [*demos[:7], str(bad), *demos[7:12]]
    r = learn(lib, files, "--scheduler", cluster, "--chunk-size", "4", "--keep-going")
    assert r.exit_code == 1
    assert r.stderr.count("stored ") == 12 and r.stderr.endswith("not a number: 'abc'\n")
    assert Library(f"{lib}/").names() == [f"demo_{i:04d}" for i in range(12)]
    for n in Library(f"{lib}/").names():
        assert Library(f"{lib}/").get(n) == Library(f"{serial[0]}/").get(n)


def test_a_clash_found_at_adoption_writes_nothing(demos, tmp_path):
    """Another writer stores a name while the job runs: the adoption refuses it all."""
    from dmpctl.learning import LearnOptions
    from dmpctl.parallel import learn_each

    lib = Library(f"{tmp_path / 'lib'}/")
    names = [os.path.basename(p)[:-4] for p in demos[:6]]
    with pytest.raises(EntryExistsError, match="'demo_0004' already exists"):
        with lib.writing_job() as job:
            out = learn_each(demos[:6], names, LearnOptions(), job=job)
            assert out.records == {} and len(out.segments) == 6  # one file per serial task
            assert all(TASK_FILE.fullmatch(s.file) for s in out.segments)
            other = learn_each(demos[4:5], ["demo_0004"], LearnOptions())
            lib.put_many(other.records, index=other.index)  # another writer, meanwhile
            lib.adopt(out.segments, names)
    assert lib.names() == ["demo_0004"]
    assert not [n for n in os.listdir(lib.path) if TASK_FILE.fullmatch(n)]


def test_next_writer_deletes_the_files_of_a_dead_job(demos, tmp_path):
    from dmpctl.learning import learn_file
    from dmpctl.storage.transaction import check_records

    folder = tmp_path / "lib"
    folder.mkdir()
    item = learn_file(demos[0], "demo_0000", _options())
    plan = check_records({"demo_0000": item.record}, {"demo_0000": item.index})
    dead = SegmentJob(str(folder), "0123456789ab")  # its client was killed: no lock is held
    dead.lock.write_text("")
    part = dead.write(0, plan)
    assert part.count == 1 and part.span["primitives"] == ["demo_0000", "demo_0000"]
    with Library(f"{folder}/").writing_job() as live:  # a running job's files are kept
        live.write(1, plan)
        clean_dead_jobs(folder)
        kept = [f".job-{live.job}.lock", "manifest.json.lock", f"task-{live.job}-000001.h5"]
        assert sorted(os.listdir(folder)) == kept
    Library(f"{folder}/").put("demo_0000", item.record)
    assert not [n for n in os.listdir(folder) if n.startswith(("task-", ".job-"))]


def _options():
    from dmpctl.learning import LearnOptions

    return LearnOptions()


def test_robot_stored_by_the_workers(cluster, tmp_path, monkeypatch):
    pytest.importorskip("pinocchio")
    from test_cli_robot import ARM_URDF

    from dmpctl.robot.store import stored_robot

    (tmp_path / "arm3.urdf").write_text(ARM_URDF)
    t = [i / 100 for i in range(201)]
    rows = "".join(f"{v:.2f},{0.4 * v:.4f},{0.3 * v:.4f},{-0.6 * v:.4f}\n" for v in t)
    files = []
    for k in range(3):
        (tmp_path / f"swing{k}.csv").write_text("t,yaw,shoulder,elbow\n" + rows)
        files.append(f"swing{k}.csv")
    monkeypatch.chdir(tmp_path)  # relative paths: the workers read them as the command does
    r = learn("lib", files, "--robot", "arm3.urdf", "--scheduler", cluster, "--chunk-size", "1")
    assert r.exit_code == 0, r.stderr
    for k in range(3):
        robot = stored_robot(Library("lib/"), f"swing{k}")
        assert robot.name == "arm3" and robot.urdf == ARM_URDF
