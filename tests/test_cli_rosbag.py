"""``dmpctl learn`` / ``inspect`` on ROS bags, through the one error boundary."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from bag_helpers import T0, arm_and_gripper, typestore, write_bag
from cli_helpers import SAMPLES, run

from dmpctl.io import read_demos

BAG = SAMPLES / "panda_bag"
FRAMES = (
    "panda_hand, panda_hand_tcp, panda_leftfinger, panda_link0, panda_link1, panda_link2, "
    "panda_link3, panda_link4, panda_link5, panda_link6, panda_link7, panda_link8, "
    "panda_rightfinger"
)


def learn_json(*args):
    r = run("learn", *args, "--json")
    assert r.exit_code == 0, r.stderr
    (stored,) = json.loads(r.stdout)["stored"]
    return stored, r


def test_one_command_gives_the_arms_joint_space_primitive(tmp_path):
    lib = tmp_path / "lib.h5"
    s, r = learn_json(BAG, "--name", "arm", "--library", lib)
    assert s["kind"] == "discrete" and s["dims"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert s["duration"] == pytest.approx(3.0) and s["rmse"] < 1e-4  # rad, the kernel error
    assert r.stderr.splitlines() == [
        f"Warning: {BAG}:/joint_states: 2 joint sets on one topic; reading panda_joint1, "
        "panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7 "
        "(301 messages, 100 Hz), not panda_finger_joint1, panda_finger_joint2 (91 messages, "
        "30 Hz) (select them with --joints)"
    ]
    roll = run("rollout", "arm", "--library", lib, "--dt", "0.01").stdout.splitlines()
    header = roll[0].split(",")
    rows = np.loadtxt(roll[1:], delimiter=",")
    (demo,) = read_demos(BAG)
    cols = [header.index(n) for n in demo.names]
    np.testing.assert_allclose(rows[:, cols], demo.y, rtol=0, atol=5e-4)


def test_one_command_gives_the_hands_cartesian_primitive(tmp_path):
    lib = tmp_path / "lib.h5"
    args = ("--frame", "panda_hand", "--base", "panda_link0", "--library", lib)
    s, _ = learn_json(BAG, "--name", "hand", *args)
    assert s["kind"] == "cartesian" and s["dims"] == ["x", "y", "z", "qw", "qx", "qy", "qz"]
    assert s["rmse"] < 1e-4  # m, the kernel error
    info = json.loads(run("inspect", "hand", "--library", lib, "--json").stdout)
    (src,) = info["provenance"]["sources"]
    assert src["frame"] == "panda_hand" and src["base"] == "panda_link0"


def test_the_hands_pose_is_the_tf_chain_composed(tmp_path):
    """The demo against the bag's own /tf and /tf_static, read by rosbags and composed by
    pytransform3d's TransformManager at every 10th stamp."""
    from pytransform3d.transform_manager import TransformManager
    from pytransform3d.transformations import pq_from_transform, transform_from_pq
    from rosbags.highlevel import AnyReader

    (demo,) = read_demos(BAG, frame="panda_hand", base="panda_link0")
    by_time: dict[int, dict] = {}
    static = {}
    with AnyReader([BAG]) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic not in ("/tf", "/tf_static"):
                continue
            for t in reader.deserialize(raw, conn.msgtype).transforms:
                tr, q = t.transform.translation, t.transform.rotation
                pq = np.array([tr.x, tr.y, tr.z, q.w, q.x, q.y, q.z])
                ns = t.header.stamp.sec * 10**9 + t.header.stamp.nanosec
                key = (t.header.frame_id, t.child_frame_id)
                (static if conn.topic == "/tf_static" else by_time.setdefault(ns, {}))[key] = pq
    for k in range(0, demo.n_steps, 10):
        ns = demo.meta["t0_ns"] + round(demo.t[k] * 1e9)
        tm = TransformManager()
        for (parent, child), pq in {**static, **by_time[ns]}.items():
            tm.add_transform(child, parent, transform_from_pq(pq))
        want = pq_from_transform(tm.get_transform("panda_hand", "panda_link0"))
        np.testing.assert_allclose(demo.y[k, :3], want[:3], rtol=0, atol=1e-9)
        assert abs(abs(np.dot(demo.y[k, 3:], want[3:])) - 1) < 1e-9


def test_learn_each_takes_bag_folders(tmp_path):
    lib = tmp_path / "lib.h5"
    shutil.copytree(BAG, tmp_path / "reach_a")
    shutil.copytree(BAG, tmp_path / "reach_b")
    args = ("--each", tmp_path / "reach_a", tmp_path / "reach_b", "--joints", "panda_joint1")
    r = run("learn", *args, "--library", lib)
    assert r.exit_code == 0, r.stderr
    assert [line.split(":")[0] for line in r.stderr.splitlines()] == [
        "stored reach_a",
        "stored reach_b",
    ]


