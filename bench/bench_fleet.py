"""Benchmark a fleet-sized library: a library file against a folder library, 10^3 to 10^6.

Run from the repository root::

    python bench/bench_fleet.py                       # sizes 1,000 10,000 100,000
    python bench/bench_fleet.py --sizes 1000 1000000 --segment 25000

Every entry is the shipped library's ``arm_reach`` (7 joints, 50 kernels), stored
under its own name, so every entry rolls out. A library file is built by
``Library.put_many`` (the library file's writes copy the whole file, so only the
smaller sizes are built). A folder library is built the way a fleet's would end up:
segments of ``--segment`` entries (what merging leaves below its size cap, see
:data:`dmpctl.storage.folder_tx.MAX_MERGE_BYTES`); the first is written by
``put_many``, the others are copies of it whose entries are renamed (HDF5 link
moves), which is what lets this script reach 10^6 entries in minutes.

Measured per size, each from a fresh process where the CLI is meant: ``dmpctl inspect``
(the listing), adding one primitive (``Library.put``, median of 3), ``dmpctl
rollout`` of one primitive (start to end), and bytes on disk per primitive.
Prints Markdown on stdout.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "library" / "primitives.h5"


def fresh(cmd: list[str], repeat: int = 3) -> float:
    """Median wall seconds of a fresh process running ``cmd`` (stdout discarded)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def add_one(lib, record, tag: str, repeat: int = 3) -> float:
    times = []
    for i in range(repeat):
        start = time.perf_counter()
        lib.put(f"added_{tag}_{i}", record)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def renamed_copy(source: Path, target: Path, prefix: str) -> None:
    """A copy of segment ``source`` whose entries ``p...`` are named ``<prefix>...``."""
    from dmpctl.storage import codec

    shutil.copyfile(source, target)
    with codec.open_file(target, "r+", target) as f:
        index = codec.load_index(f, target)
        group = f["primitives"]
        renamed = {}
        for name, entry in index["primitives"].items():
            new = prefix + name[1:]
            group.move(name, new)
            renamed[new] = entry
        codec.write_index(f, {**index, "primitives": renamed})


def build_folder(folder: Path, record, size: int, segment: int) -> None:
    from dmpctl.storage import Library
    from dmpctl.storage.folder import segment_name, write_manifest

    folder.mkdir()
    base = folder / "base.h5"
    Library(base).put_many({f"p{i:07d}": record for i in range(min(size, segment))})
    names = []
    for k in range(-(-size // segment)):
        name = segment_name(k + 1)
        if k == 0:
            os.replace(base, folder / name)
        else:
            renamed_copy(folder / names[0], folder / name, f"s{k:03d}_")
        names.append(name)
    os.unlink(folder / "base.h5.lock")
    write_manifest(folder, names, len(names) + 1)


def measure(path: str, record, tag: str, first: str) -> dict[str, float]:
    from dmpctl.storage import Library

    lib = Library(path)
    env_cmd = [sys.executable, "-m", "dmpctl.cli.main"]
    listing = fresh([*env_cmd, "inspect", "--library", path])
    rollout = fresh([*env_cmd, "rollout", first, "--library", path])
    add = add_one(lib, record, tag)
    size = (
        sum(p.stat().st_size for p in Path(path).iterdir())
        if lib.is_folder
        else os.path.getsize(path)
    )
    return {"inspect": listing, "add": add, "rollout": rollout, "bytes": size}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    parser.add_argument("--file-max", type=int, default=10_000, help="largest library file")
    parser.add_argument("--segment", type=int, default=25_000, help="entries per segment")
    args = parser.parse_args(argv)

    from dmpctl.storage import Library

    record = Library(SHIPPED).get("arm_reach")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_fleet_") as tmp:
        for size in sorted(args.sizes):
            if size <= args.file_max:
                path = Path(tmp) / f"file{size}.h5"
                Library(path).put_many({f"p{i:07d}": record for i in range(size)})
                rows.append(("file", size, measure(str(path), record, "f", "p0000000")))
                path.unlink()
            folder = Path(tmp) / f"folder{size}"
            build_folder(folder, record, size, args.segment)
            rows.append(("folder", size, measure(f"{folder}/", record, "d", "p0000000")))
            shutil.rmtree(folder)
    print(f"Machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the end.\n")
    print(f"Folder libraries in segments of {args.segment:,} entries.\n")
    columns = ["library", "primitives", "`dmpctl inspect`", "add one (`put`)"]
    columns += ["`dmpctl rollout`", "bytes per primitive"]
    print("| " + " | ".join(columns) + " |")
    print("|---|---|---|---|---|---|")
    for kind, size, m in rows:
        print(
            f"| {kind} | {size:,} | {m['inspect']:.2f} s | {m['add'] * 1e3:.0f} ms "
            f"| {m['rollout']:.2f} s | {m['bytes'] / (size + 3):,.0f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
