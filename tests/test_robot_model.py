"""Robot models and forward kinematics: the shipped Panda against Franka's published
Denavit-Hartenberg parameters, a hand-written 3-joint arm against hand-derived FK, and
the vectorized product of joint transforms against Pinocchio."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from dmpctl.core.batch import Limits  # noqa: E402
from dmpctl.errors import DataError, UsageError  # noqa: E402
from dmpctl.robot import kinematics as K  # noqa: E402
from dmpctl.robot.arm import arm_for, path_length, read_acceleration_limits  # noqa: E402
from dmpctl.robot.model import load_robot, robot_from_urdf  # noqa: E402

PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
READY = np.array([0, -math.pi / 4, 0, -3 * math.pi / 4, 0, math.pi / 2, math.pi / 4])

# Franka's published kinematics (Craig's modified DH convention): a, d, alpha per joint,
# then the flange (d = 0.107).
PANDA_DH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
]
FLANGE_D = 0.107


def modified_dh(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    """Craig's transform: Rot_x(alpha) Trans_x(a) Rot_z(theta) Trans_z(d), written out."""
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array(
        [
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0, 0, 0, 1],
        ]
    )


def panda_flange(q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for (a, d, alpha), theta in zip(PANDA_DH, q, strict=True):
        T = T @ modified_dh(a, d, alpha, theta)
    return T @ modified_dh(0.0, FLANGE_D, 0.0, 0.0)


def rot_z(angle: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
    return T


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.mark.parametrize("q", [np.zeros(7), READY], ids=["zero", "ready"])
def test_panda_fk_matches_franka_dh(panda, q):
    flange = panda_flange(q)
    hand = flange @ rot_z(-math.pi / 4)  # franka_description's hand joint
    tcp = hand.copy()
    tcp[:3, 3] += hand[:3, 2] * 0.1034
    for frame, want in (("panda_link8", flange), ("panda_hand", hand), ("panda_hand_tcp", tcp)):
        c = K.chain(panda, PANDA_JOINTS, frame)
        np.testing.assert_allclose(K.base_from_frame(c, q), want, atol=1e-12)
        got = K.base_from_frame_pinocchio(panda, PANDA_JOINTS, frame, q[None])[0]
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_panda_ready_pose_flange_position(panda):
    # the ready pose puts the flange 0.307 m ahead of the base, 0.590 m up, pointing down
    T = K.base_from_frame(K.chain(panda, PANDA_JOINTS, "panda_link8"), READY)
    np.testing.assert_allclose(T[:3, 3], [0.30689, 0, 0.59028], atol=5e-5)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)


def test_panda_limits_and_frames(panda):
    assert panda.joint_names == PANDA_JOINTS
    j4, j6 = panda.joint("panda_joint4"), panda.joint("panda_joint6")
    assert (j4.lower, j4.upper, j4.velocity, j4.effort) == (-3.0718, -0.0698, 2.175, 87.0)
    assert (j6.lower, j6.upper, j6.velocity, j6.effort) == (-0.0175, 3.7525, 2.61, 12.0)
    assert panda.base == "panda_link0"
    assert {f"panda_link{i}" for i in range(9)} | {"panda_hand"} <= set(panda.frames)
    assert panda.chain_tip(PANDA_JOINTS) == "panda_hand_tcp"
    assert panda.chain_tip(("panda_joint1", "panda_joint2")) == "panda_link2"
    assert "<mesh" not in panda.urdf


# A 3-joint arm: base yaw (z) at 0.1 m, a shoulder (y) 0.3 m above it, an upper arm of
# 0.5 m along x to the elbow (y, continuous), and a 0.4 m forearm to the tool.
ARM_URDF = """<?xml version="1.0"?>
<robot name="arm3">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="tool"/>
  <joint name="yaw" type="revolute">
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" velocity="2.0" effort="30"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <parent link="l1"/><child link="l2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="1.0" velocity="1.5" effort="20"/>
  </joint>
  <joint name="elbow" type="continuous">
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <parent link="l2"/><child link="l3"/>
    <axis xyz="0 1 0"/>
    <limit velocity="3.0" effort="10"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <parent link="l3"/><child link="tool"/>
  </joint>
</robot>
"""


def arm3_tool(q1, q2, q3):
    """By hand: rotating about y by t maps x to (cos t, 0, -sin t)."""
    r = 0.5 * math.cos(q2) + 0.4 * math.cos(q2 + q3)
    z = 0.4 - 0.5 * math.sin(q2) - 0.4 * math.sin(q2 + q3)
    return np.array([r * math.cos(q1), r * math.sin(q1), z])


def test_hand_written_arm_fk_by_hand():
    robot = robot_from_urdf(ARM_URDF, "arm3.urdf")
    names = ("yaw", "shoulder", "elbow")
    assert robot.joint_names == names and robot.chain_tip(names) == "tool"
    c = K.chain(robot, names, "tool")
    for q in ([0, 0, 0], [0.3, 0.2, -0.7], [-1.2, 0.9, 2.5], [0.5, -0.4, 4.0]):
        want = arm3_tool(*q)
        np.testing.assert_allclose(K.base_from_frame(c, np.array(q))[:3, 3], want, atol=1e-12)
        pin = K.base_from_frame_pinocchio(robot, names, "tool", np.array([q]))[0]
        np.testing.assert_allclose(pin[:3, 3], want, atol=1e-12)
    # straight out: 0.9 m ahead at 0.4 m
    np.testing.assert_allclose(arm3_tool(0, 0, 0), [0.9, 0, 0.4])


def test_hand_written_arm_limits():
    robot = robot_from_urdf(ARM_URDF, "arm3.urdf")
    yaw, shoulder, elbow = robot.joints
    assert (yaw.lower, yaw.upper, yaw.velocity, yaw.effort) == (-1.5, 1.5, 2.0, 30.0)
    assert (shoulder.lower, shoulder.upper, shoulder.velocity) == (-0.5, 1.0, 1.5)
    assert elbow.type == "continuous" and elbow.lower == -math.inf and elbow.upper == math.inf
    arm = arm_for(robot, ("shoulder", "yaw"))
    lim = arm.limits(Limits.from_values(2, max_vel=[1.0, 5.0]))
    np.testing.assert_array_equal(lim.max_vel, [1.0, 2.0])  # the smaller one holds
    np.testing.assert_array_equal(lim.lower, [-0.5, -1.5])
    np.testing.assert_array_equal(lim.upper, [1.0, 1.5])
    assert arm.frame == "l2"  # the tip of the chain shoulder and yaw move
    # the undriven elbow is held at 0: the tool is where the hand formula says
    pos, quat = arm_for(robot, ("shoulder", "yaw"), frame="tool").poses(np.array([0.2, 0.3]))
    np.testing.assert_allclose(pos, arm3_tool(0.3, 0.2, 0.0), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(quat), 1.0)


def test_vectorized_fk_matches_pinocchio_on_random_configurations(panda):
    rng = np.random.default_rng(7)
    lo = np.array([j.lower for j in panda.joints])
    hi = np.array([j.upper for j in panda.joints])
    q = rng.uniform(lo, hi, (500, 7))
    for frame in ("panda_link3", "panda_hand_tcp"):
        c = K.chain(panda, PANDA_JOINTS, frame)
        want = K.base_from_frame_pinocchio(panda, PANDA_JOINTS, frame, q)
        np.testing.assert_allclose(K.base_from_frame(c, q), want, atol=1e-13)
        # batches of runs: (runs, steps, joints)
        np.testing.assert_allclose(
            K.base_from_frame(c, q.reshape(5, 100, 7)), want.reshape(5, 100, 4, 4), atol=1e-13
        )


def test_quaternions_match_pinocchio(panda):
    import pinocchio as pin

    q = np.random.default_rng(3).uniform(-2.5, 2.5, (300, 7))
    T = K.base_from_frame_pinocchio(panda, PANDA_JOINTS, "panda_hand", q)
    got = K.quaternions(T[:, :3, :3])
    for g, M in zip(got, T, strict=True):
        x, y, z, w = pin.Quaternion(M[:3, :3]).coeffs()
        want = np.array([w, x, y, z]) * (1 if w >= 0 else -1)
        np.testing.assert_allclose(g, want, atol=1e-12)


def test_jacobian_matches_finite_differences(panda):
    q = READY + 0.1
    J = K.jacobian(panda, PANDA_JOINTS, "panda_hand_tcp", q)
    c = K.chain(panda, PANDA_JOINTS, "panda_hand_tcp")
    h = 1e-6
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = h
        dp = (K.base_from_frame(c, q + dq)[:3, 3] - K.base_from_frame(c, q - dq)[:3, 3]) / (2 * h)
        np.testing.assert_allclose(J[:3, k], dp, atol=1e-8)


def test_path_length_of_a_known_polyline():
    p = np.array([[0, 0, 0], [3, 4, 0], [3, 4, 12]], dtype=float)
    assert path_length(p) == 17.0


def test_unknown_joint_lists_the_urdfs_joints(panda):
    with pytest.raises(DataError) as e:
        arm_for(panda, ("panda_joint1", "gripper"))
    assert str(e.value) == (
        "dimension 'gripper' is not a joint of robot 'panda' (its joints: "
        + ", ".join(PANDA_JOINTS)
        + ")"
    )
    with pytest.raises(DataError, match="frame 'flange' is not a link of robot 'panda'"):
        arm_for(panda, PANDA_JOINTS, frame="flange")


def test_bad_robot_specs(tmp_path, capfd):
    with pytest.raises(
        UsageError, match=r"robot 'nope.urdf': no such URDF file \(shipped robots: panda\)"
    ):
        load_robot(str(tmp_path / "nope.urdf").replace(str(tmp_path) + "/", ""))
    bad = tmp_path / "bad.urdf"
    bad.write_text(
        "<robot name='x'><joint name='j' type='revolute'><parent link='a'/></joint></robot>"
    )
    with pytest.raises(DataError) as e:
        load_robot(str(bad))
    assert str(e.value).endswith(
        "bad.urdf: not a URDF robot model (No link elements found in urdf file)"
    )
    assert capfd.readouterr().err == ""  # urdfdom's own stderr lines are captured, not shown
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(
        DataError, match=r"bad.urdf: not a URDF robot model \(no element found: line 1"
    ):
        load_robot(str(bad))


def test_acceleration_limits_from_moveit_yaml(tmp_path):
    import yaml

    path = tmp_path / "joint_limits.yaml"
    doc = {
        "joint_limits": {
            "yaw": {"has_acceleration_limits": True, "max_acceleration": 4.0},
            "shoulder": {"has_acceleration_limits": False, "max_acceleration": 1.0},
            "elbow": {"has_velocity_limits": True, "max_velocity": 2.0},
        }
    }
    path.write_text(yaml.safe_dump(doc))
    assert read_acceleration_limits(str(path)) == {"yaw": 4.0}
    assert read_acceleration_limits("panda")["panda_joint2"] == 7.5
    path.write_text(yaml.safe_dump({"joint_limits": {"yaw": {"max_acceleration": -1}}}))
    with pytest.raises(DataError, match="joint 'yaw': max_acceleration must be a positive number"):
        read_acceleration_limits(str(path))


def test_vectorized_fk_with_prismatic_and_oblique_axes_matches_pinocchio():
    urdf = """<robot name="odd">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/>
  <joint name="slide" type="prismatic">
    <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.1"/>
    <parent link="a"/><child link="b"/>
    <axis xyz="1 1 0.5"/>
    <limit lower="-0.5" upper="0.5" velocity="1" effort="1"/>
  </joint>
  <joint name="down" type="revolute">
    <origin xyz="0 0.4 0" rpy="0 0 0.7"/>
    <parent link="b"/><child link="c"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/>
  </joint>
  <joint name="tilt" type="revolute">
    <origin xyz="0.2 0 0.1" rpy="1.0 0.5 0"/>
    <parent link="c"/><child link="d"/>
    <axis xyz="-0.3 0.9 0.2"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/>
  </joint>
</robot>"""
    robot = robot_from_urdf(urdf, "odd.urdf")
    names = ("tilt", "slide", "down")  # not in tree order
    q = np.random.default_rng(5).uniform(-0.5, 0.5, (200, 3))
    want = K.base_from_frame_pinocchio(robot, names, "d", q)
    np.testing.assert_allclose(K.base_from_frame(K.chain(robot, names, "d"), q), want, atol=1e-13)
    # the slide moves d along its axis, in the base frame: the origin's rotation of it
    only_down = K.base_from_frame_pinocchio(robot, names, "d", q * [0, 0, 1])
    moved = want[:, :3, 3] - only_down[:, :3, 3]
    r, p, y = 0.3, -0.2, 0.1
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    u = Rz @ Ry @ Rx @ (np.array([1, 1, 0.5]) / 1.5)
    np.testing.assert_allclose(moved, q[:, [1]] * u, atol=1e-12)
