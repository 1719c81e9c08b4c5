"""Benchmark of demonstration ingestion: a 100,000-message 7-joint JointState MCAP to a Demo.

Usage::

    python bench/bench_io.py [--messages N] [--repeat R]

Writes the recording (ROS 2 CDR ``sensor_msgs/msg/JointState``, 100 Hz, zstd chunks, as
``ros2 bag record`` writes it) into a temporary folder, then times
``dmpctl.io.read_demos`` on it: the first call in this process (including the import of
mcap) and the median of ``R`` further calls. For reference it also times the stock route,
mcap's ``NonSeekingReader`` with mcap-ros2's per-message decoder, and ``inspect_file``.
Target (issue 3): <= 2 s for 100,000 messages.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time

import numpy as np

TARGET_S = 2.0


def make_recording(path: str, n: int) -> None:
    from dmpctl.io.writers import write_joint_state_mcap

    t = np.arange(n) * 0.01
    phase = np.arange(7) * 0.4
    pos = 0.5 * np.sin(0.3 * t[:, None] + phase)
    vel = 0.15 * np.cos(0.3 * t[:, None] + phase)
    names = [f"panda_joint{i}" for i in range(1, 8)]
    write_joint_state_mcap(path, t, pos, vel, names, "/joint_states", t0_ns=1_700_000_000 * 10**9)


def stock_read(path: str) -> int:
    """mcap + mcap-ros2 as documented: decode every message to an object, then index names."""
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory

    rows = []
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _, _, _, m in reader.iter_decoded_messages(log_time_order=False):
            order = {n: i for i, n in enumerate(m.name)}
            rows.append([m.position[order[f"panda_joint{j}"]] for j in range(1, 8)])
    return len(np.array(rows))


def timed(fn, *args) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-stock", action="store_true", help="skip the mcap-ros2 reference")
    args = ap.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "joint_states.mcap")
        t_write, _ = timed(make_recording, path, args.messages)
        size = os.path.getsize(path)
        print(f"python {platform.python_version()}, {platform.processor() or platform.machine()}")
        print(
            f"recording: {args.messages} messages, 7 joints, {size / 1e6:.2f} MB, written in "
            f"{t_write:.2f} s"
        )

        from dmpctl.io import inspect_file, read_demos

        t_first, demos = timed(read_demos, path)
        (demo,) = demos
        assert demo.n_steps == args.messages and demo.n_dims == 7
        times = [timed(read_demos, path)[0] for _ in range(args.repeat)]
        t_med = statistics.median(times)
        rate = args.messages / t_med
        print(f"read_demos, first call (imports mcap): {t_first:.3f} s")
        print(
            f"read_demos, median of {args.repeat}:          {t_med:.3f} s  ({rate:,.0f} messages/s)"
        )
        t_inspect = statistics.median(timed(inspect_file, path)[0] for _ in range(3))
        print(f"inspect_file (summary + message indexes): {t_inspect * 1e3:.1f} ms")
        if not args.no_stock:
            t_stock, n = timed(stock_read, path)
            print(
                f"stock mcap-ros2 decoding, for reference:  {t_stock:.3f} s  "
                f"({n / t_stock:,.0f} messages/s)"
            )
        ok = t_med <= TARGET_S * args.messages / 100_000
        print(f"target <= {TARGET_S} s per 100,000 messages: {'pass' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
