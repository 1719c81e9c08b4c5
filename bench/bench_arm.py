"""Obstacles for the whole arm on the shipped Panda: no avoidance, tool only, links.

Usage::

    python bench/bench_arm.py [--runs N] | python bench/section.py arm \\
        "Arm obstacle avoidance (issue 16)" "python bench/bench_arm.py"

The joint-space reach ``arm_reach`` of the shipped library to the goal of
``tests/test_robot_links.py`` (``GOAL``), N runs batched with goals spread by up to
0.02 rad per joint (seed 0), in three scenes:

- ``elbow``: a sphere (r 4 cm) on the elbow's path, 15 cm and more from the tool's;
- ``tool``: a sphere (r 3 cm) 2 cm beside the tool's path half-way;
- ``both``: the two.

Methods: ``none`` (the unperturbed rollout), ``tool`` (the Park field on the tool point
through the Jacobian's damped inverse, :class:`dmpctl.core.coupling.links.ToolField`)
and ``links`` (:class:`dmpctl.core.coupling.links.LinkAvoidance`, margin 6 cm). Per scene
and method: the smallest link clearance over the runs, the runs that collide, the
largest end-effector deviation from the unperturbed path, and the time of the batch (wall
and the process's CPU time: on a shared machine the wall clock also counts the time slices
of others). Then the time of one run of 1000 steps (dt 4 ms) with three obstacles, the
best of 5, and the CPU time of its two parts outside the compiled loops. The rollouts are
compiled (numba, dmpctl.core.coupling.compiled): a warm-up rollout first loads (or
compiles) the machine code, outside the timings.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

GOAL = np.array([0.044, -1.173, -0.097, -2.801, 0.394, 1.254, 1.052])
ELBOW = ([-0.155, -0.215, 0.557], 0.04)


def main() -> int:
    from dmpctl.catalog import load_primitive
    from dmpctl.cli.options import open_library
    from dmpctl.core.coupling.obstacles import Obstacles
    from dmpctl.core.coupling.stepper import stage_drive
    from dmpctl.core.primitive import BatchRequest, RolloutRequest
    from dmpctl.robot.arm import arm_for
    from dmpctl.robot.avoid import ArmAvoidance
    from dmpctl.robot.model import load_robot

    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    args = ap.parse_args()
    lib = Path(__file__).resolve().parent.parent / "library" / "primitives.h5"
    prim = load_primitive(open_library(str(lib)), "arm_reach")
    arm = arm_for(load_robot("panda"), prim.names)
    goals = GOAL + np.random.default_rng(0).uniform(-0.02, 0.02, (args.runs, 7))
    request = BatchRequest(goals=goals)
    bare = prim.rollout_batch(request).path.x
    tool_path = arm.poses(prim.rollout(RolloutRequest(goal=GOAL)).path.x)[0]
    mid = tool_path[len(tool_path) // 2]
    side = np.cross(tool_path[len(tool_path) // 2 + 1] - mid, [0.0, 0.0, 1.0])
    tool = (mid + 0.02 * side / np.linalg.norm(side), 0.03)
    scenes = {"elbow": [ELBOW], "tool": [tool], "both": [ELBOW, tool]}
    load = os.getloadavg()[0]
    print(f"{args.runs} runs of {bare.shape[1]} steps, 7 joints; os.cpu_count() = {os.cpu_count()}")
    warm = ArmAvoidance(arm, Obstacles(np.array([ELBOW[0]]), np.array([ELBOW[1]])), margin=0.06)
    for mode in ("tool", "links"):
        prim.rollout(RolloutRequest(goal=GOAL, couplings=replace(warm, mode=mode).terms()))
    print(f"{'scene':6s} {'method':6s} {'min link clearance m':>21s} {'colliding':>9s} "
          f"{'max EE deviation m':>19s} {'wall s':>8s} {'CPU s':>8s}")  # fmt: skip
    for scene, spheres in scenes.items():
        obstacles = Obstacles(np.array([c for c, _ in spheres]), np.array([r for _, r in spheres]))
        for method in ("none", "tool", "links"):
            avoid = ArmAvoidance(arm, obstacles, margin=0.06, mode=method)
            t0, c0 = time.perf_counter(), time.process_time()
            if method == "none":
                x = bare
            else:
                x = prim.rollout_batch(replace(request, couplings=avoid.terms())).path.x
            elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
            c = avoid.link_clearance(x)[0]
            dev = avoid.ee_deviation(x, bare)
            print(f"{scene:6s} {method:6s} {c.min():21.4f} {int((c < 0).sum()):9d} "
                  f"{dev.max():19.5f} {elapsed:8.2f} {cpu:8.2f}")  # fmt: skip
    three = Obstacles(
        np.array([ELBOW[0], tool[0], [0.6, 0.4, 0.9]]), np.array([ELBOW[1], tool[1], 0.05])
    )
    avoid = ArmAvoidance(arm, three, margin=0.06)
    one = RolloutRequest(goal=GOAL, dt=0.004, couplings=avoid.terms())
    wall, cpu = best_of_5(lambda: prim.rollout(one))
    r = prim.rollout(one)
    print(f"one run, {r.path.t.shape[0]} steps, 3 obstacles (links): best of 5 "
          f"{wall * 1e3:.1f} ms wall, {cpu * 1e3:.1f} ms CPU")  # fmt: skip
    # Outside the compiled loops: the stage table (the drive at the reference's quarter
    # steps) and the reference's end-effector pose and twist (2 n - 1 configurations).
    n = r.path.t.shape[0]
    q = np.ascontiguousarray(np.repeat(r.path.x, 2, axis=0)[: 2 * n - 1])
    table = best_of_5(lambda: stage_drive(prim, 0.004 / prim.tau, n, 4))[1]
    ee = best_of_5(lambda: avoid.geometry.ee_motion(q, q))[1]
    print(f"  of which (CPU) the stage table {table * 1e3:.1f} ms, the reference's "
          f"end-effector pose and twist {ee * 1e3:.1f} ms")  # fmt: skip
    print(f"load average (1 min) at the start {load:.2f}, at the end {os.getloadavg()[0]:.2f}")
    return 0


def best_of_5(run) -> tuple[float, float]:
    """The smallest wall and CPU times (s) of 5 calls of ``run()``."""
    walls, cpus = [], []
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.process_time()
        run()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


if __name__ == "__main__":
    raise SystemExit(main())
