"""Benchmark of generalize's writers: long-format CSV and Parquet rows per second (issue 20).

Usage::

    python bench/bench_outputs.py [--runs N] [--repeat R] | python bench/section.py \\
        outputs "Run outputs (issue 20)" "python bench/bench_outputs.py"

Rolls out ``N`` runs of a 7-D reach (the shipped ``arm_reach``, 401 steps) and of
a 2-D stroke (``s_1``) once, in batches of 64 as ``generalize`` does, then times
only the writers, from the rolled-out batches to the bytes in a file (on the
temporary folder's disk, fsync'ed as every dmpctl output is), as ``generalize -o``
runs them:

* the long-format CSV through ``write_runs_csv``: compiled (``dmpctl.io.shortest``,
  today's), Arrow's cast with ``repr``'s fix-ups column by column (the writer of the
  last session, ``dmpctl.io.reprfmt``), and ``repr`` one value at a time (the
  writer before both); the three files' bytes compared;
* Parquet through ``runs_table`` and ``TableWriter``: each column compressed if
  snappy shrinks a sample of it (today's), every column snappy (the last
  session's), nothing compressed.

Goals: either a sweep of the first joint only (the other joints' columns are
the same in every run) or random in every dimension (nothing shared but ``t``).
Each timing is the best of ``R``, as CPU time of this process (user + system:
what the writer costs, whatever else runs on this shared machine) and as wall
time (which adds waiting for the disk and for the CPU); the 1-minute load
average before and after is printed. Targets: CSV >= 500,000 rows/s, Parquet
>= 5,000,000 rows/s (the 7-D cases: 22 columns).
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


def write_csv(path: str, trajs, how: str) -> None:
    """The long CSV of ``trajs``: ``compiled``, ``arrow`` or ``repr`` (all the same bytes)."""
    from dmpctl.io import trajcsv
    from dmpctl.io.atomic import atomic_output

    with atomic_output(path) as fh:
        run = 0
        for tr in trajs:
            if how == "arrow":
                fh.write(arrow_block(tr, run))
            else:
                trajcsv.write_runs_csv(fh, tr, run, how == "compiled")
            run += tr.x.shape[0]


def arrow_block(tr, first_run: int) -> str:
    """The last session's writer: each column through Arrow's cast and repr's fix-ups."""
    import pyarrow as pa
    import pyarrow.compute as pc

    from dmpctl.io.reprfmt import csv_block, repr_strings

    R, n, d = tr.x.shape
    columns = [pa.concat_arrays([repr_strings(tr.t)] * R)]  # t formatted once
    for j in range(d):
        columns += [repr_strings(v[:, :, j].reshape(-1)) for v in (tr.x, tr.v, tr.a)]
    runs = pc.cast(pa.array(np.repeat(np.arange(first_run, first_run + R), n)), pa.string())
    return csv_block(columns, runs)


def runs_spec(prim):
    """The long table's columns and metadata: made once per job by ``generalize`` (the
    tasks receive it), so not timed with the writer."""
    from dmpctl.io import parquet
    from dmpctl.io.trajcsv import trajectory_header

    header = ["run", *trajectory_header(prim.names)]
    return parquet.TableSpec.of("runs", header, parquet.primitive_metadata("p", prim))


def write_parquet(path: str, spec, trajs, compressed_below: float) -> None:
    """The Parquet file of ``trajs``, a column compressed if a sample shrinks below the fraction."""
    from dmpctl.io import parquet

    old, parquet.COMPRESSED_BELOW = parquet.COMPRESSED_BELOW, compressed_below
    try:
        with parquet.open_table(path, spec) as w:
            run = 0
            for tr in trajs:
                w.write(parquet.runs_table(spec, tr, run))
                run += tr.x.shape[0]
            w.close()
    finally:
        parquet.COMPRESSED_BELOW = old


def best(repeat: int, fn, *args) -> tuple[float, float]:
    """The least CPU time (user + system) and the least wall time of ``repeat`` calls."""
    cpu, wall = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        fn(*args)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - t0)
    return min(cpu), min(wall)


CSV_WAYS = ("compiled", "arrow", "repr")
#: Parquet: today's choice, every column snappy (always below 2), nothing compressed.
PARQUET_WAYS = (("sampled", None), ("snappy", 2.0), ("none", 0.0))


def measure(name: str, goals_kind: str, runs: int, repeat: int, tmp: str) -> dict:
    """One case's rows, rows/s (CPU, wall) of each writer, same bytes, bytes per row."""
    from dmpctl.io import parquet

    prim, trajs = batches(name, runs, goals_kind)
    n = sum(tr.x.shape[0] * tr.x.shape[1] for tr in trajs)
    out = {"label": f"{name} ({prim.n_dims}-D, {1 + 3 * prim.n_dims} columns), {goals_kind}"}
    out["rows"] = n
    files = []
    for how in CSV_WAYS:
        path = os.path.join(tmp, f"{how}.csv")
        write_csv(path, trajs, how)
        files.append(Path(path).read_bytes())
        cpu, wall = best(repeat, write_csv, path, trajs, how)
        out[how] = (n / cpu, n / wall)
    out["same"] = all(f == files[-1] for f in files)
    pq_path = os.path.join(tmp, "r.parquet")
    spec = runs_spec(prim)
    for how, below in PARQUET_WAYS:
        below = parquet.COMPRESSED_BELOW if below is None else below
        cpu, wall = best(repeat, write_parquet, pq_path, spec, trajs, below)
        out[how] = (n / cpu, n / wall, os.path.getsize(pq_path) / n)
    return out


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
                rows.append(measure(name, goals_kind, args.runs, args.repeat, tmp))
    load1 = os.getloadavg()[0]
    print(
        f"python {platform.python_version()}, pyarrow {pa.__version__}, {os.cpu_count()} CPUs, "
        f"load average {load0:.2f} before, {load1:.2f} after; {args.runs} runs x 401 steps "
        f"per case, best of {args.repeat}; writers only (rollouts done before). Rows per "
        "second of CPU time (user + system of this process), then of wall time."
    )
    print()
    print("Long-format CSV:")
    print()
    print("| goals | rows | compiled (today) | Arrow (last session) | repr (before) | same bytes |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        cells = " | ".join(f"{r[h][0]:,.0f} / {r[h][1]:,.0f}" for h in CSV_WAYS)
        print(f"| {r['label']} | {r['rows']:,} | {cells} | {'yes' if r['same'] else '**no**'} |")
    print()
    print("Parquet (rows/s CPU / wall, bytes per row):")
    print()
    print("| goals | rows | sampled codecs (today) | snappy (last session) | uncompressed |")
    print("| --- | --- | --- | --- | --- |")
    for r in rows:
        ways = [h for h, _ in PARQUET_WAYS]
        cells = " | ".join(f"{r[h][0]:,.0f} / {r[h][1]:,.0f} ({r[h][2]:.0f} B)" for h in ways)
        print(f"| {r['label']} | {r['rows']:,} | {cells} |")
    print()
    for what, target, key in (
        ("CSV", CSV_TARGET, "compiled"),
        ("Parquet", PARQUET_TARGET, "sampled"),
    ):
        for k, clock in ((0, "CPU"), (1, "wall")):
            met = [r["label"] for r in rows if r[key][k] >= target]
            met = ", ".join(met) or "none"
            print(f"- {what} target >= {target:,} rows/s ({clock} time) met for: {met}.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
