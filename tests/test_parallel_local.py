"""learn --each and generalize on a local Dask cluster of 2 workers, against the serial run.

One LocalCluster serves the module (the commands reach it with --scheduler);
one test starts its own with --workers 2. Its scheduler lets a task survive
one worker death (allowed-failures 1), so a task that always kills its worker
fails fast.
"""

from __future__ import annotations

import logging
import os
import sys

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

import cloudpickle  # noqa: E402
import h5py  # noqa: E402
from cli_helpers import SAMPLES, run  # noqa: E402

import dmpctl.parallel  # noqa: E402
from dmpctl.storage import Library  # noqa: E402

# The worker-killing tasks below are sent to the workers by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

EPOCH = {"SOURCE_DATE_EPOCH": "1700000000"}


def write_demos(folder, n: int, n_samples: int = 50, seed: int = 0) -> list[str]:
    """``n`` small 2-D demonstrations (minimum-jerk reaches with a bump), one CSV each."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    paths = []
    for i in range(n):
        T = rng.uniform(0.5, 2.0)
        t = np.linspace(0.0, T, n_samples)
        u = t / T
        s = 10 * u**3 - 15 * u**4 + 6 * u**5
        bump = np.sin(np.pi * s) ** 2
        x = rng.uniform(-1, 1) * s + rng.uniform(-0.2, 0.2) * bump
        y = rng.uniform(-1, 1) * s + rng.uniform(-0.2, 0.2) * bump * bump
        p = folder / f"demo_{i:04d}.csv"
        rows = np.column_stack([t, x, y]).tolist()
        p.write_text("t,x,y\n" + "".join(",".join(map(repr, r)) + "\n" for r in rows))
        paths.append(str(p))
    return paths


def assert_same_library(a, b) -> None:
    la, lb = Library(a), Library(b)
    assert la.names() == lb.names()
    for n in la.names():
        assert la.get(n) == lb.get(n), n  # Record ==: bit for bit


@pytest.fixture(scope="module")
def cluster():
    import dask

    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        c = distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
    try:
        yield c.scheduler_address
    finally:
        c.close()


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    return write_demos(tmp_path_factory.mktemp("demos"), 200)


@pytest.fixture(scope="module")
def serial_lib(demos, tmp_path_factory):
    lib = tmp_path_factory.mktemp("serial") / "lib.h5"
    r = run("learn", "--library", lib, "--each", *demos, env=EPOCH)
    assert r.exit_code == 0, r.stderr
    return lib, r.stderr  # the "stored ..." messages


def test_learn_200_files_same_as_serial(cluster, demos, serial_lib, tmp_path):
    lib = tmp_path / "lib.h5"
    r = run("learn", "--library", lib, "--each", *demos, "--scheduler", cluster, env=EPOCH)
    assert r.exit_code == 0, r.stderr
    assert r.stdout == ""
    assert r.stderr == serial_lib[1]
    assert_same_library(serial_lib[0], lib)


def generalize(library, *args, env=None):
    return run("generalize", "--library", library, *args, env=env)


def test_generalize_20000_goals_same_as_serial(cluster, library, tmp_path):
    # 200 x 100 goals of a 2-D stroke, with a limit that some break (exit 3)
    grid = ["--goal-grid", "x=-0.1:0.3:200", "--goal-grid", "y=-0.2:0.2:100", "--max-acc", "2"]
    keep = "--keep-output"  # exit 3 keeps no output without it
    r1 = generalize(library, "s_1", *grid, "--summary", tmp_path / "serial.csv", keep)
    r2 = generalize(
        library, "s_1", *grid, "--summary", tmp_path / "dask.csv", "--scheduler", cluster, keep
    )
    assert r1.exit_code == r2.exit_code == 3
    assert r1.stderr == r2.stderr
    assert (tmp_path / "serial.csv").read_bytes() == (tmp_path / "dask.csv").read_bytes()
    assert len((tmp_path / "dask.csv").read_text().splitlines()) == 20001


def test_generalize_workers_2_starts_a_local_cluster(library, tmp_path):
    grid = ["--goal-grid", "x=-0.1:0.3:100", "--goal-grid", "y=-0.2:0.2:200"]
    r1 = generalize(library, "s_1", *grid)
    r2 = generalize(library, "s_1", *grid, "--workers", "2", "--chunk-size", "3001")
    assert r1.exit_code == r2.exit_code == 0, r2.stderr
    assert r1.stdout == r2.stdout  # the summary on stdout, byte for byte


def test_generalize_outputs_same_as_serial(cluster, library, tmp_path):
    # two durations and --fit-limits (every run its own duration); chunks cut across both
    args = ["s_1", "--goal-grid", "x=-0.3:0.3:23", "--durations", "1,2", "--max-acc", "3"]
    args += ["--fit-limits"]
    for tag, extra in (("serial", []), ("dask", ["--scheduler", cluster, "--chunk-size", "7"])):
        out = [tmp_path / f"{tag}.csv", tmp_path / f"{tag}.h5"]
        r = generalize(library, *args, "-o", out[0], "--summary", tmp_path / f"{tag}_s.csv", *extra)
        assert r.exit_code == 0, r.stderr
        r = generalize(library, *args, "-o", out[1], *extra)
        assert r.exit_code == 0, r.stderr
    for name in ("{}.csv", "{}_s.csv"):
        serial, dask = (tmp_path / name.format(tag) for tag in ("serial", "dask"))
        assert serial.read_bytes() == dask.read_bytes()
    with h5py.File(tmp_path / "serial.h5") as a, h5py.File(tmp_path / "dask.h5") as b:
        assert sorted(a) == sorted(b)
        assert dict(a.attrs) == dict(b.attrs)
        for key in a:
            assert a[key].dtype == b[key].dtype
            np.testing.assert_array_equal(a[key][()], b[key][()], strict=True)


@pytest.mark.parametrize("name", ["s_1", "wipe", "pose"])
def test_every_kind_and_obstacles_on_dask_same_as_serial(cluster, kinds_library, tmp_path, name):
    # one pipeline: obstacles (discrete), anchors (rhythmic), poses, on either runner
    args = {
        "s_1": ["--goal-grid", "x=0.02:0.06:12", "--obstacle", "0.01,0.01,r=0.004"],
        "wipe": ["--goal-grid", "x=0:1:12", "--cycles", "2"],
        "pose": ["--goal-grid", "z=0.2:0.3:12", "--goal-quat", "0,1,0,0"],
    }[name]
    outs = []
    for extra in ([], ["--scheduler", cluster, "--chunk-size", "5"]):
        r = generalize(kinds_library, name, *args, "-o", "-", *extra)
        assert r.exit_code == 0, r.stderr
        outs.append(r.stdout)
        r = generalize(kinds_library, name, *args, *extra)
        assert r.exit_code == 0, r.stderr
        outs.append(r.stdout)
    assert outs[0] == outs[2] and outs[1] == outs[3]
    assert len(outs[1].splitlines()) == 13  # header and 12 runs


@pytest.fixture(scope="module")
def kinds_library(tmp_path_factory):
    lib = tmp_path_factory.mktemp("kinds") / "k.h5"
    for args in (
        [SAMPLES / "strokes" / "s_1.csv", "--name", "s_1"],
        [SAMPLES / "wiping.csv", "--kind", "rhythmic", "--name", "wipe"],
        [SAMPLES / "ee_pose_ros2.mcap", "--name", "pose"],
    ):
        r = run("learn", "--library", lib, *args)
        assert r.exit_code == 0, r.stderr
    return lib


def test_long_csv_to_stdout_same_as_serial(cluster, library, tmp_path):
    starts = tmp_path / "starts.csv"  # one start per goal
    starts.write_text("x,y\n" + "".join(f"{0.01 * i},{-0.02 * i}\n" for i in range(9)))
    args = ["s_1", "--goal-grid", "x=-0.3:0.3:9", "--starts", starts, "-o", "-"]
    r1 = generalize(library, *args)
    r2 = generalize(library, *args, "--scheduler", cluster, "--chunk-size", "2")
    assert r1.exit_code == r2.exit_code == 0
    assert r1.stdout == r2.stdout


# -- failures ---------------------------------------------------------------------------------


@pytest.fixture
def with_bad_file(demos, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0,1\n0.1,abc\n0.2,3\n")
    files = demos[:30] + [str(bad)] + demos[30:40]
    return files, f"Error: {bad}:3: column 'x': not a number: 'abc'\n"


@pytest.mark.parametrize("where", ["serial", "dask"])
def test_bad_file_fails_and_writes_nothing(cluster, with_bad_file, tmp_path, where):
    files, message = with_bad_file
    lib = tmp_path / "lib.h5"
    extra = ["--scheduler", cluster] if where == "dask" else []
    r = run("learn", "--library", lib, "--each", *files, *extra)
    assert r.exit_code == 1
    assert r.stderr == message
    assert r.stdout == ""
    assert not lib.exists()


@pytest.mark.parametrize("where", ["serial", "dask"])
def test_keep_going_stores_the_rest(cluster, with_bad_file, serial_lib, tmp_path, where):
    files, message = with_bad_file
    lib = tmp_path / "lib.h5"
    extra = ["--scheduler", cluster, "--chunk-size", "4"] if where == "dask" else []
    r = run("learn", "--library", lib, "--each", *files, "--keep-going", *extra, env=EPOCH)
    assert r.exit_code == 1
    # one line per failed file after the messages of the stored ones
    assert r.stderr.endswith(message) and r.stderr.count("Error: ") == 1
    assert r.stderr.count("stored ") == 40 and r.stdout == ""
    stored = Library(lib)
    assert len(stored.names()) == 40 and "bad" not in stored.names()
    serial = Library(serial_lib[0])
    for n in stored.names():
        assert stored.get(n) == serial.get(n)
    r = run("learn", "--library", lib, "--each", *files, "--keep-going", "--json", *extra)
    assert r.exit_code == 1  # every name exists now: nothing is written
    assert "already exist" in r.stderr


def _killing(marker: str, always: bool):
    """A learn task that kills its worker process (once, or every time)."""

    def task(*args):
        import importlib
        import os

        if always:
            with open(marker, "a") as fh:
                fh.write("x")
            os._exit(1)
        try:
            # O_EXCL: of two tasks racing on two workers, only the first kills its worker.
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return importlib.import_module("dmpctl.parallel.each")._learn_files(*args)
        os.write(fd, b"x")
        os.close(fd)
        os._exit(1)

    return task


def test_worker_killed_during_a_job_is_retried(cluster, demos, serial_lib, tmp_path, monkeypatch):
    marker = tmp_path / "killed"
    monkeypatch.setattr(dmpctl.parallel.each, "_learn_files", _killing(str(marker), always=False))
    lib = tmp_path / "lib.h5"
    r = run("learn", "--library", lib, "--each", *demos[:24], "--scheduler", cluster, env=EPOCH)
    assert r.exit_code == 0, r.stderr
    assert marker.read_text() == "x"  # one worker died
    assert len(Library(lib).names()) == 24
    serial = Library(serial_lib[0])
    for n in Library(lib).names():
        assert Library(lib).get(n) == serial.get(n)


def test_job_that_cannot_finish_leaves_the_library_untouched(cluster, demos, tmp_path, monkeypatch):
    lib = tmp_path / "lib.h5"
    r = run("learn", "--library", lib, "--each", demos[0])
    assert r.exit_code == 0
    before = lib.read_bytes()
    marker = tmp_path / "killed"
    monkeypatch.setattr(dmpctl.parallel.each, "_learn_files", _killing(str(marker), always=True))
    args = ["--each", *demos[1:5], "--scheduler", cluster, "--chunk-size", "4"]  # one task
    r = run("learn", "--library", lib, *args)
    assert r.exit_code == 1
    assert r.stderr.startswith("Error: ") and r.stderr.count("\n") == 1
    assert "every Dask worker that ran it died" in r.stderr
    assert "nothing was written" in r.stderr
    assert lib.read_bytes() == before
    assert marker.read_text() == "xx"  # allowed-failures 1: two deaths, then Dask gave up


# -- the API ----------------------------------------------------------------------------------


def test_learn_each_progress_per_file(cluster, demos):
    from dmpctl.learning import LearnOptions
    from dmpctl.parallel import DaskRunner, SerialRunner, learn_each

    names = [os.path.basename(p)[:-4] for p in demos[:20]]
    client = distributed.Client(cluster, set_as_default=False)
    try:
        for runner in (SerialRunner(), DaskRunner(client)):
            seen = []
            out = learn_each(
                demos[:20], names, LearnOptions(), runner=runner, chunk_size=3, progress=seen.append
            )
            assert list(out.records) == names
            assert sorted(seen) == seen and seen[-1] == 20
            assert len(seen) == (20 if isinstance(runner, SerialRunner) else 7)
    finally:
        client.close()


# -- Parquet: parts written by the workers ------------------------------------------------------


def test_parquet_folder_on_dask_same_as_serial_and_single_file(cluster, library, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    ds = pytest.importorskip("pyarrow.dataset")
    args = ["s_1", "--goal-grid", "x=-0.3:0.3:23", "--durations", "1,2", "--max-acc", "3"]
    args += ["--fit-limits"]
    single = {"runs": tmp_path / "serial.parquet", "summary": tmp_path / "serial_s.parquet"}
    r = generalize(library, *args, "-o", single["runs"], "--summary", single["summary"])
    assert r.exit_code == 0, r.stderr
    on_dask = tmp_path / "dask.parquet"
    r = generalize(library, *args, "-o", on_dask, "--scheduler", cluster, "--chunk-size", "7")
    assert r.exit_code == 0, r.stderr
    assert on_dask.read_bytes() == single["runs"].read_bytes()  # the client's file, bit for bit
    runs = {}
    for tag, extra in (
        ("serial", []),
        ("scheduler", ["--scheduler", cluster, "--chunk-size", "7"]),
        ("workers", ["--workers", "2"]),
    ):
        folders = {"runs": tmp_path / tag, "summary": tmp_path / f"{tag}_s"}
        out = ["-o", f"{folders['runs']}/", "--summary", f"{folders['summary']}/"]
        r = generalize(library, *args, *out, *extra)
        assert r.exit_code == 0, r.stderr
        for table, folder in folders.items():
            assert ds.dataset(folder).to_table().equals(pq.read_table(single[table])), tag
        runs[tag] = sorted(os.listdir(folders["runs"]))
    assert len(runs["scheduler"]) == 8  # 46 runs in parts of 7, and the manifest
    assert sorted(e for e in os.listdir(tmp_path) if e.startswith(".")) == []


def _failing_part(first_bad: int, marker: str):
    """generalize's task, raising a DataError for the part from run ``first_bad`` on."""

    def task(kind, mapping, sweep, first_run, wanted, index):
        import importlib
        import time

        from dmpctl.errors import DataError

        if first_run == first_bad:
            time.sleep(1.0)  # the other parts are written meanwhile
            raise DataError("injected: a bad part")
        got = importlib.import_module("dmpctl.jobs.generalize").run_part(
            kind, mapping, sweep, first_run, wanted, index
        )
        with open(marker, "a") as fh:
            fh.write(f"{index}\n")
        return got

    return task


def test_failed_task_leaves_no_parts_and_no_manifest(cluster, library, tmp_path, monkeypatch):
    import dmpctl.jobs.generalize as job

    marker = tmp_path / "done"
    monkeypatch.setattr(job, "run_part", _failing_part(12, str(marker)))
    out = tmp_path / "out"
    args = ["s_1", "--goal-grid", "x=-0.3:0.3:16", "--chunk-size", "4", "--scheduler", cluster]
    r = generalize(library, *args, "-o", f"{out}/", "--summary", f"{tmp_path / 'sum'}/")
    assert r.exit_code == 1
    assert r.stderr == "Error: injected: a bad part\n"
    assert len(marker.read_text().split()) == 3  # three parts were written, then discarded
    assert sorted(os.listdir(tmp_path)) == ["done", "lib.h5"]
