"""How many JointTrajectory points a controller needs to follow a rollout (issue 15).

Run from the repository root (any Python with dmpctl importable)::

    python bench/bench_ros_points.py

ros2_control's joint_trajectory_controller interpolates between the points of a
JointTrajectory (or a FollowJointTrajectory goal) with a quintic polynomial per segment
when every point has positions, velocities and accelerations, as dmpctl writes them. For
each joint-space primitive of the shipped library (rolled out at its learned start, goal
and duration) and ``--max-points`` N, this keeps N points as ``dmpctl rollout -o goal.yaml
--max-points N`` does (:func:`dmpctl.io.jointtraj.joint_points`), evaluates that quintic
interpolation at every rollout sample, and reports the largest deviation from the rollout
in position and velocity over all samples and joints, and the size of the goal's YAML.

It writes the "Controller points" section of bench/results.md (``<!-- ros_points:begin -->``
... ``<!-- ros_points:end -->``) and prints the same Markdown.
"""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
MAX_POINTS = (10, 25, 50, 100, 200)
DOC_COMMAND = "python bench/bench_ros_points.py"
#: The shipped primitives of the 7-joint arm (joint angles in rad).
ARM = ("arm_reach", "arm_reach_avg", "pour.1", "pour.2", "pour.3", "pour.4", "pour.5", "pour.6")


def quintic(t0, t1, p0, v0, a0, p1, v1, a1, t):
    """The quintic through (p, v, a) at t0 and t1, evaluated at times ``t`` (position, velocity).

    p(s) = sum_k c_k s^k, s = t - t0, T = t1 - t0, with c0 = p0, c1 = v0, c2 = a0 / 2 and
    c3..c5 solving p(T) = p1, p'(T) = v1, p''(T) = a1.
    """
    T = t1 - t0
    d = p1 - p0
    c3 = (20 * d - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T**2) / (2 * T**3)
    c4 = (-30 * d + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T**2) / (2 * T**4)
    c5 = (12 * d - 6 * (v1 + v0) * T - (a0 - a1) * T**2) / (2 * T**5)
    s = (t - t0)[:, None]
    pos = p0 + v0 * s + a0 / 2 * s**2 + c3 * s**3 + c4 * s**4 + c5 * s**5
    vel = v0 + a0 * s + 3 * c3 * s**2 + 4 * c4 * s**3 + 5 * c5 * s**4
    return pos, vel


def interpolated(points, t):
    """Position and velocity of the controller's quintic interpolation at times ``t`` (s)."""
    knots = points.from_start_ns / 1e9
    x, v, a = points.positions, points.velocities, points.accelerations
    seg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    pos, vel = np.empty((t.size, x.shape[1])), np.empty((t.size, x.shape[1]))
    for k in np.unique(seg):
        rows = seg == k
        i, j = k, k + 1
        pos[rows], vel[rows] = quintic(
            knots[i], knots[j], x[i], v[i], a[i], x[j], v[j], a[j], t[rows]
        )
    return pos, vel


def check_quintic() -> None:
    """The quintic meets its end conditions (else the numbers below mean nothing)."""
    p0, v0, a0, p1, v1, a1 = (np.array([c]) for c in (0.3, -1.0, 2.0, 1.1, 0.5, -3.0))
    t = np.array([0.0, 0.7])
    pos, vel = quintic(0.0, 0.7, p0, v0, a0, p1, v1, a1, t)
    assert np.allclose(pos[:, 0], [0.3, 1.1]) and np.allclose(vel[:, 0], [-1.0, 0.5])
    h = 1e-5
    acc = (quintic(0.0, 0.7, p0, v0, a0, p1, v1, a1, t + h)[1] - vel) / h
    assert np.allclose(acc[0, 0], 2.0, atol=1e-3)


def main() -> int:
    import yaml

    from dmpctl.catalog import load_primitive
    from dmpctl.core.primitive import RolloutRequest
    from dmpctl.io.jointtraj import goal_mapping, joint_points
    from dmpctl.storage import Library

    check_quintic()
    lib = Library(ROOT / "library" / "primitives.h5")
    rows = []
    for name in lib.names():
        prim = load_primitive(lib, name)
        r = prim.rollout(RolloutRequest())
        if r.orientation is not None:
            continue  # a pose: PoseStamped, not a joint trajectory
        traj = r.traj
        for n in MAX_POINTS:
            points = joint_points(traj, max_points=n)
            pos, vel = interpolated(points, traj.t)
            text = io.StringIO()
            yaml.safe_dump(goal_mapping(points), text, sort_keys=False, default_flow_style=None)
            rows.append(
                (
                    name,
                    prim.kind,
                    traj.n_steps,
                    len(points.from_start_ns),
                    n,
                    float(np.abs(pos - traj.x).max()),
                    float(np.abs(vel - traj.v).max()),
                    len(text.getvalue().encode()),
                )  # fmt: skip
            )
    arm = [r for r in rows if r[0] in ARM]
    out = [
        "Largest deviation of the quintic interpolation from the rollout, over every sample "
        f"and joint: the arm's primitives ({', '.join(sorted({r[0] for r in arm}))}; rad, "
        "rad/s) and every joint-space primitive of the library (its own units), by "
        "--max-points; the largest goal YAML of the arm's.",
        "",
        "| --max-points | arm: position | arm: velocity | all: position (worst) | goal YAML |",
        "| ---: | ---: | ---: | ---: | ---: |",
    ]
    for n in MAX_POINTS:
        at = [r for r in arm if r[4] == n]
        worst = max((r for r in rows if r[4] == n), key=lambda r: r[5])
        out.append(
            f"| {n} | {max(r[5] for r in at):.1e} | {max(r[6] for r in at):.1e} | "
            f"{worst[5]:.1e} ({worst[0]}) | {max(r[7] for r in at) / 1024:.0f} KiB |"
        )
    text = "\n".join(out)
    print(text)
    subprocess.run(
        [sys.executable, str(HERE / "section.py"), "ros_points", "Controller points (issue 15)",
         DOC_COMMAND],
        input=text, text=True, check=True,
    )  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
