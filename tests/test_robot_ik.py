"""A Cartesian rollout in joint space on the shipped Panda (differential IK)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from dmpctl.core.coupling.obstacles import Obstacles  # noqa: E402
from dmpctl.core.primitive import RolloutRequest  # noqa: E402
from dmpctl.robot.arm import arm_for  # noqa: E402
from dmpctl.robot.avoid import ArmAvoidance  # noqa: E402
from dmpctl.robot.ik import follow, rotations  # noqa: E402
from dmpctl.robot.kinematics import base_from_frame_pinocchio, quaternions  # noqa: E402
from dmpctl.robot.model import load_robot  # noqa: E402
from tests.cli_helpers import REPO  # noqa: E402

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


@pytest.fixture(scope="module")
def arm():
    return arm_for(load_robot("panda"), JOINTS)


@pytest.fixture(scope="module")
def ee_pose():
    from dmpctl.cli.options import load_primitive

    return load_primitive(str(REPO / "library" / "primitives.h5"), "ee_pose")


def _limits(arm):
    joints = [arm.robot.joint(n) for n in JOINTS]
    return np.array([j.lower for j in joints]), np.array([j.upper for j in joints])


def test_rotations_are_those_of_the_quaternions(arm):
    q = np.random.default_rng(1).normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q = np.where(q[:, :1] < 0, -q, q)
    np.testing.assert_allclose(quaternions(rotations(q)), q, atol=1e-12)


def test_ik_reproduces_a_cartesian_rollout(arm, ee_pose):
    """From the ready pose to a pose 0.5 rad per joint away (no singularity on the way)."""
    goal_q = READY + np.array([0.5, 0.4, 0.1, 0.5, 0.2, -0.3, 0.2])
    (p0, o0), (pg, og) = arm.poses(READY), arm.poses(goal_q)
    options = {"start_quat": o0, "goal_quat": og}
    r = ee_pose.rollout(RolloutRequest(start=p0, goal=pg, options=options))
    path = follow(arm, r.path.x, rotations(r.orientation), READY)
    # checked with Pinocchio's forward kinematics, independently of the IK's own
    T = base_from_frame_pinocchio(arm.robot, JOINTS, arm.frame, path.q)
    assert np.linalg.norm(T[:, :3, 3] - r.path.x, axis=1).max() < 1e-4
    R = rotations(r.orientation)
    cos = (np.trace(np.swapaxes(T[:, :3, :3], 1, 2) @ R, axis1=1, axis2=2) - 1) / 2
    assert np.arccos(np.clip(cos, -1, 1)).max() < 1e-3
    assert path.summary()["ik_max_position_error"] < 1e-4
    assert np.abs(np.diff(path.q, axis=0)).max() < 0.05  # a continuous joint path


def test_the_joints_come_to_rest_with_the_tool(arm, ee_pose):
    """The joint-limit term weighted by the tool's step: where the tool creeps into its
    goal (held on to 1.2 T) the joints do not drift along the self-motion; the tracking
    error and the limits' distance as with the term at full strength (rest_step=0)."""
    goal_q = READY + np.array([0.5, 0.4, 0.1, 0.5, 0.2, -0.3, 0.2])
    (p0, o0), (pg, og) = arm.poses(READY), arm.poses(goal_q)
    request = {"start": p0, "goal": pg, "duration": 4.0,
               "options": {"start_quat": o0, "goal_quat": og}}  # fmt: skip
    r = ee_pose.rollout(RolloutRequest(**request, t_end=4.8))
    t = r.path.t
    after = t > 4.0 + 1e-9
    assert np.linalg.norm(r.path.v[after], axis=1).max() < 1e-5  # the tool: at rest
    lower, upper = _limits(arm)
    paths = {}
    for rest_step in (0.0, 1e-3):
        path = follow(arm, r.path.x, rotations(r.orientation), READY, rest_step=rest_step)
        speed = np.abs(np.gradient(path.q, t, axis=0)).max(axis=1)
        paths[rest_step] = (path, speed)
        assert path.position_error.max() < 1e-6 and path.rotation_error.max() < 1e-6
    (old, old_speed), (new, speed) = paths[0.0], paths[1e-3]
    assert old_speed[after].max() > 0.01  # at full strength the joints drift on
    assert speed[after].max() < 1e-4 and np.abs(new.q[-1] - new.q[after][0]).max() < 1e-5
    assert speed[0] < 2e-3 and (new.q[0] == READY).all()  # no drift before the tool moves
    to_limit = [np.minimum(p.q - lower, upper - p.q).min() for p in (old, new)]
    assert to_limit[1] == pytest.approx(to_limit[0], abs=1e-3) and to_limit[1] > 0.5


