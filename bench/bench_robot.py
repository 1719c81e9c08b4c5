"""Forward kinematics of batches of runs: Pinocchio's per-call loop vs one vectorized product.

Usage::

    python bench/bench_robot.py [--repeat R] | python bench/section.py robot \\
        "Robot kinematics (issue 15)" "python bench/bench_robot.py"

For the shipped Panda (7 joints, frame ``panda_hand_tcp``) and batches of runs of 401
samples (a 4 s movement at 100 Hz, as ``generalize`` rolls them out), times

- ``pinocchio``: :func:`dmpctl.robot.kinematics.base_from_frame_pinocchio`, one
  ``framesForwardKinematics`` call per configuration (the configuration vector built
  in Python each time);
- ``numpy``: :func:`dmpctl.robot.kinematics.base_from_frame`, the product of the
  joint transforms evaluated for every configuration at once;

best of R runs each, and checks that both give the same poses (max abs difference).
dmpctl uses the faster one, ``numpy`` (``Arm.poses``).
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    import pinocchio

    from dmpctl.robot import kinematics as K
    from dmpctl.robot.model import load_robot

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    robot = load_robot("panda")
    joints = robot.joint_names
    frame = "panda_hand_tcp"
    chain = K.chain(robot, joints, frame)
    lo = np.array([j.lower for j in robot.joints])
    hi = np.array([j.upper for j in robot.joints])
    rng = np.random.default_rng(0)
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, pin {pinocchio.__version__}"
    )
    print(f"Panda, 7 joints, frame {frame}; runs of 401 samples; best of {args.repeat}")
    print()
    print("| runs | configurations | pinocchio loop (s) | per call (us) | numpy (s) "
          "| per configuration (us) | speed-up | max abs difference |")  # fmt: skip
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for runs in (1, 10, 100, 1000):
        q = rng.uniform(lo, hi, (runs, 401, 7))
        flat = q.reshape(-1, 7)
        t_pin = best(
            lambda f=flat: K.base_from_frame_pinocchio(robot, joints, frame, f), args.repeat
        )
        t_np = best(lambda q=q: K.base_from_frame(chain, q), args.repeat)
        want = K.base_from_frame_pinocchio(robot, joints, frame, flat[:4010])
        got = K.base_from_frame(chain, flat[:4010])
        n = flat.shape[0]
        print(
            f"| {runs} | {n} | {t_pin:.4f} | {1e6 * t_pin / n:.2f} | {t_np:.4f} "
            f"| {1e6 * t_np / n:.2f} | {t_pin / t_np:.1f}x | {np.abs(got - want).max():.1e} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
