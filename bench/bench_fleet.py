"""Benchmark a fleet-sized library: a library file against a folder library, 10^3 to 10^6.

Run from the repository root::

    python bench/bench_fleet.py                       # sizes 1,000 10,000 100,000
    python bench/bench_fleet.py --sizes 1000 1000000 --segment 25000

Every entry is the shipped library's ``arm_reach`` (7 joints, 50 kernels), stored
under its own name, so every entry rolls out; its meta differs per entry (fit RMSE,
duration in the index, creation time), as a fleet's would, so the listing's columns
are not one repeated value. A library file is built by ``Library.put_many`` (the
library file's writes copy the whole file, so only the smaller sizes are built). A
folder library is built the way a fleet's would end up: segments of ``--segment``
entries (what merging leaves below its size cap, see
:data:`dmpctl.storage.folder_tx.MAX_MERGE_BYTES`), each with its JSON index and its
listing columns as a merge writes them; the first is written by ``put_many``, the
others are copies of it whose entries are renamed (HDF5 link moves), which is what
lets this script reach 10^6 entries in minutes (the copies repeat the first segment's
25,000 distinct index values).

Measured per size, each from a fresh process where the CLI is meant, as an installed
dmpctl runs (bytecode cached: ``PYTHONDONTWRITEBYTECODE`` unset, the cache in a temp
folder; one warm-up run): ``dmpctl inspect`` (the listing), ``dmpctl rollout`` of an
entry of the oldest segment (start to end; the manifest's name ranges spare it the
other segments), adding one primitive (``Library.put``, median of 3), bytes on disk per
primitive, and, up to ``--old-max`` entries, the listing and the rollout of the folder
as an older dmpctl wrote it (no listing columns, no name ranges: every segment's JSON
index parsed, every segment consulted). Two references put the rollout's time
in its place: the same rollout from the shipped 3-primitive library file, and
``python -c "import numpy, h5py, click"`` (the interpreter's start-up and the imports
no dmpctl command that reads a library avoids). Prints Markdown on stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "library" / "primitives.h5"


def installed_env(cache: str) -> dict[str, str]:
    """The environment of an installed dmpctl: bytecode cached (in ``cache``)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPYCACHEPREFIX": cache}


def fresh(cmd: list[str], env: dict[str, str], repeat: int = 3) -> tuple[float, float]:
    """Median wall and CPU seconds of a fresh process running ``cmd`` (stdout discarded),
    after one warm-up run."""
    walls, cpus = [], []
    for i in range(repeat + 1):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if i:
            walls.append(time.perf_counter() - start)
            cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return statistics.median(walls), statistics.median(cpus)


def add_one(lib, record, tag: str, repeat: int = 3) -> float:
    times = []
    for i in range(repeat):
        start = time.perf_counter()
        lib.put(f"added_{tag}_{i}", record)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def renamed_copy(source: Path, target: Path, prefix: str) -> None:
    """A copy of segment ``source`` whose entries ``p...`` are named ``<prefix>...``."""
    from dmpctl.storage import codec, columns

    shutil.copyfile(source, target)
    with codec.open_file(target, "r+", target) as f:
        index = codec.load_index(f, target)
        group = f["primitives"]
        renamed = {}
        for name, entry in index["primitives"].items():
            new = prefix + name[1:]
            group.move(name, new)
            renamed[new] = entry
        index = {**index, "primitives": renamed}
        codec.write_index(f, index)
        del f[columns.LISTING]
        columns.write_listing(f, index)


def fleet_records(record, count: int) -> dict:
    """``count`` entries of ``record``'s data, each with its own fit RMSE and creation time."""
    from dmpctl.storage import Record

    out = {}
    for i in range(count):
        meta = dict(record.meta)
        meta["fit"] = {**meta.get("fit", {}), "rmse": 1e-5 * (1 + i % 9973) / 7}
        day, hour, minute, second = 1 + i // 86400 % 28, i // 3600 % 24, i // 60 % 60, i % 60
        meta["created"] = f"2026-12-{day:02d}T{hour:02d}:{minute:02d}:{second:02d}Z"
        out[f"p{i:07d}"] = Record(record.kind, record.data, meta)
    return out


