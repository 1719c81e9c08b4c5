"""Benchmark the HDF5 movement library: listing 10,000 primitives, adding one at growing sizes.

Run from the repository root::

    python bench/bench_library.py            # sizes 100, 1,000, 10,000
    python bench/bench_library.py --sizes 100 1000 --repeat 3

Prints Markdown tables on stdout. Each primitive has 7 dimensions and 50
kernels (:func:`tests/storage_helpers.sample_record`). Wall times are medians.
The targets (issue 4): listing (``dmpctl inspect``) a 10,000-primitive
library in <= 0.5 s wall, from a fresh process.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def wall(fn, repeat: int) -> float:
    """Median wall time of ``fn()`` in seconds."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def run(cmd: list[str], env: dict[str, str] | None = None) -> float:
    """Run ``cmd``; return the CPU seconds (user + system) it used."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def timed_process(cmd: list[str], repeat: int, env: dict[str, str] | None = None):
    """Median wall and median CPU seconds of a fresh process running ``cmd``."""
    walls, cpus = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        cpus.append(run(cmd, env))
        walls.append(time.perf_counter() - start)
    return statistics.median(walls), statistics.median(cpus)


# the sample records live with the tests (test support, not part of the package)
TESTS = Path(__file__).resolve().parents[1] / "tests"
sys.path.insert(0, str(TESTS))


def cli_inspect_available() -> bool:
    """True if a ``dmpctl`` with an ``inspect`` command is installed."""
    if shutil.which("dmpctl") is None:
        return False
    probe = subprocess.run(["dmpctl", "inspect", "--help"], capture_output=True)
    return probe.returncode == 0


def grow(lib, start: int, stop: int) -> None:
    from storage_helpers import sample_record

    lib.put_many({f"p{i:05d}": sample_record(i) for i in range(start, stop)})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 10000])
    parser.add_argument("--repeat", type=int, default=5, help="timings per measurement")
    args = parser.parse_args(argv)
    sizes = sorted(args.sizes)

    from storage_helpers import sample_record

    from dmpctl.storage import Library

    with tempfile.TemporaryDirectory(prefix="bench_library_") as tmp:
        path = Path(tmp) / "primitives.h5"
        lib = Library(path)
        add_rows = []
        build_rows = []
        have = 0
        extra = 0
        for size in sizes:
            start = time.perf_counter()
            grow(lib, have, size)
            build_rows.append((size - have, time.perf_counter() - start))
            have = size
            names = iter(f"added{extra + i:03d}" for i in range(args.repeat))
            extra += args.repeat
            add = wall(lambda names=names: lib.put(next(names), sample_record(7)), args.repeat)
            add_rows.append((size, os.path.getsize(path) / 1e6, add))

        n = len(lib.names())
        listing = wall(lib.summaries, args.repeat)
        get = wall(lambda: lib.get("p00042"), args.repeat)
        bare = timed_process([sys.executable, "-c", "pass"], args.repeat)
        code = (
            "from dmpctl.storage import Library; import sys; "
            "print(len(Library(sys.argv[1]).summaries()))"
        )
        fresh = timed_process([sys.executable, "-c", code, str(path)], args.repeat)
        cli = None
        if cli_inspect_available():
            env = dict(os.environ, DMPCTL_LIBRARY=str(path))
            cli = timed_process(["dmpctl", "inspect"], args.repeat, env=env)

    load = os.getloadavg()[0]
    print(f"## Listing a {n:,}-primitive library (7 dims, 50 kernels each)\n")
    print(f"Machine: {os.cpu_count()} CPUs, load average {load:.1f} while measuring.\n")
    print("| measurement | wall (median) | CPU user+sys (median) |")
    print("|---|---|---|")
    print(f"| `Library.summaries()` in a running process | {listing * 1e3:.1f} ms | |")
    print(
        f"| fresh `python -c` importing dmpctl.storage and listing "
        f"| {fresh[0] * 1e3:.0f} ms | {fresh[1] * 1e3:.0f} ms |"
    )
    print(
        f"| (fresh `python -c pass`, for reference) | {bare[0] * 1e3:.0f} ms "
        f"| {bare[1] * 1e3:.0f} ms |"
    )
    if cli is not None:
        print(
            f"| `dmpctl inspect` (CLI, fresh process) | {cli[0] * 1e3:.0f} ms "
            f"| {cli[1] * 1e3:.0f} ms |"
        )
    else:
        print("| `dmpctl inspect` (CLI) | not available yet | |")
    print(f"| `Library.get()` of one primitive | {get * 1e3:.1f} ms | |")
    print()
    print("## Adding one primitive (`Library.put`, one atomic write)\n")
    print("| primitives in library | file size | put wall (median) | ms per MB | growth |")
    print("|---|---|---|---|---|")
    previous = None
    for size, mb, add in add_rows:
        growth = ""
        if previous is not None:
            growth = f"x{add / previous[1]:.1f} time for x{size / previous[0]:g} primitives"
        print(f"| {size:,} | {mb:.1f} MB | {add * 1e3:.1f} ms | {add * 1e3 / mb:.1f} | {growth} |")
        previous = (size, add)
    print()
    print("## Building (`Library.put_many`, one write per batch)\n")
    print("| primitives added | wall | per primitive |")
    print("|---|---|---|")
    for added, seconds in build_rows:
        print(f"| {added:,} | {seconds:.2f} s | {seconds / added * 1e3:.2f} ms |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