def test_inspect_a_bag_folder():
    r = run("inspect", BAG)
    assert r.exit_code == 0, r.stderr
    lines = r.stdout.splitlines()
    assert "format:         rosbag2" in lines and "storage:        mcap" in lines
    assert "duration_s:     3" in lines
    assert (
        "  joint set panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, "
        "panda_joint6, panda_joint7: 301 messages, 100 Hz"
    ) in lines
    assert "  joint set panda_finger_joint1, panda_finger_joint2: 91 messages, 30 Hz" in lines
    assert "tf panda_link0 -> panda_link1: dynamic, 100 Hz, 301 transforms (/tf)" in lines
    assert "tf panda_link8 -> panda_hand: static, 1 transforms (/tf_static)" in lines
    assert json.loads(run("inspect", BAG, "--json").stdout)["storage"] == "mcap"


def test_a_broken_chain(tmp_path):
    lib = tmp_path / "lib.h5"
    r = run(
        "learn", BAG, "--name", "x", "--frame", "tcp", "--base", "panda_link0", "--library", lib
    )
    assert r.exit_code == 1
    assert r.stderr == f"Error: {BAG}: no path from panda_link0 to tcp; frames: {FRAMES}\n"
    assert not lib.exists()


def test_a_bag_with_no_readable_topic(tmp_path):
    ts = typestore()
    bag = write_bag(
        tmp_path / "chat",
        [("/chatter", "std_msgs/msg/String", T0, ts.types["std_msgs/msg/String"](data="x"))],
    )
    r = run("learn", bag, "--name", "x", "--library", tmp_path / "lib.h5")
    assert r.exit_code == 1 and r.stderr.startswith(f"Error: {bag}: no topic of a readable type")
    assert r.stderr.endswith("; topics: /chatter (std_msgs/msg/String)\n")


def test_a_joint_with_a_gap(tmp_path):
    msgs, grip_ns = arm_and_gripper(typestore(), gripper_gap=(0.8, 1.3))[::2]
    bag = write_bag(tmp_path / "gap", msgs)
    r = run(
        "learn",
        bag,
        "--name",
        "x",
        "--joints",
        "panda_joint1,panda_finger_joint1",
        "--library",
        tmp_path / "lib.h5",
    )
    assert r.exit_code == 1
    before = (grip_ns[(grip_ns - T0) / 1e9 < 0.8][-1] - T0) / 1e9
    after = (grip_ns[(grip_ns - T0) / 1e9 > 1.3][0] - T0) / 1e9
    assert r.stderr == (
        f"Error: {bag}:/joint_states: joint 'panda_finger_joint1' has no samples from "
        f"t = {before:.3f} s to t = {after:.3f} s, where the other selected joints have\n"
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--base", "panda_link0"], "--base goes with --frame (the TF frame whose pose is read)"),
        (
            ["--frame", "panda_hand", "--joints", "panda_joint1"],
            "give --joints or --frame, not both",
        ),
    ],
)
def test_bad_usage(tmp_path, args, message):
    r = run("learn", BAG, "--name", "x", *args, "--library", tmp_path / "lib.h5")
    assert r.exit_code == 2 and r.stderr == f"Error: {message}\n"


def test_a_path_is_always_a_path(tmp_path):
    lib = tmp_path / "lib.h5"
    r = run("inspect", tmp_path / "nosuch", "--library", lib)
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {tmp_path / 'nosuch'}: no such file or folder, and not a library name (invalid "
        f"name '{tmp_path / 'nosuch'}': names are 1-128 characters of letters, digits, '_', '-' "
        "and '.', not starting with '.')\n"
    )
    learn_json(BAG, "--name", "arm", "--joints", "panda_joint1", "--library", lib)
    r = run("inspect", "arn", "--library", lib)
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: arn: no such file or folder, and no primitive named 'arn' in {lib} "
        "(did you mean 'arm'?)\n"
    )
    (tmp_path / "arm").mkdir()  # a folder of that name is read as a folder
    r = run("inspect", tmp_path / "arm", "--library", lib)
    assert r.exit_code == 1
    assert r.stderr == f"Error: {tmp_path / 'arm'}: is a folder, not a file\n"
    r = run("learn", tmp_path / "nosuch", "--name", "y", "--library", lib)
    assert r.exit_code == 1 and r.stderr == f"Error: {tmp_path / 'nosuch'}: no such file\n"


def test_the_readme_table_rows_on_sample_data_run(tmp_path, monkeypatch):
    """Every row of the README's input table whose example reads sample_data/ runs and gives
    the kind the row names."""
    import re

    from cli_helpers import REPO

    monkeypatch.chdir(REPO)  # the commands name sample_data/ from the repository root
    text = (REPO / "README.md").read_text()
    start = text.index("## Readable inputs")
    section = text[start : text.index("\n## ", start)]
    rows = [r for r in section.splitlines() if r.startswith("|") and "dmpctl learn sample_" in r]
    assert len(rows) >= 7
    for k, row in enumerate(rows):
        cells = [c.strip() for c in row.strip("|").split("|")]
        command = re.fullmatch(r"`dmpctl (learn .*)`", cells[-1])[1].split()
        args = [*command[1:], "--library", tmp_path / f"{k}.h5", "--json"]
        r = run("learn", *args)
        assert r.exit_code == 0, (row, r.stderr)
        (stored,) = json.loads(r.stdout)["stored"]
        want = "cartesian" if cells[3].startswith("Cartesian") else "discrete"
        assert stored["kind"] == want, row
