"""Benchmark of CSV exports: a ``rostopic echo -p`` JointState file and the same data plain.

Usage::

    python bench/bench_csv_exports.py [--rows N] [--repeat R]

Writes, into a temporary folder, N rows (100 Hz) of a 7-joint reach twice: as ``rostopic
echo -p /joint_states`` writes it (``%time`` and stamps in ns, seq, frame_id, names,
positions, velocities, efforts: 32 columns) and as a plain ``t,panda_joint1..7`` CSV
written by pandas with its index. Times ``dmpctl.io.read_demos`` on both (median of R
calls), so the cost of recognising the export is the difference; then learns both (50
kernels) and prints their fit RMSE and the RMSE of the rostopic-learned primitive on the
plain demonstration (issue 14: the same primitive, within the kernel error).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import warnings

import numpy as np

JOINTS = [f"panda_joint{k + 1}" for k in range(7)]


def motion(n: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * 0.01
    s = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])
    y = np.column_stack([0.05 * k + 0.1 * (k + 1) * s + 0.02 * np.sin(3 * t + k) for k in range(7)])
    return t, y


def write_rostopic(path: str, t: np.ndarray, y: np.ndarray) -> None:
    ns = 1_700_000_000 * 10**9 + np.round(t * 1e9).astype(np.int64)
    v = np.gradient(y, t, axis=0)
    head = ["%time", "field.header.seq", "field.header.stamp", "field.header.frame_id"]
    head += [f"field.{f}{k}" for f in ("name", "position", "velocity", "effort") for k in range(7)]
    names = ",".join(JOINTS)
    with open(path, "w") as f:
        f.write(",".join(head) + "\n")
        for i in range(t.size):
            pos = ",".join(repr(float(a)) for a in y[i])
            vel = ",".join(repr(float(a)) for a in v[i])
            f.write(f"{ns[i]},{i},{ns[i]},,{names},{pos},{vel},{','.join(['0.0'] * 7)}\n")


def write_plain(path: str, t: np.ndarray, y: np.ndarray) -> None:
    import pandas as pd

    df = pd.DataFrame(y, columns=JOINTS)
    df.insert(0, "t", t)
    df.to_csv(path)  # with pandas' index, which the reader ignores


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--learn-rows", type=int, default=401, help="rows of the learned demo")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")  # the notes, once per call

    from bench_library import wall  # the median wall time (bench/ is on sys.path)

    from dmpctl.io import read_demos
    from dmpctl.learning import LearnOptions, fit, fit_quality, read_file

    print(f"python {platform.python_version()}, {platform.processor() or platform.machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        ros, plain = os.path.join(tmp, "rostopic.csv"), os.path.join(tmp, "plain.csv")
        t, y = motion(args.rows)
        write_rostopic(ros, t, y)
        write_plain(plain, t, y)
        for label, path in (("rostopic echo -p", ros), ("plain (pandas)", plain)):
            (d,) = read_demos(path)
            assert d.names == tuple(JOINTS) and d.n_steps == args.rows
            sec = wall(lambda p=path: read_demos(p), args.repeat)
            mb = os.path.getsize(path) / 1e6
            print(
                f"read_demos {label:17s} {args.rows} rows, {mb:6.2f} MB: {sec:.3f} s "
                f"({args.rows / sec:,.0f} rows/s, median of {args.repeat})"
            )
        t, y = motion(args.learn_rows)
        write_rostopic(ros, t, y)
        write_plain(plain, t, y)
        opts = LearnOptions()
        d_ros, d_plain = read_file(ros, opts), read_file(plain, opts)
        p_ros, p_plain = fit(d_ros, opts), fit(d_plain, opts)
        print(f"learned from {args.learn_rows} rows, 50 kernels, fit RMSE (rad):")
        print(f"  plain CSV on its demo:          {fit_quality(p_plain, d_plain)['rmse']:.3g}")
        print(f"  rostopic CSV on its demo:       {fit_quality(p_ros, d_ros)['rmse']:.3g}")
        print(f"  rostopic-learned on plain demo: {fit_quality(p_ros, d_plain)['rmse']:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
