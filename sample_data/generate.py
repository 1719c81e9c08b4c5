"""Generate the sample demonstrations of ``sample_data/`` (deterministic, seeded).

Usage::

    python sample_data/generate.py            # rewrites the files next to this script
    python sample_data/generate.py --out DIR  # or into DIR

Every random draw comes from ``np.random.default_rng([SEED, k])`` with one ``k`` per file,
so the output is byte-identical on every run (with the same mcap / protobuf versions, whose
names are written into the MCAP headers). Values are rounded to 6 decimals before they are
written, so the CSV and MCAP versions of a demonstration hold exactly the same numbers.
See README.md for what each file is.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from scipy.interpolate import CubicSpline

from dmpctl.io.writers import (
    JOINT_STATE_MSGDEF,
    atomic_output,
    write_pose_in_frame_mcap,
    write_pose_mcap,
)

SEED = 20240611
RATE = 100  # Hz, every uniformly sampled file
T0_NS = 1_700_000_000_000_000_000  # header stamps start here: 2023-11-14 22:13:20 UTC
PANDA = tuple(f"panda_joint{i}" for i in range(1, 8))
Q_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def rng_for(k: int) -> np.random.Generator:
    return np.random.default_rng([SEED, k])


def quant(a) -> np.ndarray:
    """Round to the 6-decimal values the CSV files hold (exactly what a reader parses)."""
    a = np.asarray(a, dtype=float)
    return np.array([float(f"{v:.6f}") for v in a.ravel()]).reshape(a.shape) + 0.0


def minjerk(s) -> np.ndarray:
    """Minimum-jerk time law on [0, 1]: zero velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def phases(start, steps, rate: int = RATE) -> tuple[np.ndarray, np.ndarray]:
    """Rests and minimum-jerk moves, sampled at ``rate``.

    ``steps`` is a list of ``(duration_s, target)``; ``target`` None is a rest (hold).
    Returns ``t`` (n,) from 0 and ``y`` (n, d), ending on the last target.
    """
    q = np.asarray(start, dtype=float)
    ys = []
    for duration, target in steps:
        n = round(duration * rate)
        s = np.arange(n) / n
        b = q if target is None else np.asarray(target, dtype=float)
        ys.append(q + (b - q) * minjerk(s)[:, None])
        q = b
    y = np.vstack([*ys, q[None, :]])
    return np.arange(y.shape[0]) / rate, y


def write_csv(path: str, header: list[str], columns: list[np.ndarray], comment: str) -> None:
    """Comment lines, a header row, then rows: integer columns as integers, floats with 6
    decimals."""
    cols = [
        [str(int(v)) for v in c] if np.asarray(c).dtype.kind in "iu" else [f"{v:.6f}" for v in c]
        for c in columns
    ]
    with atomic_output(path, "w") as f:
        for line in comment.strip().splitlines():
            f.write(f"# {line}\n")
        f.write(",".join(header) + "\n")
        for row in zip(*cols, strict=True):
            f.write(",".join(row) + "\n")


