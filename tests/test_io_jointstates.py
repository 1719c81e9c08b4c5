"""One /joint_states topic, two publishers (arm at 100 Hz, gripper at 30 Hz): merged by name."""

from __future__ import annotations

import numpy as np
import pytest
from bag_helpers import (
    ARM,
    FINGERS,
    T0,
    S,
    arm_and_gripper,
    arm_positions,
    finger_positions,
    typestore,
    write_bag,
)
from mcap_helpers import exact, ros2_file

from dmpctl.errors import DataError
from dmpctl.io import inspect_file, read_demos
from dmpctl.io.common import DataWarning


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    msgs, arm_ns, grip_ns = arm_and_gripper(typestore())
    return write_bag(tmp_path_factory.mktemp("js") / "shared", msgs), arm_ns, grip_ns


def test_without_joints_the_most_frequent_set_is_read_and_the_others_named(shared):
    bag, arm_ns, _ = shared
    with pytest.warns(DataWarning) as w:
        (d,) = read_demos(bag)
    assert [str(x.message) for x in w] == [
        f"{bag}:/joint_states: 2 joint sets on one topic; reading {', '.join(ARM)} "
        "(201 messages, 100 Hz), not panda_finger_joint1, panda_finger_joint2 (61 messages, "
        "30 Hz) (select them with joints)"
    ]
    assert d.names == ARM
    np.testing.assert_array_equal(d.y, arm_positions((arm_ns - T0) / S))
    np.testing.assert_array_equal(d.t, (arm_ns - T0) / 1e9)


def test_joints_of_one_publisher_are_not_interpolated(shared):
    bag, _, grip_ns = shared
    (d,) = read_demos(bag, joints=list(FINGERS))
    np.testing.assert_array_equal(d.y, finger_positions((grip_ns - T0) / S))
    np.testing.assert_array_equal(d.t, (grip_ns - grip_ns[0]) / 1e9)


def test_joints_of_both_publishers_on_the_fastest_ones_stamps(shared):
    bag, arm_ns, grip_ns = shared
    joints = ["panda_joint2", "panda_finger_joint1", "panda_joint7"]
    (d,) = read_demos(bag, joints=joints)
    assert d.names == tuple(joints)
    # inside the time both cover: the arm's stamps from the gripper's first to its last
    base = arm_ns[(arm_ns >= grip_ns[0]) & (arm_ns <= grip_ns[-1])]
    np.testing.assert_array_equal(d.t, (base - base[0]) / 1e9)
    assert d.meta["t0_ns"] == int(base[0])
    arm = arm_positions((base - T0) / S)
    np.testing.assert_allclose(d.y[:, 0], arm[:, 1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.y[:, 2], arm[:, 6], rtol=0, atol=1e-15)
    finger = np.interp(base - T0, grip_ns - T0, finger_positions((grip_ns - T0) / S)[:, 0])
    np.testing.assert_allclose(d.y[:, 1], finger, rtol=0, atol=1e-15)


def test_dt_puts_the_joints_on_a_uniform_grid(shared):
    bag, arm_ns, grip_ns = shared
    (d,) = read_demos(bag, joints=["panda_joint1", "panda_finger_joint2"], dt=0.02)
    # the grid spans the time both publishers cover
    lo, hi = max(int(arm_ns[0]), int(grip_ns[0])), min(int(arm_ns[-1]), int(grip_ns[-1]))
    grid = lo + 20_000_000 * np.arange((hi - lo) // 20_000_000 + 1)
    np.testing.assert_array_equal(d.t, (grid - lo) / 1e9)
    want = np.interp(grid - T0, arm_ns - T0, arm_positions((arm_ns - T0) / S)[:, 0])
    np.testing.assert_allclose(d.y[:, 0], want, rtol=0, atol=1e-15)


def test_a_joint_missing_for_part_of_the_time_is_an_error(tmp_path):
    msgs, _, grip_ns = arm_and_gripper(typestore(), gripper_gap=(0.8, 1.3))
    bag = write_bag(tmp_path / "gap", msgs)
    before = grip_ns[(grip_ns - T0) / S < 0.8][-1]
    after = grip_ns[(grip_ns - T0) / S > 1.3][0]
    with pytest.raises(
        DataError,
        match=exact(
            f"{bag}:/joint_states: joint 'panda_finger_joint1' has no samples from "
            f"t = {(before - T0) / 1e9:.3f} s to t = {(after - T0) / 1e9:.3f} s, where the "
            "other selected joints have"
        ),
    ):
        read_demos(bag, joints=["panda_joint1", "panda_finger_joint1"])
    (d,) = read_demos(bag, joints=["panda_joint1"])  # the arm alone is complete
    assert d.n_steps == 201


def test_a_joint_no_message_carries(shared):
    bag, _, _ = shared
    with pytest.raises(
        DataError,
        match=r": no joint 'elbow' \(messages have: panda_joint1, .*, panda_finger_joint2\)$",
    ):
        read_demos(bag, joints=["panda_joint1", "elbow"])


def test_the_same_merge_for_an_mcap_file(tmp_path):
    """The MCAP reader runs the same pipeline (one writer per publisher, mcap-ros2-support)."""
    arm_ns = S + 10_000_000 * np.arange(101)
    grip_ns = S + np.round(np.arange(31) * S / 30).astype(np.int64)
    msgs = [(int(t), int(t), ["a1", "a2"], [t / S, 2 * t / S]) for t in arm_ns]
    msgs += [(int(t), int(t), ["g"], [np.sin(t / S)]) for t in grip_ns]
    path = ros2_file(tmp_path / "js.mcap", sorted(msgs))
    (d,) = read_demos(path, joints=["g", "a2"])
    np.testing.assert_array_equal(d.t, (arm_ns - S) / 1e9)
    g = np.interp(arm_ns - S, grip_ns - S, np.sin(grip_ns / S))
    np.testing.assert_allclose(d.y[:, 0], g, rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.y[:, 1], 2 * arm_ns / S, rtol=0, atol=1e-12)
    sets = inspect_file(path)["topics"][0]["joint_sets"]
    assert [(s["joints"], s["messages"]) for s in sets] == [(["a1", "a2"], 101), (["g"], 31)]
    assert [s["rate_hz"] for s in sets] == pytest.approx([100.0, 30.0], rel=1e-6)


def test_inspect_shows_each_joint_set_with_its_rate(shared):
    bag, _, _ = shared
    (js,) = inspect_file(bag)["topics"]
    assert js["joints"] == list(ARM)
    assert [(s["joints"], s["messages"]) for s in js["joint_sets"]] == [
        (list(ARM), 201),
        (list(FINGERS), 61),
    ]
    assert js["joint_sets"][0]["rate_hz"] == pytest.approx(100.0, rel=1e-12)
    assert js["joint_sets"][1]["rate_hz"] == pytest.approx(30.0, rel=1e-6)