def build_folder(folder: Path, record, size: int, segment: int) -> None:
    from dmpctl.storage import Library, codec, columns
    from dmpctl.storage.folder import segment_name, span, write_manifest

    folder.mkdir()
    base = folder / "base.h5"
    Library(base).put_many(fleet_records(record, min(size, segment)))
    with codec.open_file(base, "r+", base) as f:  # what a segment written by a merge holds
        columns.write_listing(f, codec.load_index(f, base))
    names, ranges = [], {}
    for k in range(-(-size // segment)):
        name = segment_name(k + 1)
        if k == 0:
            os.replace(base, folder / name)
        else:
            renamed_copy(folder / names[0], folder / name, f"s{k:03d}_")
        names.append(name)
        with codec.open_file(folder / name, "r", name) as f:  # the range a write records
            ranges[name] = {"primitives": span(f["primitives"]), "tasks": None}
    os.unlink(folder / "base.h5.lock")
    write_manifest(folder, names, len(names) + 1, ranges)


def as_older(folder: Path) -> None:
    """The folder as an older dmpctl wrote it: segments without their listing columns, a
    manifest without name ranges."""
    import h5py

    from dmpctl.storage.folder import MANIFEST, RANGES

    for seg in folder.glob("seg-*.h5"):
        with h5py.File(seg, "r+") as f:
            if "listing" in f:
                del f["listing"]
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest.pop(RANGES, None)
    (folder / MANIFEST).write_text(json.dumps(manifest))


def measure(path: str, record, tag: str, env: dict[str, str], old: bool) -> dict:
    """The row of one library: the fresh-process commands, adding one, bytes."""
    from dmpctl.storage import Library

    lib = Library(path)
    cli = [sys.executable, "-m", "dmpctl.cli.main"]
    out = {"inspect": fresh([*cli, "inspect", "--library", path], env)}
    out["rollout"] = fresh([*cli, "rollout", "p0000000", "--library", path], env)
    out["add"] = add_one(lib, record, tag)
    files = list(Path(path).iterdir()) if lib.is_folder else [Path(path)]
    out["bytes"] = sum(p.stat().st_size for p in files)
    if old:
        as_older(Path(path))
        out["old inspect"] = fresh([*cli, "inspect", "--library", path], env)
        out["old rollout"] = fresh([*cli, "rollout", "p0000000", "--library", path], env)
    return out


def cell(times: tuple[float, float] | None) -> str:
    return "-" if times is None else f"{times[0]:.2f} s ({times[1]:.2f})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    parser.add_argument("--file-max", type=int, default=10_000, help="largest library file")
    parser.add_argument("--segment", type=int, default=25_000, help="entries per segment")
    parser.add_argument(
        "--old-max", type=int, default=100_000, help="largest folder listed without columns"
    )
    args = parser.parse_args(argv)

    from dmpctl.storage import Library

    record = Library(SHIPPED).get("arm_reach")
    rows, built = [], {}
    with tempfile.TemporaryDirectory(prefix="bench_fleet_") as tmp:
        env = installed_env(f"{tmp}/pycache")
        bare = fresh([sys.executable, "-c", "pass"], env)
        floor = fresh([sys.executable, "-c", "import numpy, h5py, click"], env)
        shipped = fresh(
            [sys.executable, "-m", "dmpctl.cli.main", "rollout", "arm_reach", "--library",
             str(SHIPPED)],
            env,
        )  # fmt: skip
        for size in sorted(args.sizes):
            if size <= args.file_max:
                path = Path(tmp) / f"file{size}.h5"
                Library(path).put_many(fleet_records(record, size))
                rows.append(("file", size, measure(str(path), record, "f", env, False)))
                path.unlink()
            folder = Path(tmp) / f"folder{size}"
            start = time.perf_counter()
            build_folder(folder, record, size, args.segment)
            built[size] = time.perf_counter() - start
            old = size <= args.old_max
            rows.append(("folder", size, measure(f"{folder}/", record, "d", env, old)))
            shutil.rmtree(folder)
    print(f"Machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the end.\n")
    print(f"Folder libraries in segments of {args.segment:,} entries; built in ", end="")
    print(", ".join(f"{t:.0f} s ({n:,})" for n, t in built.items()) + ".")
    print("Fresh processes: wall seconds, median of 3 (CPU seconds of the process).\n")
    print(f"Reference: `python -c pass` {cell(bare)}; ", end="")
    print(f"`python -c 'import numpy, h5py, click'` {cell(floor)}; ", end="")
    print(f"`dmpctl rollout arm_reach` from the shipped 3-primitive file {cell(shipped)}.\n")
    columns = ["library", "primitives", "`dmpctl inspect`", "`dmpctl rollout` (oldest segment)"]
    columns += ["add one (`put`)", "bytes per primitive", "older folder: inspect", "rollout"]
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))
    for kind, size, m in rows:
        print(
            f"| {kind} | {size:,} | {cell(m['inspect'])} | {cell(m['rollout'])} "
            f"| {m['add'] * 1e3:.0f} ms | {m['bytes'] / (size + 3):,.0f} "
            f"| {cell(m.get('old inspect'))} | {cell(m.get('old rollout'))} |"
        )
    print("\n" + verdict(rows, floor, bare))
    return 0


TARGETS = {"inspect": 1.0, "rollout": 0.3, "add": 0.2}  # seconds, at 10^5 (issue 20)


def verdict(rows: list, floor: tuple[float, float], bare: tuple[float, float]) -> str:
    """Where the library file stops serving, and the targets at 10^5, from the rows."""
    lines = []
    files = [(size, m["add"]) for kind, size, m in rows if kind == "file"]
    slow = [(size, add) for size, add in files if add > TARGETS["add"]]
    if slow:
        size, add = slow[0]
        fast = [n for n, a in files if n < size]
        where = f"between {fast[-1]:,} and {size:,}" if fast else f"by {size:,}"
        lines.append(
            f"The library file stops serving writes {where} primitives (the sizes measured): "
            f"at {size:,} adding one takes "
            f"{add * 1e3:.0f} ms (target {TARGETS['add'] * 1e3:.0f} ms), because every write "
            "copies the file; beyond it, a folder library (`--library fleet/`; `dmpctl cp --all "
            "--to fleet/` converts), whose writes cost what they add."
        )
    for kind, size, m in rows:
        if kind == "folder" and size == 100_000:
            for key in ("inspect", "rollout", "add"):
                wall = m[key] if key == "add" else m[key][0]
                cpu = "" if key == "add" else f", CPU {m[key][1]:.2f} s"
                ok = "met" if wall <= TARGETS[key] else "missed"
                lines.append(
                    f"At 100,000 primitives `{key}`: {wall:.2f} s wall{cpu} "
                    f"(target {TARGETS[key]} s: {ok})."
                )
    lines.append(
        f"The interpreter's start-up and the imports alone (`import numpy, h5py, click`) take "
        f"{floor[0]:.2f} s wall, {floor[1]:.2f} s CPU in this run (`python -c pass`: "
        f"{bare[0]:.2f} s wall, {bare[1]:.2f} s CPU)."
    )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
