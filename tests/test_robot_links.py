"""Link obstacle avoidance on the shipped Panda (Maciejewski and Klein 1985)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from dmpctl.core.coupling.obstacles import Obstacles  # noqa: E402
from dmpctl.core.primitive import RolloutRequest  # noqa: E402
from dmpctl.robot.arm import arm_for  # noqa: E402
from dmpctl.robot.avoid import ArmAvoidance  # noqa: E402
from dmpctl.robot.kinematics import base_from_frame_pinocchio, jacobian  # noqa: E402
from dmpctl.robot.links import arm_geometry, link_points  # noqa: E402
from dmpctl.robot.model import load_robot, robot_from_urdf  # noqa: E402
from tests.cli_helpers import REPO, run  # noqa: E402

LIBRARY = REPO / "library" / "primitives.h5"

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


@pytest.fixture(scope="module")
def arm():
    return arm_for(load_robot("panda"), JOINTS)


@pytest.fixture(scope="module")
def reach():
    from dmpctl.cli.options import load_primitive

    return load_primitive(str(LIBRARY), "arm_reach")


def test_frames_and_jacobian_match_pinocchio(arm):
    geo = arm_geometry(arm)
    q = np.random.default_rng(3).uniform(-1.5, 1.5, (4, 7))
    fr, J = geo.ee_jacobian(q)
    ee = base_from_frame_pinocchio(arm.robot, JOINTS, arm.frame, q)
    np.testing.assert_allclose(fr.ee_position, ee[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(fr.ee_rotation, ee[:, :3, :3], atol=1e-12)
    for i in range(4):
        np.testing.assert_allclose(J[i], jacobian(arm.robot, JOINTS, arm.frame, q[i]), atol=1e-12)
    pts = link_points(arm)
    first = pts.links.index("panda_link4")  # the link's origin: the first point along it
    link4 = base_from_frame_pinocchio(arm.robot, JOINTS, "panda_link4", q)
    np.testing.assert_allclose(fr.points[:, first], link4[:, :3, 3], atol=1e-12)


URDF = """<robot name="two">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <link name="upper">
    <collision><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <link name="fore">
    <collision><origin xyz="0.2 0 0"/><geometry><sphere radius="0.08"/></geometry></collision>
  </link>
