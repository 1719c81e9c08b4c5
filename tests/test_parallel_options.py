"""--workers / --scheduler / --chunk-size / --keep-going: usage, and Dask as an optional extra."""

from __future__ import annotations

import socket
import subprocess
import sys
import textwrap

import pytest
from cli_helpers import SAMPLES, run

import dmpctl.parallel
from dmpctl.parallel import ClusterSpec, runs_per_task

STROKE = str(SAMPLES / "strokes" / "s_1.csv")
HINT = "pip install 'dmpctl[cluster]'"


@pytest.fixture
def no_dask(monkeypatch):
    """As if Dask were not installed: importing it fails."""
    for mod in ("distributed", "dask", "dask.distributed"):
        monkeypatch.setitem(sys.modules, mod, None)


def test_workers_without_dask(no_dask, tmp_path):
    r = run("learn", "--library", tmp_path / "lib.h5", "--each", STROKE, "--workers", "2")
    assert r.exit_code == 2
    assert r.stderr == f"Error: --workers needs Dask: {HINT}\n"
    assert not (tmp_path / "lib.h5").exists()


def test_scheduler_without_dask(no_dask, library):
    args = ["generalize", "--library", library, "s_1", "--goal-grid", "x=0:1:3"]
    r = run(*args, "--scheduler", "tcp://127.0.0.1:8786")
    assert r.exit_code == 2
    assert r.stderr == f"Error: --scheduler needs Dask: {HINT}\n"
    r = run(*args)  # serial runs need no Dask
    assert r.exit_code == 0, r.stderr


def test_serial_commands_do_not_import_dask(built_library, tmp_path):
    code = textwrap.dedent(
        f"""
        import sys
        from dmpctl.cli.main import cli
        for args in (
            ["learn", "--library", {str(tmp_path / "l.h5")!r}, "--each", {STROKE!r}],
            ["generalize", "--library", {str(built_library)!r}, "s_1", "--goal-grid", "x=0:1:3"],
        ):
            assert cli.main(args=args, standalone_mode=False) in (0, None)
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed")))
        """
    )
    p = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--each", STROKE, "--workers", "0"], "--workers must be at least 1, got 0"),
        (
            ["--each", STROKE, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
            "give --workers N or --scheduler ADDRESS, not both",
        ),
        (
            ["--each", STROKE, "--workers", "2", "--chunk-size", "0"],
            "--chunk-size must be at least 1, got 0",
        ),
        (
            [STROKE, "--name", "s", "--workers", "2"],
            "--workers, --scheduler and --keep-going work with --each",
        ),
        (
            [STROKE, "--name", "s", "--keep-going"],
            "--workers, --scheduler and --keep-going work with --each",
        ),
    ],
)
def test_learn_usage(args, message, tmp_path):
    r = run("learn", "--library", tmp_path / "lib.h5", *args)
    assert r.exit_code == 2
    assert r.stderr == f"Error: {message}\n"


def test_scheduler_from_the_environment_is_ignored_without_each(tmp_path):
    # a cluster address in the environment does not break a pooled learn
    env = {"DASK_SCHEDULER_ADDRESS": "tcp://127.0.0.1:1"}
    r = run("learn", "--library", tmp_path / "lib.h5", STROKE, "--name", "s", env=env)
    assert r.exit_code == 0, r.stderr


def test_unreachable_scheduler(library, monkeypatch):
    pytest.importorskip("distributed")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(dmpctl.parallel.runners, "CONNECT_TIMEOUT", 1.0)
    address = f"tcp://127.0.0.1:{port}"
    args = ["generalize", "--library", library, "s_1", "--goal-grid", "x=0:1:3"]
    r = run(*args, "--scheduler", address)
    assert r.exit_code == 1
    assert r.stderr.startswith(f"Error: --scheduler {address}: cannot reach the Dask scheduler (")
    assert r.stderr.count("\n") == 1


def test_serial_keep_going_with_a_missing_file(tmp_path):
    lib = tmp_path / "lib.h5"
    missing = str(tmp_path / "nope.csv")
    r = run("learn", "--library", lib, "--each", STROKE, missing, "--keep-going", "--json")
    assert r.exit_code == 1
    assert r.stderr == f"Error: {missing}: no such file\n"
    assert '"failed": [' in r.stdout and '"name": "s_1"' in r.stdout


def test_cluster_spec_and_default_chunks():
    assert not ClusterSpec().distributed
    assert ClusterSpec(workers=2).distributed and ClusterSpec(scheduler="tcp://h:1").distributed
    assert ClusterSpec(scheduler="tcp://h:1").option == "scheduler"
    # at least 4 tasks per worker thread, at most RUNS_PER_TASK runs per task
    assert runs_per_task(1000, 2) == 125
    assert runs_per_task(10**7, 2) == dmpctl.parallel.RUNS_PER_TASK
    # writing trajectories: bounded by samples per task
    assert runs_per_task(10**7, 2, samples_per_run=1000, writing=True) == (1 << 16) // 1000
