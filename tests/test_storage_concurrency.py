"""Many writers at once, and writers killed at random moments (issue 4, "Reliability")."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from storage_helpers import sample_record

from dmpctl.storage import Library

TESTS = Path(__file__).parent

# A learner: puts primitives one by one and prints each name once its put returned.
WRITER = """
import sys
from dmpctl.storage import Library
from storage_helpers import sample_record
path, prefix, count, seed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
lib = Library(path)
import dmpctl.storage.codec  # load h5py and numpy before "ready": kills then hit writes
sample_record(0)
print("ready", flush=True)
i = 0
while count < 0 or i < count:
    lib.put(f"{prefix}_{i}", sample_record(seed + i))
    print(f"{prefix}_{i}", flush=True)
    i += 1
"""

# A reader listing the library in a loop until told to stop; prints its read count.
READER = """
import os, sys
from dmpctl.errors import LibraryError
from dmpctl.storage import Library
path, stop = sys.argv[1], sys.argv[2]
lib, reads, last = Library(path), 0, 0
while True:
    done = os.path.exists(stop)  # touched once every writer has exited: one more read
    if not os.path.exists(path):
        continue
    rows = lib.summaries()
    assert len(rows) >= last, (len(rows), last)  # never an older or partial library
    if rows:
        lib.get(rows[-1]["name"])
    last, reads = len(rows), reads + 1
    if done:
        break
print(reads, last, flush=True)
"""


def spawn(script: str, *args: object) -> subprocess.Popen:
    # The scripts import storage_helpers from this folder.
    pythonpath = os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH")]))
    return subprocess.Popen(
        [sys.executable, "-c", script, *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": pythonpath},
    )


@pytest.fixture(params=["file", "folder"])
def where(request, tmp_path: Path) -> tuple[str, Path]:
    """A library path (a file, or a folder library: a name ending in "/") and the folder
    its writers' temp files go to."""
    if request.param == "file":
        return str(tmp_path / "lib.h5"), tmp_path
    return f"{tmp_path / 'fleet'}/", tmp_path / "fleet"


def debris(folder: Path) -> list[str]:
    """Temp files, and segments of a folder library that its manifest does not list."""
    manifest = folder / "manifest.json"
    live = set(json.loads(manifest.read_text())["segments"]) if manifest.exists() else set()
    names = os.listdir(folder)
    return [p for p in names if ".tmp-" in p or (p.startswith("seg-") and p not in live)]


def test_eight_writers_at_once(tmp_path: Path, where) -> None:
    path, temps = where
    stop = tmp_path / "stop"
    reader = spawn(READER, path, stop)
    writers = [spawn(WRITER, path, f"w{p}", 25, 1000 * p) for p in range(8)]
    for p, proc in enumerate(writers):
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        assert out.split() == ["ready"] + [f"w{p}_{i}" for i in range(25)]
    stop.touch()
    out, err = reader.communicate(timeout=60)
    assert reader.returncode == 0, err
    reads, last = map(int, out.split())
    assert reads > 0 and last == 200
    lib = Library(path)
    expected = {f"w{p}_{i}": 1000 * p + i for p in range(8) for i in range(25)}
    assert lib.names() == sorted(expected)
    for name, seed in expected.items():
        assert lib.get(name) == sample_record(seed)
    assert debris(temps) == []


def test_writer_killed_at_random_moments(tmp_path: Path, where) -> None:
    path, temps = where
    lib = Library(path)
    lib.put_many({f"base_{i}": sample_record(i) for i in range(200)})
    present = {f"base_{i}": i for i in range(200)}
    rng = random.Random(20260501)
    stale_seen = 0
    for trial in range(24):
        seed = 100_000 * (trial + 1)
        proc = spawn(WRITER, path, f"k{trial}", -1, seed)
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(rng.uniform(0.0, 0.25))
        proc.send_signal(signal.SIGKILL)
        out, _ = proc.communicate(timeout=30)
        assert proc.returncode == -signal.SIGKILL
        committed = out.split()
        # Lines are complete names: a kill mid-print leaves at most a partial last line.
        if committed and committed[-1] != f"k{trial}_{len(committed) - 1}":
            committed.pop()
        assert committed == [f"k{trial}_{i}" for i in range(len(committed))]
        stale_seen += bool(debris(temps))

        names = set(Library(path).names())  # the library always opens
        for i, name in enumerate(committed):
            present[name] = seed + i
        assert set(present) <= names, "a committed primitive was lost"
        # At most one more: a put that committed just before the kill, unreported.
        extra = names - set(present)
        assert extra <= {f"k{trial}_{len(committed)}"}, extra
        for name in extra:
            present[name] = seed + len(committed)
        for name in rng.sample(sorted(present), 10) + committed[-2:]:
            assert Library(path).get(name) == sample_record(present[name])
    assert stale_seen >= 1  # some kills did land in the middle of a write
    lib.put("after", sample_record(1))  # the next write cleans up after the dead ones
    assert debris(temps) == []
    assert set(lib.names()) == set(present) | {"after"}


