"""Do the joints of a Cartesian rollout come to rest when the tool does? (issue 16)

The inverse kinematics (:func:`dmpctl.robot.ik.follow`) moves the joints along the
self-motion for its secondary terms. This executes Cartesian rollouts on the shipped Panda
with the joint-limit term at full strength at every iteration (``rest_step=0``, the IK
before the term was weighted by the tool's step) and weighted (the default,
:data:`dmpctl.robot.ik.REST_STEP`), and measures, from the joints' central differences
as ``rollout --robot`` writes them:

- the joints' largest speed at the movement's start and end T (the first and last
  samples of a rollout to T: what ``-o``, JointTrajectory and FollowJointTrajectory
  goals begin and end with, where the tool is at rest);
- their largest speed over (T, 1.2 T] and how far they move from T to 1.2 T (the
  rollout held on: the tool creeps into its goal), beside the tool's own largest speed
  there;
- the tracking error (the largest position and rotation errors over [0, 1.2 T]), the
  joints' nearest approach to a limit, and with obstacles the links' clearance.

Scenes: ``tool_reach`` (the tool path of ``arm_reach`` to bench/arm_scene.py's goal,
learned) from the ready pose, without and with bench/arm_scene.py's two spheres;
``ee_pose`` from the ready pose's tool pose to the tool pose 0.5 rad per joint away
(tests/test_robot_ik.py); ``hand_bag`` (sample_data/panda_bag's ``panda_hand_tcp``)
from the joints recorded with it.

Usage: ``python bench/bench_ik_rest.py [--docs]`` (``--docs`` writes the table into
docs/arm-avoidance.md between ``<!-- ik-rest:begin -->`` and ``<!-- ik-rest:end -->``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from arm_scene import GOAL, IK_SPHERE, JOINTS, SPHERE  # noqa: E402

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _tool_reach(arm):
    """A Cartesian primitive learned from ``arm_reach``'s tool path to GOAL."""
    from dmpctl.cli.options import load_primitive
    from dmpctl.core.demo import Demo
    from dmpctl.core.primitive import RolloutRequest
    from dmpctl.learning import LearnOptions, fit

    reach = load_primitive(str(ROOT / "library" / "primitives.h5"), "arm_reach")
    goal = np.array([float(v) for v in GOAL.split(",")])
    r = reach.rollout(RolloutRequest(goal=goal, start=READY))
    p, o = arm.poses(r.path.x)
    names = ("x", "y", "z", "qw", "qx", "qy", "qz")
    return fit([Demo(r.path.t, np.column_stack([p, o]), names)], LearnOptions())


def _scenes(arm):
    """(name, primitive, request options, start joints, obstacles or None) per scene."""
    from dmpctl.cli.options import load_primitive
    from dmpctl.io import read_demos
    from dmpctl.learning import LearnOptions, learned
    from dmpctl.robot.start import recorded_start, start_joints

    tool = _tool_reach(arm)
    ee = load_primitive(str(ROOT / "library" / "primitives.h5"), "ee_pose")
    (p0, o0), (pg, og) = arm.poses(READY), arm.poses(READY + [0.5, 0.4, 0.1, 0.5, 0.2, -0.3, 0.2])
    ee_request = {"start": p0, "goal": pg, "duration": 4.0,
                  "options": {"start_quat": o0, "goal_quat": og}}  # fmt: skip
    bag = ROOT / "sample_data" / "panda_bag"
    demos = read_demos(bag, frame="panda_hand_tcp", base="panda_link0")
    hand = learned("hand_bag", demos, LearnOptions())
    q_hand = start_joints(arm, recorded_start(hand.record.meta, "hand_bag"))
    return [
        ("tool_reach", tool, {}, READY, None),
        ("tool_reach, both spheres", tool, {}, READY, (SPHERE, IK_SPHERE)),
        ("ee_pose", ee, ee_request, READY, None),
        ("hand_bag (recorded start)", hand.primitive, {}, q_hand, None),
    ]