</robot>"""


def test_control_points_from_collision_geometry():
    robot = robot_from_urdf(URDF, "two.urdf")
    arm = arm_for(robot, ["j1", "j2"])
    pts = link_points(arm)
    upper = np.array([n == "upper" for n in pts.links])
    # the cylinder: its axis along x from 0 to 0.5, points at most its radius apart
    xs = np.sort(pts.local[upper, 0])
    np.testing.assert_allclose(xs[[0, -1]], [0.0, 0.5], atol=1e-12)
    assert np.diff(xs).max() <= 0.05 + 1e-12
    np.testing.assert_allclose(pts.local[upper, 1:], 0.0, atol=1e-12)
    assert set(pts.radii[upper]) == {0.05}
    fore = ~upper
    np.testing.assert_allclose(pts.local[fore], [[0.2, 0.0, 0.0]])
    assert pts.radii[fore].tolist() == [0.08]
    # at j1 = pi/2, j2 = 0 the sphere is at (0, 0.7, 0)
    fr = arm_geometry(arm).frames(np.array([[np.pi / 2, 0.0]]))
    np.testing.assert_allclose(fr.points[0, fore][0], [0.0, 0.7, 0.0], atol=1e-12)


#: A reach of the shipped Panda whose elbow passes through a sphere (radius 4 cm) that
#: its tool passes at more than 15 cm: the sphere is clear of the arm (by more than the
#: margin, 6 cm) at the start and the goal.
GOAL = np.array([0.044, -1.173, -0.097, -2.801, 0.394, 1.254, 1.052])
SPHERE = Obstacles(np.array([[-0.155, -0.215, 0.557]]), np.array([0.04]))


def test_elbow_clears_an_obstacle_on_its_path_with_the_tool_on_course(arm, reach):
    request = RolloutRequest(goal=GOAL, t_end=6.0)  # 2 s past the movement: settled
    x0 = reach.rollout(request).path.x
    avoid = ArmAvoidance(arm, SPHERE, margin=0.06)
    before = avoid.summary(x0, x0)
    assert before["link_clearance"]["min"] < -0.01 and before["collision"]
    assert before["link_clearance"]["link"] in ("panda_link3", "panda_link4")
    ends = avoid.clearances(x0[None, [0, -1]])[0].min(axis=(1, 2))
    assert ends.min() > 0.06 + 0.03
    tool = np.linalg.norm(arm.poses(x0)[0] - SPHERE.centers[0], axis=1) - 0.04
    assert tool.min() > 0.15  # only a link has to move
    r = reach.rollout(replace(request, couplings=avoid.terms()))
    after = avoid.summary(r.path.x, x0)
    assert after["link_clearance"]["min"] > 0.03 and not after["collision"]
    assert after["ee_deviation"] < 1e-3  # the tool's path within 1 mm
    np.testing.assert_allclose(r.path.x[-1], GOAL, atol=1e-3)  # the goal reached
    assert np.abs(r.path.x - x0).max() > 0.05  # the links did move


def test_an_obstacle_behind_the_arm_changes_nothing(arm, reach):
    x0 = reach.rollout(RolloutRequest()).path.x
    behind = ArmAvoidance(arm, Obstacles(np.array([[-0.6, 0.0, 0.4]]), np.array([0.1])))
    assert behind.link_clearance(x0[None])[0][0] > behind.margin_used
    r = reach.rollout(RolloutRequest(couplings=behind.terms()))
    np.testing.assert_allclose(r.path.x, x0, atol=1e-6)
    assert behind.ee_deviation(r.path.x[None], x0[None])[0] < 1e-6


def test_cli_reports_link_clearance_and_exits_3_on_collision():
    base = ("rollout", "arm_reach", "--robot", "panda", "--library", LIBRARY, "--json")
    ok = run(*base, "--obstacle", "-0.6,0,0.4,r=0.1")
    assert ok.exit_code == 0, ok.stderr
    out = json.loads(ok.stdout)
    assert set(out["link_clearance"]) == {"min", "link", "obstacle"}
    assert out["link_clearance"]["obstacle"] == 0 and out["link_clearance"]["min"] > 0
    assert out["ee_deviation"] < 1e-6 and out["collision"] is False
    # a sphere around the shoulder: no motion leaves it
    bad = run(*base, "--obstacle", "0,0,0.4,r=0.2")
    assert bad.exit_code == 3, bad.stderr
    assert "enters obstacle 0" in bad.stderr
    fit = run(*base, "--obstacle", "-0.6,0,0.4,r=0.1", "--fit-limits")
    assert fit.exit_code == 2
    assert fit.stderr == "Error: fitting to the limits is not available with a robot's obstacles\n"


def test_generalize_rows_carry_link_clearance_and_a_collision_exits_3(tmp_path):
    import pandas as pd

    goals = tmp_path / "goals.csv"
    names = ",".join(JOINTS)
    goals.write_text(f"{names}\n" + ",".join(map(repr, GOAL.tolist())) + "\n")
    summary = tmp_path / "runs.csv"
    base = ("generalize", "arm_reach", "--robot", "panda", "--library", LIBRARY, "--goals", goals)
    sphere = "-0.155,-0.215,0.557,r=0.04"
    r = run(*base, f"--obstacle={sphere}", "--margin", "0.06", "--summary", summary)
    assert r.exit_code == 0, r.stderr
    row = pd.read_csv(summary).iloc[0]
    assert row["link_clearance"] > 0.03 and row["link_clearance_link"] in (
        "panda_link3",
        "panda_link4",
    )
    assert row["ee_deviation"] < 1e-3 and bool(row["within_limits"])
    bad = run(*base, "--obstacle=0,0,0.4,r=0.2", "--summary", tmp_path / "bad.csv")
    assert bad.exit_code == 3, bad.stderr  # (pushed that hard, it breaks a joint limit as well)
    assert "1 of 1 runs break a limit" in bad.stderr


def test_summary_rows_with_link_names_are_the_same_bytes_with_arrow():
    from dmpctl.io.trajcsv import summary_rows
    from dmpctl.jobs.summary import empty_runs

    runs = empty_runs(3, 2)
    for a in (runs.start, runs.goal, runs.peak_vel, runs.peak_acc):
        a[:] = np.arange(6.0).reshape(3, 2) / 7
    runs.duration[:] = 1.0
    runs.final_error[:] = 0.1
    runs.extra["link_clearance"] = np.array([0.1, -0.2, 1 / 3])
    runs.extra["link_clearance_link"] = np.array(["panda_link3", "panda_link4", "x"], object)
    plain = summary_rows(runs, 5, arrow=False)
    assert plain == summary_rows(runs, 5, arrow=True)
    assert plain.splitlines()[1].endswith(",-0.2,panda_link4,true")


def test_the_compiled_link_rollout_equals_the_numpy_loop_and_the_stepper(arm, reach):
    """The compiled RK4 loop, the numpy loop over the term's ``__call__`` (the same
    kernels) and DMPStepper.step give the same rollout."""
    from coupling_helpers import Uncompiled

    from dmpctl.core.coupling import bind
    from dmpctl.core.coupling.stepper import DMPStepper, rollout_coupled

    dmp = reach  # a discrete DMP
    (term,) = ArmAvoidance(arm, SPHERE, margin=0.06).terms()
    kw = {"goals": GOAL, "dt": 0.01}
    fast = rollout_coupled(dmp, couplings=[term], **kw)
    slow = rollout_coupled(dmp, couplings=[Uncompiled(term)], **kw)
    for a, b in ((fast.x, slow.x), (fast.v, slow.v), (fast.a, slow.a)):
        assert np.array_equal(a, b)
    # The stepper with the same reference (its phase is an RK4 prediction, not exact).
    bare = rollout_coupled(dmp, goals=GOAL, dt=0.005)
    (bound,) = bind([term], dmp.tau, dmp)
    held = bound.with_unperturbed(bare.t, bare.x, bare.v)
    st = DMPStepper(dmp, goal=GOAL, couplings=[held])
    xs = [st.x[0].copy()]
    for _ in range(fast.t.shape[0] - 1):
        st.step(0.01)
        xs.append(st.x[0].copy())
    assert np.abs(np.array(xs) - fast.x[0]).max() < 1e-6
    assert np.abs(fast.x[0] - bare.x[0, ::2]).max() > 0.05  # the links did move


def test_joint_limits_are_kept_in_the_null_space(arm, reach):
    """Joint 6 shifted to 3 cm above its lower limit: avoiding the elbow's sphere without
    the limit term drives it below the limit; with it the joint stays inside, the links
    clear and the goal is reached (the tool gives way: one redundant joint for two tasks)."""
    k, lower = 5, arm.robot.joint("panda_joint6").lower
    x0 = reach.rollout(RolloutRequest(goal=GOAL)).path.x
    shift = np.eye(7)[k] * (lower + 0.03 - x0[:, k].min())
    request = RolloutRequest(start=x0[0] + shift, goal=GOAL + shift, t_end=6.0)
    (term,) = ArmAvoidance(arm, SPHERE, margin=0.06).terms()
    assert term.limit_band > 0
    free = reach.rollout(replace(request, couplings=(replace(term, limit_band=0.0),))).path.x
    kept = reach.rollout(replace(request, couplings=(term,))).path.x
    assert free[:, k].min() < lower - 0.005
    assert kept[:, k].min() > lower + 0.01
    limits = [arm.robot.joint(n) for n in JOINTS]
    assert all(
        ((kept[:, i] > j.lower) & (kept[:, i] < j.upper)).all() for i, j in enumerate(limits)
    )
    avoid = ArmAvoidance(arm, SPHERE, margin=0.06)
    assert avoid.link_clearance(kept[None])[0][0] > 0
    np.testing.assert_allclose(kept[-1], GOAL + shift, atol=1e-3)


def test_the_references_pose_and_twist_match_pinocchio(arm):
    """The unperturbed path's end-effector pose and twist (the primary task's reference)."""
    geo = arm_geometry(arm)
    rng = np.random.default_rng(5)
    q, dq = rng.uniform(-1.5, 1.5, (4, 7)), rng.normal(0.0, 1.0, (4, 7))
    p, rotation, velocity, omega = geo.ee_motion(q, dq)
    ee = base_from_frame_pinocchio(arm.robot, JOINTS, arm.frame, q)
    np.testing.assert_allclose(p, ee[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(rotation, ee[:, :3, :3], atol=1e-12)
    for i in range(4):
        twist = jacobian(arm.robot, JOINTS, arm.frame, q[i]) @ dq[i]
        np.testing.assert_allclose(np.r_[velocity[i], omega[i]], twist, atol=1e-12)