def write_joint_mcap(path, stamps_ns, log_ns, q, names, extra=None, shuffle=None) -> None:
    """ROS 2 JointState on /joint_states; ``shuffle[i]`` reorders message i's joints.

    ``extra`` is an optional (topic, [(log_ns, value)]) std_msgs/msg/Float64 channel, a type
    dmpctl cannot read (it has to be ignored when picking the topic).
    """
    from mcap_ros2.writer import Writer

    v = np.gradient(q, stamps_ns / 1e9, axis=0)
    v = quant(v)
    pending = [(int(log_ns[i]), 0, i) for i in range(q.shape[0])]
    if extra is not None:
        pending += [(int(lt), 1, k) for k, (lt, _) in enumerate(extra[1])]
    pending.sort()
    with atomic_output(path, "wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)
        fl = w.register_msgdef("std_msgs/msg/Float64", "float64 data\n") if extra else None
        for lt, which, i in pending:
            if which == 1:
                w.write_message(extra[0], fl, {"data": extra[1][i][1]}, lt, lt, i)
                continue
            order = shuffle[i] if shuffle is not None else np.arange(len(names))
            st = int(stamps_ns[i])
            msg = {
                "header": {
                    "stamp": {"sec": st // 10**9, "nanosec": st % 10**9},
                    "frame_id": "",
                },
                "name": [names[k] for k in order],
                "position": q[i, order].tolist(),
                "velocity": v[i, order].tolist(),
                "effort": [],
            }
            w.write_message("/joint_states", js, msg, log_time=lt, publish_time=st, sequence=i)
        w.finish()


# --- the demonstrations -----------------------------------------------------------------------

STROKES = {  # via points in cm; a cubic spline through them, timed by minimum jerk
    "s": [(3.0, 4.0), (1.2, 4.3), (0.1, 3.3), (1.4, 2.1), (2.9, 1.0), (2.0, -0.1), (0.0, 0.2)],
    "loop": [(0.0, 0.0), (1.4, 1.2), (2.2, 3.3), (1.7, 4.6), (1.0, 3.8), (1.3, 1.6), (3.4, 0.2)],
    "w": [(0.0, 4.0), (0.8, 0.0), (1.6, 3.0), (2.4, 0.0), (3.2, 4.0)],
    "o": [
        (2 + 2 * np.cos(a), 2 + 2 * np.sin(a)) for a in np.linspace(0.5 * np.pi, 2.6 * np.pi, 10)
    ],
}


def stroke(points, rng) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(points, dtype=float) / 100.0  # cm -> m
    ang = np.deg2rad(rng.normal(0, 4))
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    p = (p - p[0]) @ rot.T * rng.normal(1.0, 0.06) + rng.normal(0, 0.0012, p.shape)
    p -= p[0]
    u = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    path = CubicSpline(u / u[-1], p, axis=0)
    duration = round(rng.uniform(1.2, 1.8), 2)
    n = round(duration * RATE)
    t = np.arange(n + 1) / RATE
    return t, path(minjerk(t / duration))


def make_strokes(out: str) -> list[str]:
    os.makedirs(os.path.join(out, "strokes"), exist_ok=True)
    files = []
    for s_i, (shape, pts) in enumerate(STROKES.items()):
        rng = rng_for(100 + s_i)
        for k in range(1, 4):
            t, y = stroke(pts, rng)
            name = os.path.join("strokes", f"{shape}_{k}.csv")
            write_csv(
                os.path.join(out, name),
                ["t", "x", "y"],
                [t, quant(y[:, 0]), quant(y[:, 1])],
                f"handwriting stroke '{shape}', demonstration {k}: pen tip x, y in m; t in s",
            )
            files.append(name)
    return files


def make_arm(out: str) -> None:
    rng = rng_for(1)
    pick = np.array([0.35, 0.20, -0.10, -1.90, 0.05, 2.10, 1.05])
    place = np.array([-0.45, 0.10, 0.05, -2.05, -0.05, 2.15, 0.45])
    demos = []
    for _ in range(3):
        a = pick + rng.normal(0, 0.05, 7)
        b = place + rng.normal(0, 0.05, 7)
        t, q = phases(Q_HOME, [(0.3, None), (1.5, a), (0.3, None), (1.6, b), (0.3, None)])
        demos.append((t, quant(q)))
    # CSV: the three demos in one file, told apart by the demo column
    cols = [np.concatenate([np.full(t.shape, d + 1) for d, (t, _) in enumerate(demos)])]
    cols.append(np.concatenate([t for t, _ in demos]))
    cols += [np.concatenate([q[:, j] for _, q in demos]) for j in range(7)]
    write_csv(
        os.path.join(out, "arm_reach_place.csv"),
        ["demo", "t", *PANDA],
        cols,
        "7-joint arm (Franka Panda) reach-and-place, 3 demonstrations; joint angles in rad",
    )
    # MCAP: one recording, the demos 3 s apart; every 10th message lists the joints shuffled
    stamps, logs, qs = [], [], []
    start = T0_NS
    for t, q in demos:
        st = start + np.round(t * 1e9).astype(np.int64)
        stamps.append(st)
        logs.append(st + 1_000_000 + rng.integers(0, 2_000_000, st.shape[0]))
        qs.append(q)
        start = int(st[-1]) + 3_000_000_000
    stamps, logs, q = np.concatenate(stamps), np.concatenate(logs), np.vstack(qs)
    shuffle = [rng.permutation(7) if i % 10 == 7 else np.arange(7) for i in range(q.shape[0])]
    write_joint_mcap(
        os.path.join(out, "arm_reach_place.mcap"), stamps, logs, q, PANDA, None, shuffle
    )


def qmul(a, b) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z), shapes (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def make_pose(out: str) -> None:
    p0, p1 = np.array([0.40, -0.20, 0.45]), np.array([0.55, 0.20, 0.25])
    t, s = phases([0.0], [(0.3, None), (3.0, [1.0]), (0.3, None)])
    s = s[:, 0]
    xyz = p0 + (p1 - p0) * s[:, None]
    xyz[:, 2] += 0.05 * np.sin(np.pi * s)  # arc over an obstacle
    tilt = np.array([np.cos(np.pi / 12), np.sin(np.pi / 12), 0.0, 0.0])  # 30 deg about x
    theta = np.deg2rad(200.0) * s  # then 200 deg about the vertical
    yaw = np.column_stack([np.cos(theta / 2), 0 * s, 0 * s, np.sin(theta / 2)])
    q = qmul(yaw, tilt)
    q[q[:, 0] < 0] *= -1  # the recorder reports w >= 0: one deliberate sign flip
    xyz, q = quant(xyz), quant(q)
    write_csv(
        os.path.join(out, "ee_pose.csv"),
        ["t", "x", "y", "z", "qw", "qx", "qy", "qz"],
        [t, *xyz.T, *q.T],
        "end-effector pose: position in m, orientation quaternion w x y z (w >= 0 as recorded)",
    )
    write_pose_mcap(
        os.path.join(out, "ee_pose_ros2.mcap"), t, xyz, q, "/ee_pose", "panda_link0", t0_ns=T0_NS
    )
    write_pose_in_frame_mcap(
        os.path.join(out, "ee_pose_foxglove.mcap"),
        t,
        xyz,
        q,
        "/ee_pose",
        "panda_link0",
        t0_ns=T0_NS,
    )


WIPE_PERIOD = 1.25  # s
WIPE_CYCLES = 6


def make_wiping(out: str) -> None:
    n = round(WIPE_PERIOD * WIPE_CYCLES * RATE)
    t = np.arange(n + 1) / RATE
    w = 2 * np.pi / WIPE_PERIOD
    x = 0.50 + 0.12 * np.sin(w * t) + 0.015 * np.sin(2 * w * t + 0.6)
    y = 0.04 * np.sin(2 * w * t)
    write_csv(
        os.path.join(out, "wiping.csv"),
        ["t", "x", "y"],
        [t, quant(x), quant(y)],
        f"wiping a table, figure-eight strokes: x, y in m; period {WIPE_PERIOD} s, "
        f"{WIPE_CYCLES} cycles",
    )


POUR_PHASES = [  # (name, duration s, target or None for a rest)
    ("rest", 0.5, None),
    ("reach", 1.6, [0.30, 0.10, -0.05, -2.10, 0.00, 2.20, 0.80]),
    ("rest", 0.4, None),
    ("grasp", 0.6, [0.30, 0.28, -0.05, -2.02, 0.00, 2.30, 0.80]),
    ("rest", 0.5, None),
    ("lift", 1.0, [0.05, 0.05, 0.00, -2.05, 0.00, 2.10, 0.80]),
    ("rest", 0.3, None),
    ("tilt", 1.4, [0.05, 0.08, 0.00, -2.00, 0.00, 2.05, 2.70]),
    ("rest", 0.5, None),
    ("return", 1.2, [0.30, 0.10, -0.05, -2.10, 0.00, 2.20, 0.80]),
    ("rest", 0.3, None),
    ("place", 1.2, [0.30, 0.28, -0.05, -2.02, 0.00, 2.30, 0.80]),
    ("rest", 0.5, None),
]


def make_pour(out: str) -> None:
    rng = rng_for(2)
    steps = [(d, tgt) for _, d, tgt in POUR_PHASES]
    t, q = phases(Q_HOME, steps)
    q = quant(q)
    write_csv(
        os.path.join(out, "pour.csv"),
        ["t", *PANDA],
        [t, *q.T],
        "pouring water, 7 joints in rad: rest, reach, rest, grasp, rest, lift, rest, tilt, "
        "rest (pouring), return, rest, place, rest",
    )
    stamps = T0_NS + np.round(t * 1e9).astype(np.int64)
    logs = stamps + 1_500_000 + rng.integers(0, 1_000_000, stamps.shape[0])
    # the gripper closes in the rest after the grasp and opens in the last rest (20 Hz)
    ends = np.cumsum([d for _, d, _ in POUR_PHASES])
    names = [p for p, _, _ in POUR_PHASES]
    t_close = ends[names.index("grasp")] + 0.1
    t_open = ends[len(names) - 2] + 0.1
    tg = np.arange(round(t[-1] * 20) + 1) / 20
    width = np.where((tg >= t_close) & (tg < t_open), 0.052, 0.080)
    gripper = [(T0_NS + round(a * 1e9) + 700_000, float(b)) for a, b in zip(tg, width, strict=True)]
    extra = ("/gripper/width", gripper)
    write_joint_mcap(os.path.join(out, "pour.mcap"), stamps, logs, q, PANDA, extra)


def make_noisy(out: str) -> None:
    rng = rng_for(3)
    p0, p1 = np.array([0.30, -0.10, 0.20]), np.array([0.45, 0.15, 0.32])
    n = 250
    tk = np.arange(n + 1) / RATE + np.concatenate([[0.0], rng.uniform(-0.003, 0.003, n)])
    keep = np.concatenate([[True], rng.random(n - 1) > 0.03, [True]])  # ~3 % dropped
    tk = tk[keep]
    s = minjerk((tk - 0.3) / 1.9)  # rest 0.3 s, move 1.9 s, rest 0.3 s
    y = p0 + (p1 - p0) * s[:, None] + rng.normal(0, 0.0004, (tk.shape[0], 3))
    write_csv(
        os.path.join(out, "noisy_reach.csv"),
        ["t", "x", "y", "z"],
        [quant(tk), *quant(y).T],
        "noisy 3-D reach from a tracker: x y z in m (0.4 mm noise); timestamps jittered "
        "+-3 ms around 100 Hz, about 3 % of samples dropped",
    )


#: Shelf heights (m) of the repeated reaches, one demonstration each.
SHELF_HEIGHTS = (0.15, 0.23, 0.31, 0.39, 0.47, 0.55, 0.63, 0.71)
SHELF_START = np.array([0.30, -0.05, 0.10])
SHELF_EDGE_X = 0.52  # the shelf's front edge, which the hand passes above


def shelf_reach(h: float, rng: np.random.Generator, rate: int = RATE):
    """A reach from the table onto a shelf at height ``h`` (m), as a person makes it.

    The hand clears the shelf's front edge by 4 cm on the lowest shelf and by up
    to 12 cm on the highest (it cannot be seen from below); the higher the shelf,
    the more it rises first, close to the body, before it goes forward, the later
    the arc peaks and the longer the reach takes. Via points jitter by 1 mm, the
    duration by 20 ms. Returns ``t`` (n,) and ``y`` (n, 3): x forward, y left, z up.
    """
    r = (h - SHELF_HEIGHTS[0]) / (SHELF_HEIGHTS[-1] - SHELF_HEIGHTS[0])
    goal = np.array([0.64, 0.02, h + 0.03])
    top = h + 0.03 + 0.04 + 0.08 * r
    z0 = SHELF_START[2]
    via = np.array(
        [
            SHELF_START,
            [0.37 - 0.05 * r, -0.03, z0 + (0.35 + 0.35 * r) * (top - z0)],
            [SHELF_EDGE_X, 0.00, top],
            goal,
        ]
    )
    via[1:3] += rng.normal(0, 0.001, (2, 3))
    s_via = [0.0, 0.35, 0.62 + 0.12 * r, 1.0]
    path = CubicSpline(s_via, via, axis=0, bc_type="clamped")
    duration = round(1.4 + 1.0 * r + rng.normal(0, 0.02), 2)
    n = round(duration * rate)
    t = np.arange(n + 1) / rate
    return t, path(minjerk(t / duration))


def make_shelf(out: str) -> list[str]:
    """``shelf/reach_<k>.csv``: one reach per shelf height (:func:`shelf_reach`)."""
    os.makedirs(os.path.join(out, "shelf"), exist_ok=True)
    rng = rng_for(7)
    files = []
    for k, h in enumerate(SHELF_HEIGHTS, start=1):
        t, y = shelf_reach(h, rng)
        name = os.path.join("shelf", f"reach_{k}.csv")
        write_csv(
            os.path.join(out, name),
            ["t", "x", "y", "z"],
            [t, *(quant(y[:, d]) for d in range(3))],
            f"reach from the table onto a shelf at height {h:.2f} m, demonstration {k}: "
            "hand x (forward), y (left), z (up) in m; t in s",
        )
        files.append(name)
    return files


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)))
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    make_strokes(args.out)
    make_arm(args.out)
    make_pose(args.out)
    make_wiping(args.out)
    make_pour(args.out)
    make_noisy(args.out)
    make_shelf(args.out)


if __name__ == "__main__":
    main()
