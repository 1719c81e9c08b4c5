"""Benchmark of generalize's writers: long-format CSV and Parquet rows per second (issue 20).

Usage::

    python bench/bench_outputs.py [--runs N] [--repeat R] | python bench/section.py \\
        outputs "Run outputs (issue 20)" "python bench/bench_outputs.py"

Rolls out ``N`` runs of a 7-D reach (the shipped ``arm_reach``, 401 steps) and of
a 2-D stroke (``s_1``) once, in batches of 64 as ``generalize`` does, then times
only the writers, from the rolled-out batches to the bytes in a file (on the
temporary folder's disk, page cache included), as ``generalize -o`` runs them:

* the long-format CSV, through ``write_runs_csv`` with Arrow (the fast path) and
  with ``repr`` one value at a time (the writer before it, same bytes: checked);
* Parquet, through ``runs_table`` and ``TableWriter`` (one file, snappy), and
  without compression for reference.

Goals: either a sweep of the first joint only (the other joints' columns are
the same in every run: the CSV writer formats them once) or random in every
dimension (nothing shared but ``t``). Each timing is the best of ``R``; the
1-minute load average before and after is printed, since this machine is
shared. Targets: CSV >= 500,000 rows/s, Parquet >= 5,000,000 rows/s.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
CSV_TARGET, PARQUET_TARGET = 500_000, 5_000_000


def batches(name: str, n_runs: int, goals_kind: str):
    """The rolled-out batches (64 runs each) of ``n_runs`` goals of primitive ``name``."""
    from dmpctl.catalog import load_primitive
    from dmpctl.core.primitive import BatchRequest
    from dmpctl.storage import Library

    prim = load_primitive(Library(REPO / "library" / "primitives.h5"), name)
    rng = np.random.default_rng(0)
    goals = np.tile(prim.goal, (n_runs, 1))
    extent = np.maximum(np.abs(prim.goal - prim.x0), 0.05)
    if goals_kind == "sweep":
        goals[:, 0] += np.linspace(-0.5, 0.5, n_runs) * extent[0]
    else:
        goals += rng.uniform(-0.3, 0.3, goals.shape) * extent
    out = [
        prim.rollout_batch(BatchRequest(goals=goals[lo : lo + 64])).traj
        for lo in range(0, n_runs, 64)
    ]
    return prim, out


def write_csv(path: str, trajs, threshold: int) -> None:
    from dmpctl.io import trajcsv
    from dmpctl.io.atomic import atomic_output

    old, trajcsv.ARROW_MIN_VALUES = trajcsv.ARROW_MIN_VALUES, threshold
    try:
        with atomic_output(path) as fh:
            run = 0
            for tr in trajs:
                trajcsv.write_runs_csv(fh, tr, run)
                run += tr.x.shape[0]
    finally:
        trajcsv.ARROW_MIN_VALUES = old


def write_parquet(path: str, prim, trajs, compression: str) -> None:
    from dmpctl.io import parquet
    from dmpctl.io.trajcsv import trajectory_header

    spec = parquet.TableSpec.of(
        "runs", ["run", *trajectory_header(prim.names)], parquet.primitive_metadata("p", prim)
    )
    old, parquet.COMPRESSION = parquet.COMPRESSION, compression
    try:
        with parquet.open_table(path, spec) as w:
            run = 0
            for tr in trajs:
                w.write(parquet.runs_table(spec, tr, run))
                run += tr.x.shape[0]
            w.close()
    finally:
        parquet.COMPRESSION = old


def best(repeat: int, fn, *args) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=512, help="runs per measurement")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    import pyarrow as pa
    import pyarrow.compute  # noqa: F401  (started once, as in a job)

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("arm_reach", "s_1"):
            for goals_kind in ("sweep", "random"):
                prim, trajs = batches(name, args.runs, goals_kind)
                n = sum(tr.x.shape[0] * tr.x.shape[1] for tr in trajs)
                label = f"{name} ({prim.n_dims}-D, {1 + 3 * prim.n_dims} columns), {goals_kind}"
                fast, slow = os.path.join(tmp, "fast.csv"), os.path.join(tmp, "slow.csv")
                write_csv(fast, trajs, 0)
                write_csv(slow, trajs, 2**62)
                same = Path(fast).read_bytes() == Path(slow).read_bytes()
                t_fast = best(args.repeat, write_csv, fast, trajs, 0)
                t_slow = best(args.repeat, write_csv, slow, trajs, 2**62)
                pq_path = os.path.join(tmp, "r.parquet")
                t_pq = best(args.repeat, write_parquet, pq_path, prim, trajs, "snappy")
                size = os.path.getsize(pq_path)
                t_raw = best(args.repeat, write_parquet, pq_path, prim, trajs, "none")
                rows.append((label, n, t_fast, t_slow, same, t_pq, size, t_raw))
    load1 = os.getloadavg()[0]
    print(
        f"python {platform.python_version()}, pyarrow {pa.__version__}, {os.cpu_count()} CPUs, "
        f"load average {load0:.2f} before, {load1:.2f} after; {args.runs} runs x 401 steps "
        f"per case, best of {args.repeat}; writers only (rollouts done before)."
    )
    print()
    print(
        "| goals | rows | CSV, Arrow | CSV, repr (before) | same bytes | Parquet, snappy "
        "| Parquet, uncompressed |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for label, n, t_fast, t_slow, same, t_pq, size, t_raw in rows:
        print(
            f"| {label} | {n:,} | {n / t_fast:,.0f} rows/s | {n / t_slow:,.0f} rows/s | "
            f"{'yes' if same else '**no**'} | {n / t_pq:,.0f} rows/s ({size / n:.0f} B/row) | "
            f"{n / t_raw:,.0f} rows/s |"
        )
    print()
    for what, target, col in (("CSV", CSV_TARGET, 2), ("Parquet", PARQUET_TARGET, 5)):
        met = [r[0] for r in rows if r[1] / r[col] >= target]
        print(f"- {what} target >= {target:,} rows/s met for: {', '.join(met) or 'none'}.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