def _avoid(arm, spheres):
    from dmpctl.core.coupling.obstacles import Obstacles
    from dmpctl.robot.avoid import ArmAvoidance

    c = np.array([[float(v) for v in s.split(",r=")[0].split(",")] for s in spheres])
    r = np.array([float(s.split("r=")[1]) for s in spheres])
    return ArmAvoidance(arm, Obstacles(c, r), margin=0.04)


def measure(arm, prim, options: dict, q0, avoid, rest_step: float) -> dict:
    """The numbers of one scene with the IK's ``rest_step``."""
    from dmpctl.core.primitive import RolloutRequest
    from dmpctl.robot.ik import follow, rotations

    T = float(prim.movement_duration(RolloutRequest(**options)))
    out = {}
    for t_end in (T, 1.2 * T):
        r = prim.rollout(RolloutRequest(**options, t_end=t_end))
        path = follow(arm, r.path.x, rotations(r.orientation), q0, avoid, rest_step)
        t = r.path.t
        dq = np.abs(np.gradient(path.q, t, axis=0)).max(axis=1)
        if t_end == T:
            out["start"], out["end"] = float(dq[0]), float(dq[-1])
            continue
        after = t > T + 0.5 * (t[1] - t[0])  # the samples after T
        k = int(np.argmax(after)) - 1  # the sample at T
        out["hold_speed"] = float(dq[after].max())
        out["hold_move"] = float(np.abs(path.q[-1] - path.q[k]).max())
        out["tool_speed"] = float(np.linalg.norm(r.path.v[after], axis=1).max())
        out["errors"] = (float(path.position_error.max()), float(path.rotation_error.max()))
        joints = [arm.robot.joint(n) for n in arm.joints]
        lo, hi = np.array([j.lower for j in joints]), np.array([j.upper for j in joints])
        out["to_limit"] = float(np.minimum(path.q - lo, hi - path.q).min())
        if avoid is not None:
            out["clearance"] = float(avoid.link_clearance(path.q[None])[0][0])
    return out


def table(rows: list[tuple]) -> str:
    head = (
        "| scene | IK | joints' speed at 0 (rad/s) | at T | over (T, 1.2T] | joints' motion "
        "over it (rad) | tool's speed over it (m/s) | IK error (m / rad) | nearest limit "
        "(rad) | link clearance (m) |\n|---|---|---|---|---|---|---|---|---|---|\n"
    )
    return head + "".join("| " + " | ".join(r) + " |\n" for r in rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--docs", action="store_true", help="also write docs/arm-avoidance.md")
    args = ap.parse_args()
    from dmpctl.robot.arm import arm_for
    from dmpctl.robot.ik import REST_STEP
    from dmpctl.robot.model import load_robot

    arm = arm_for(load_robot("panda"), JOINTS)
    rows = []
    for name, prim, options, q0, spheres in _scenes(arm):
        avoid = None if spheres is None else _avoid(arm, spheres)
        for label, rest_step in (("every iteration", 0.0), (f"weighted, {REST_STEP:g}", REST_STEP)):
            m = measure(arm, prim, options, q0, avoid, rest_step)
            clear = f"{m['clearance']:.4f}" if "clearance" in m else "-"
            rows.append((name, label, f"{m['start']:.2g}", f"{m['end']:.2g}",
                         f"{m['hold_speed']:.2g}",
                         f"{m['hold_move']:.2g}", f"{m['tool_speed']:.2g}",
                         f"{m['errors'][0]:.2g} / {m['errors'][1]:.2g}",
                         f"{m['to_limit']:.3f}", clear))  # fmt: skip
    text = "```\npython bench/bench_ik_rest.py --docs\n```\n\n" + table(rows)
    print(text, end="")
    if args.docs:
        doc = ROOT / "docs" / "arm-avoidance.md"
        begin, end = "<!-- ik-rest:begin -->", "<!-- ik-rest:end -->"
        head, rest = doc.read_text().split(begin, 1)
        doc.write_text(head + begin + "\n" + text + end + rest.split(end, 1)[1])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