# -- the same through the dmpctl command ------------------------------------------------

SHIPPED = TESTS.parent / "library" / "primitives.h5"
DEMOS = sorted((TESTS.parent / "sample_data" / "strokes").glob("s_*.csv"))


def dmpctl(*args: object) -> subprocess.Popen:
    """Start ``dmpctl ARGS`` (the installed command, else ``python -m dmpctl.cli.main``)."""
    command = shutil.which("dmpctl")
    argv = [command] if command else [sys.executable, "-m", "dmpctl.cli.main"]
    return subprocess.Popen(
        [*argv, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def learn(path: Path, name: str, demo: Path) -> subprocess.Popen:
    return dmpctl("learn", "--library", path, demo, "--name", name, "--kernels", "20")


def test_concurrent_learn_commands_keep_every_acknowledged_primitive(tmp_path: Path) -> None:
    path = tmp_path / "lib.h5"
    shutil.copyfile(SHIPPED, path)
    shipped = {n: Library(SHIPPED).get(n) for n in Library(SHIPPED).names()}
    acknowledged = []
    for round_ in range(3):
        procs = {f"c{round_}_{p}": learn(path, f"c{round_}_{p}", DEMOS[p % 3]) for p in range(8)}
        for name, proc in procs.items():
            _, err = proc.communicate(timeout=120)
            assert proc.returncode == 0, err
            assert err.startswith(f"stored {name}: discrete"), err
            acknowledged.append(name)
    lib = Library(path)
    assert set(lib.names()) == set(shipped) | set(acknowledged)
    for name, record in shipped.items():
        assert lib.get(name) == record
    assert [p for p in os.listdir(tmp_path) if ".tmp-" in p] == []


def test_learn_command_killed_mid_write_loses_nothing(tmp_path: Path) -> None:
    path = tmp_path / "lib.h5"
    shutil.copyfile(SHIPPED, path)
    kept = {n: Library(path).get(n) for n in Library(path).names()}
    rng = random.Random(20261218)
    outcomes = {"killed": 0, "finished": 0, "mid-write": 0}
    start = time.monotonic()
    warm = learn(path, "warm", DEMOS[0])
    assert warm.wait(timeout=60) == 0
    took = time.monotonic() - start
    kept["warm"] = Library(path).get("warm")
    for trial in range(12):
        name = f"k{trial}"
        proc = learn(path, name, DEMOS[trial % 3])
        # the write comes last; the first run was slower (cold caches), so kill from early on
        time.sleep(took * rng.uniform(0.05, 1.05))
        proc.send_signal(signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
        outcomes["mid-write"] += any(".tmp-" in p for p in os.listdir(tmp_path))
        lib = Library(path, lock_timeout=5)
        names = set(lib.names())  # the library always opens
        assert set(kept) <= names, "an acknowledged primitive was lost"
        assert names - set(kept) <= {name}
        if proc.returncode == 0:  # it finished before the kill: acknowledged, so kept
            assert err.startswith(f"stored {name}:"), err
            assert name in names
        outcomes["finished" if proc.returncode == 0 else "killed"] += 1
        if name in names:
            kept[name] = lib.get(name)
        for old, record in rng.sample(sorted(kept.items()), 5):
            assert lib.get(old) == record  # bit for bit
    assert outcomes["killed"] >= 3, outcomes
    # The lock died with its holder, and the next write removes the dead writers' temp files.
    done = learn(path, "after", DEMOS[0])
    _, err = done.communicate(timeout=60)
    assert done.returncode == 0, err
    assert [p for p in os.listdir(tmp_path) if ".tmp-" in p] == []
    assert set(Library(path).names()) == set(kept) | {"after"}
