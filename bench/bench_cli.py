"""Command-line benchmarks (issues 4 and 5): start-up, generalize, and the peers' loop.

Run from the benchmark environment (it has the peers)::

    bash bench/setup_env.sh && .bench-venv/bin/python bench/bench_cli.py

Measures, with the installed ``dmpctl`` command as a user runs it (wall time,
start-up included, median of several runs):

* ``dmpctl --help``;
* ``dmpctl generalize`` over 10,000 goals of a 7-D, 1000-step primitive, summary only;
* the same with full long-format CSV output (rows per second);
* movement_primitives' loop over the same goals (a timed subset, extrapolated);

and writes the ``cli`` section of bench/results.md.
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

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
BEGIN, END = "<!-- cli:begin -->", "<!-- cli:end -->"


def dmpctl_exe() -> str:
    exe = Path(sys.executable).with_name("dmpctl")
    return str(exe) if exe.exists() else (shutil.which("dmpctl") or "dmpctl")


def wall(cmd: list[str], runs: int, cwd: Path) -> tuple[float, list[float]]:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
        times.append(time.perf_counter() - t0)
        if p.returncode not in (0, 3):
            raise RuntimeError(f"{' '.join(cmd)} failed: {p.stderr}")
    return statistics.median(times), times


def make_demo(path: Path) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 2.0, 1000)
    u = t / 2
    mj = 10 * u**3 - 15 * u**4 + 6 * u**5
    y = np.stack(
        [
            a * mj + b * np.sin(k * np.pi * u) * np.sin(np.pi * u)
            for a, b, k in zip(
                rng.uniform(0.3, 1, 7),
                rng.uniform(0.05, 0.2, 7),
                rng.integers(1, 4, 7),
                strict=True,
            )
        ],
        axis=1,
    )
    with open(path, "w") as f:
        f.write("t," + ",".join(f"j{i}" for i in range(1, 8)) + "\n")
        for ti, row in zip(t.tolist(), y.tolist(), strict=True):
            f.write(",".join(map(repr, [ti, *row])) + "\n")
    return t, y


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--goals", type=int, default=10_000)
    ap.add_argument("--csv-goals", type=int, default=1000)
    ap.add_argument("--peer-subset", type=int, default=20)
    ap.add_argument("--out", type=Path, default=HERE / "results.md")
    args = ap.parse_args(argv)
    exe = dmpctl_exe()
    lines = [BEGIN, "## Command line (issues 4 and 5)", ""]
    cmdline = "bash bench/setup_env.sh && .bench-venv/bin/python bench/bench_cli.py"
    lines += [
        f"Produced by `{cmdline}` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
        f"; wall times of the installed `dmpctl`, start-up included, median of "
        f"{args.runs} runs; load average at start {os.getloadavg()[0]:.2f}.",
        "",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t, y = make_demo(tmp / "d7.csv")
        lib = tmp / "lib.h5"
        subprocess.run(
            [exe, "learn", "--library", str(lib), str(tmp / "d7.csv"), "--name", "d7"],
            check=True,
            capture_output=True,
        )
        rng = np.random.default_rng(0)
        goals = y[-1] + rng.normal(0, 0.2, (args.goals, 7))
        with open(tmp / "goals.csv", "w") as f:
            f.write(",".join(f"j{i}" for i in range(1, 8)) + "\n")
            f.writelines(",".join(map(repr, g)) + "\n" for g in goals.tolist())
        with open(tmp / "goals_small.csv", "w") as f:
            f.write(",".join(f"j{i}" for i in range(1, 8)) + "\n")
            f.writelines(",".join(map(repr, g)) + "\n" for g in goals[: args.csv_goals].tolist())
        rows = []
        help_t, _ = wall([exe, "--help"], args.runs, tmp)
        rows.append(("`dmpctl --help`", "<= 0.3 s", f"{help_t:.3f} s", help_t <= 0.3))
        gen = [
            exe,
            "generalize",
            "--library",
            str(lib),
            "d7",
            "--goals",
            str(tmp / "goals.csv"),
            "--summary",
            str(tmp / "summary.csv"),
        ]
        gen_t, _ = wall(gen, args.runs, tmp)
        rows.append(
            (
                f"`dmpctl generalize`, {args.goals:,} goals, 7-D, 1000 steps, summary only",
                "<= 2 s",
                f"{gen_t:.2f} s",
                gen_t <= 2.0,
            )
        )
        csv_cmd = [
            exe,
            "generalize",
            "--library",
            str(lib),
            "d7",
            "--goals",
            str(tmp / "goals_small.csv"),
            "-o",
            str(tmp / "runs.csv"),
        ]
        csv_t, _ = wall(csv_cmd, max(1, args.runs // 2), tmp)
        n_rows = args.csv_goals * 1000
        size = (tmp / "runs.csv").stat().st_size
        rows.append(
            (
                f"long-format CSV, {args.csv_goals:,} goals x 1000 steps ({size / 1e6:.0f} MB)",
                "report",
                f"{n_rows / csv_t:,.0f} rows/s ({csv_t:.1f} s)",
                None,
            )
        )
        peer = ""
        try:
            from peers import MovementPrimitivesAdapter

            mp = MovementPrimitivesAdapter()
            mp.learn(t, y, 50)
            k = args.peer_subset
            t0 = time.perf_counter()
            mp.rollout_many(goals[:k])
            per = (time.perf_counter() - t0) / k
            peer = (
                f"{per * args.goals:.0f} s (extrapolated from {k} rollouts, "
                f"{per * 1e3:.1f} ms each)"
            )
        except ImportError:
            peer = "not measured (movement_primitives not installed here)"
        rows.append(
            (f"movement_primitives, loop over the same {args.goals:,} rollouts", "-", peer, None)
        )
    lines += ["| measurement | target | measured | result |", "| --- | --- | --- | --- |"]
    for name, target, value, ok in rows:
        verdict = "-" if ok is None else ("pass" if ok else "**FAIL**")
        lines.append(f"| {name} | {target} | {value} | {verdict} |")
    lines += ["", END]
    section = "\n".join(lines) + "\n"
    print(section)
    text = args.out.read_text() if args.out.exists() else "# Benchmark results\n\n"
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + section.rstrip("\n") + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + section
    args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
