"""Benchmark of ROS bag reading: a Panda recording of ``--seconds`` s, both storages.

Usage::

    python bench/bench_bags.py [--seconds S] [--repeat R]

Writes, with ``sample_data/make_bag.py`` (rosbags' Writer), a bag folder of the arm at
100 Hz and the gripper at 30 Hz on one ``/joint_states`` and the TF tree (7 moving arm
links at 100 Hz, 2 fingers at 30 Hz, 3 static links) per storage (mcap, sqlite3), then
times the median of ``R`` calls of: ``read_demos`` of the arm's joint set (the default),
of two joints of both publishers merged by name, of the hand's pose in ``panda_link0``
(a 9-link chain composed by pytransform3d) and ``inspect_file``.
"""

from __future__ import annotations

import argparse
import importlib.util
import platform
import statistics
import tempfile
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _make_bag():
    spec = importlib.util.spec_from_file_location("make_bag", ROOT / "sample_data" / "make_bag.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def median_time(repeat: int, fn, *args, **kw) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args, **kw)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    from dmpctl.io import inspect_file, read_demos

    print(f"python {platform.python_version()}, {platform.processor() or platform.machine()}")
    cases = {
        "arm joint set (default)": {},
        "2 joints of 2 publishers, merged": {"joints": ["panda_joint1", "panda_finger_joint1"]},
        "panda_hand in panda_link0 (TF)": {"frame": "panda_hand", "base": "panda_link0"},
    }
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the default joint set's note about the gripper
        for storage in ("mcap", "sqlite3"):
            bag = Path(tmp) / f"bag_{storage}"
            t0 = time.perf_counter()
            _make_bag().write(bag, duration=args.seconds, storage=storage)
            size = sum(p.stat().st_size for p in bag.iterdir())
            n = inspect_file(bag)["messages"]
            print(
                f"\n{storage}: {args.seconds:g} s, {n} messages, {size / 1e6:.1f} MB, written in "
                f"{time.perf_counter() - t0:.1f} s"
            )
            for label, options in cases.items():
                (demo,) = read_demos(bag, **options)
                t = median_time(args.repeat, read_demos, bag, **options)
                print(f"  read_demos, {label}: {t:.3f} s ({demo.n_steps} samples)")
            t = median_time(args.repeat, inspect_file, bag)
            print(f"  inspect_file: {t:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
