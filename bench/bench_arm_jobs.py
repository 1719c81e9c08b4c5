"""The inverse kinematics of many Cartesian runs on the shipped Panda, batched or one by one.

``generalize`` of a Cartesian primitive with ``--robot`` executes every run by the joints
(:func:`dmpctl.robot.ik.follow_runs`): the runs of a batch iterate together, each until
its own pose is reached. This times ``--runs`` runs of ``ee_pose`` (401 samples, goals
within 3 cm of the tool's pose at the ready pose + 0.5 rad) batched against one by one
(:func:`dmpctl.robot.ik.follow`), checks that both give the same joints bit for bit, and
prints the largest tracking errors.

Usage: ``python bench/bench_arm_jobs.py [--runs 16] | python bench/section.py arm-jobs
"Inverse kinematics of many runs (issue 16)" "python bench/bench_arm_jobs.py"``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=16)
    args = ap.parse_args()
    from dmpctl.cli.options import load_primitive
    from dmpctl.core.primitive import BatchRequest
    from dmpctl.robot.arm import arm_for
    from dmpctl.robot.ik import follow, follow_runs, rotations
    from dmpctl.robot.model import load_robot

    arm = arm_for(load_robot("panda"), JOINTS)
    goal_q = READY + np.array([0.5, 0.4, 0.1, 0.5, 0.2, -0.3, 0.2])
    (p0, o0), (pg, og) = arm.poses(READY), arm.poses(goal_q)
    ee = load_primitive(str(ROOT / "library" / "primitives.h5"), "ee_pose")
    goals = pg + np.random.default_rng(0).uniform(-0.03, 0.03, (args.runs, 3))
    options = {"start_quat": o0, "goal_quat": og}
    b = ee.rollout_batch(BatchRequest(starts=p0[None], goals=goals, duration=4.0, options=options))
    R = rotations(b.orientation)
    t = time.perf_counter()
    batched = follow_runs(arm, b.path.x, R, READY[None])
    t_batch = time.perf_counter() - t
    t = time.perf_counter()
    single = [follow(arm, b.path.x[i], R[i], READY) for i in range(args.runs)]
    t_single = time.perf_counter() - t
    same = all(np.array_equal(s.q, batched.q[i]) for i, s in enumerate(single))
    n = b.path.x.shape[1]
    print(f"{args.runs} runs x {n} samples, 7 joints (ee_pose on the shipped Panda)")
    print(f"batched (follow_runs):   {t_batch:8.2f} s  ({1e3 * t_batch / args.runs:.0f} ms a run)")
    print(f"one by one (follow):     {t_single:8.2f} s  ({t_single / t_batch:.1f}x the batch)")
    print(f"the same joints bit for bit: {same}")
    print(f"largest position error {batched.position_error.max():.2e} m, rotation error "
          f"{batched.rotation_error.max():.2e} rad")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