def test_ik_respects_joint_limits_and_reports_what_it_costs(arm, ee_pose):
    """ee_pose as learned drives the wrist into its limits: clipped, and the error told."""
    r = ee_pose.rollout(RolloutRequest())
    path = follow(arm, r.path.x, rotations(r.orientation), READY)
    lower, upper = _limits(arm)
    assert (path.q >= lower).all() and (path.q <= upper).all()
    T = base_from_frame_pinocchio(arm.robot, JOINTS, arm.frame, path.q)
    err = np.linalg.norm(T[:, :3, 3] - r.path.x, axis=1)
    np.testing.assert_allclose(path.position_error, err, atol=1e-12)
    assert path.summary()["ik_max_position_error"] == pytest.approx(err.max())


def test_ik_with_an_obstacle_keeps_the_elbow_clear(arm):
    """A sphere where the IK's elbow passes, 15 cm and more from the tool's path."""
    from dmpctl.cli.options import load_primitive
    from tests.test_robot_links import GOAL

    reach = load_primitive(str(REPO / "library" / "primitives.h5"), "arm_reach")
    x0 = reach.rollout(RolloutRequest(goal=GOAL)).path.x
    p, o = arm.poses(x0)
    bare = follow(arm, p, rotations(o), x0[0])
    probe = ArmAvoidance(arm, Obstacles(np.array([[9.0, 9, 9]]), np.array([0.1])))
    geo = probe.geometry
    elbow = list(geo.point_links).index(geo.link_names.index("panda_link4"))
    center = geo.frames(bare.q[200:201]).points[0, elbow] + np.array([0.0, 0.0, 0.02])
    assert (np.linalg.norm(p - center, axis=1) - 0.04).min() > 0.15
    avoid = ArmAvoidance(arm, Obstacles(center[None], np.array([0.04])), margin=0.06)
    assert avoid.link_clearance(bare.q[None])[0][0] < 0
    cleared = follow(arm, p, rotations(o), x0[0], avoid=avoid)
    assert avoid.link_clearance(cleared.q[None])[0][0] > 0
    assert cleared.position_error.max() < 1e-4 and cleared.rotation_error.max() < 1e-3


def test_cli_rolls_a_cartesian_primitive_out_in_joint_space(tmp_path, arm):
    import json

    from tests.cli_helpers import run

    goal_q = READY + np.array([0.5, 0.4, 0.1, 0.5, 0.2, -0.3, 0.2])
    (p0, o0), (pg, og) = arm.poses(READY), arm.poses(goal_q)
    csv = tmp_path / "joints.csv"
    r = run(
        "rollout", "ee_pose", "--robot", "panda", "--library", REPO / "library" / "primitives.h5",
        "--start-joints", ",".join(f"{v:.17g}" for v in READY),
        "--start", ",".join(f"{v:.17g}" for v in p0),
        "--start-quat", ",".join(f"{v:.17g}" for v in o0),
        "--goal", ",".join(f"{v:.17g}" for v in pg),
        "--goal-quat", ",".join(f"{v:.17g}" for v in og),
        "--duration", "7", "--json", "-o", csv,
    )  # fmt: skip
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["ik_error"]["ik_max_position_error"] < 1e-4
    assert out["ik_error"]["ik_max_rotation_error"] < 1e-3
    assert out["within_limits"] is True
    import pandas as pd

    table = pd.read_csv(csv)
    assert list(table.columns[:2]) == ["t", "panda_joint1"] and set(JOINTS) <= set(table.columns)
    q = table[JOINTS].to_numpy()
    np.testing.assert_allclose(arm.poses(q[-1])[0], pg, atol=1e-4)


def test_a_continuous_joint_is_followed_without_numerical_warnings(tmp_path, ee_pose):
    import warnings

    from dmpctl.robot.model import shipped_urdf

    urdf = shipped_urdf("panda")
    start = urdf.index('<joint name="panda_joint7"')
    end = urdf.index("</joint>", start)
    joint7 = urdf[start:end]
    free = joint7.replace('type="revolute"', 'type="continuous"')
    path = tmp_path / "panda_free7.urdf"
    path.write_text(urdf[:start] + free + urdf[end:])
    robot = load_robot(str(path))
    assert not np.isfinite(robot.joint("panda_joint7").upper)
    arm7 = arm_for(robot, JOINTS)
    goal_q = READY + np.array([0.5, 0.4, 0.1, 0.5, 0.2, -0.3, 0.2])
    (p0, o0), (pg, og) = arm7.poses(READY), arm7.poses(goal_q)
    options = {"start_quat": o0, "goal_quat": og}
    r = ee_pose.rollout(RolloutRequest(start=p0, goal=pg, options=options))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # inf - inf in the limit term was a RuntimeWarning
        path = follow(arm7, r.path.x, rotations(r.orientation), READY)
    assert path.position_error.max() < 1e-4
