"""Both commands on a separately started ``dask scheduler`` / ``dask worker`` pair (loopback).

The scheduler listens on 127.0.0.1 at a port of its choosing (``--port 0``) and
writes its address to a scheduler file; two single-threaded worker processes
join it from another folder. Both are stopped at the end of the module.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

distributed = pytest.importorskip("distributed")

from cli_helpers import run  # noqa: E402
from test_parallel_local import EPOCH, assert_same_library, write_demos  # noqa: E402

START_TIMEOUT = 60.0


def _stop(procs) -> None:
    for p in reversed(procs):  # workers first
        if p.poll() is None:
            p.terminate()
    for p in reversed(procs):
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dask")
    (folder / "workers").mkdir()
    sched_file = folder / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs = []
    log = open(folder / "dask.log", "w")  # noqa: SIM115
    try:
        procs.append(
            subprocess.Popen(
                [*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
                + ["--scheduler-file", str(sched_file)],
                cwd=folder,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        )
        deadline = time.monotonic() + START_TIMEOUT
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert procs[0].poll() is None, (folder / "dask.log").read_text()
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(
            subprocess.Popen(
                [*dask, "worker", address, "--nworkers", "2", "--nthreads", "1"]
                + ["--host", "127.0.0.1", "--no-dashboard"],
                cwd=folder / "workers",
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        )
        with distributed.Client(address, timeout=START_TIMEOUT, set_as_default=False) as c:
            c.wait_for_workers(2, timeout=START_TIMEOUT)
        yield address
    finally:
        _stop(procs)
        log.close()


def test_learn_on_a_scheduler_worker_pair(scheduler, tmp_path):
    demos = write_demos(tmp_path / "demos", 40, seed=1)
    serial, dask = tmp_path / "serial.h5", tmp_path / "dask.h5"
    r1 = run("learn", "--library", serial, "--each", *demos, env=EPOCH)
    r2 = run("learn", "--library", dask, "--each", *demos, "--scheduler", scheduler, env=EPOCH)
    assert r1.exit_code == r2.exit_code == 0, r2.stderr
    assert r1.stdout == r2.stdout
    assert_same_library(serial, dask)


def test_generalize_on_a_scheduler_worker_pair_from_the_environment(scheduler, library, tmp_path):
    # --max-vel 1 breaks in some runs (exit 3): --keep-output keeps the summaries to compare
    args = ["generalize", "--library", library, "arm_reach", "--max-vel", "1", "--keep-output"]
    args += ["--goal-grid", "panda_joint1=-0.5:0.5:40", "--goal-grid", "panda_joint2=-0.3:0.3:50"]
    r1 = run(*args, "--summary", tmp_path / "serial.csv")
    r2 = run(*args, "--summary", tmp_path / "dask.csv", env={"DASK_SCHEDULER_ADDRESS": scheduler})
    assert r1.exit_code == r2.exit_code
    assert r1.stderr == r2.stderr
    assert (tmp_path / "serial.csv").read_bytes() == (tmp_path / "dask.csv").read_bytes()
