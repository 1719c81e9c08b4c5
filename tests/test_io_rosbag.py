"""ROS bags written by rosbags' writers: folders (mcap, sqlite3, split, compressed), a lone
.db3, a ROS 1 .bag; and the shipped sample bag."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from bag_helpers import (
    ARM,
    JS,
    T0,
    S,
    arm_positions,
    joint_state,
    typestore,
    write_bag,
    write_ros1_bag,
    write_split_bag,
)
from mcap_helpers import exact

from dmpctl.errors import DataError
from dmpctl.io import inspect_file, read_demos

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"


def arm_messages(ts, n=150, t0=T0):
    ns = t0 + 10_000_000 * np.arange(n)
    q = arm_positions((ns - t0) / S)
    msgs = [
        ("/joint_states", JS, int(t), joint_state(ts, int(t), ARM, qk))
        for t, qk in zip(ns, q, strict=True)
    ]
    return msgs, ns, q


def check_arm(demo, ns, q):
    assert demo.names == ARM
    np.testing.assert_array_equal(demo.y, q)  # float64 through CDR: bit for bit
    np.testing.assert_array_equal(demo.t, (ns - ns[0]) / 1e9)
    assert demo.meta["t0_ns"] == int(ns[0]) and demo.meta["kind"] == "joint"


def written_and_read(path, **kw):
    """A bag of arm_messages by rosbags' writer, read back exactly: (bag, demo)."""
    msgs, ns, q = arm_messages(typestore())
    bag = write_bag(path, msgs, **kw)
    (d,) = read_demos(bag)
    check_arm(d, ns, q)
    return bag, d


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_bag_folder_and_its_lone_db3(tmp_path, storage):
    bag, d = written_and_read(tmp_path / "run1", storage=storage)
    assert d.meta["format"] == "rosbag2" and d.meta["storage"] == storage
    assert d.meta["topic"] == "/joint_states" and d.source == f"{bag}:/joint_states"
    if storage == "sqlite3":
        (db3,) = Path(bag).glob("*.db3")
        (alone,) = read_demos(db3)
        np.testing.assert_array_equal(alone.y, d.y)
        np.testing.assert_array_equal(alone.t, d.t)
        assert alone.meta["storage"] == "sqlite3"


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_bag_split_into_two_files_reads_as_one(tmp_path, storage):
    msgs, ns, q = arm_messages(typestore())
    bag = write_split_bag(tmp_path / "split", msgs, at=60, storage=storage)
    assert len([p for p in Path(bag).iterdir() if p.name != "metadata.yaml"]) == 2
    (d,) = read_demos(bag)
    check_arm(d, ns, q)
    info = inspect_file(bag)
    assert info["files"] == [f"split_0.{'mcap' if storage == 'mcap' else 'db3'}"] + [
        f"split_1.{'mcap' if storage == 'mcap' else 'db3'}"
    ]
    assert info["topics"][0]["messages"] == 150


@pytest.mark.parametrize("mode", ["file", "message"])
def test_a_compressed_bag(tmp_path, mode):
    bag, _ = written_and_read(tmp_path / "zstd", compression=mode)
    assert inspect_file(bag)["compression"] == f"zstd ({mode})"


def test_a_ros1_bag(tmp_path):
    ts = typestore(ros1=True)
    msgs, ns, q = arm_messages(ts)
    bag = write_ros1_bag(tmp_path / "arm.bag", msgs)
    (d,) = read_demos(bag)
    check_arm(d, ns, q)
    assert d.meta["format"] == "rosbag1" and d.meta["message_encoding"] == "ros1"


def test_two_demonstrations_in_one_bag_split_at_the_gap(tmp_path):
    ts = typestore()
    a, ns_a, q_a = arm_messages(ts, n=80)
    b, ns_b, q_b = arm_messages(ts, n=90, t0=T0 + 5 * S)
    first, second = read_demos(write_bag(tmp_path / "two", a + b))
    check_arm(first, ns_a, q_a)
    check_arm(second, ns_b, q_b)


def test_inspect_a_bag_folder(tmp_path):
    ts = typestore()
    msgs, ns, _ = arm_messages(ts)
    chatter = ts.types["std_msgs/msg/String"](data="hi")
    msgs.append(("/chatter", "std_msgs/msg/String", T0 + 5_000_000, chatter))
    bag = write_bag(tmp_path / "b", sorted(msgs, key=lambda m: m[2]))
    info = inspect_file(bag)
    assert info["format"] == "rosbag2" and info["storage"] == "mcap"
    assert info["messages"] == 151 and info["duration_s"] == pytest.approx(1.49, abs=1e-12)
    chat, joints = info["topics"]
    assert chat["topic"] == "/chatter" and chat["readable"] is False and chat["messages"] == 1
    assert joints["type"] == JS and joints["messages"] == 150 and joints["kind"] == "joint"
    assert joints["rate_hz"] == pytest.approx(100.0, rel=1e-12)
    assert joints["joints"] == list(ARM) and "joint_sets" not in joints
    assert "tf" not in info


def test_a_bag_with_no_readable_topic(tmp_path):
    ts = typestore()
    msg = ts.types["std_msgs/msg/String"](data="hello")
    bag = write_bag(tmp_path / "chat", [("/chatter", "std_msgs/msg/String", T0, msg)])
    with pytest.raises(DataError, match=r"^" + str(bag) + r": no topic of a readable type \("):
        read_demos(bag)
    with pytest.raises(DataError, match=r"; topics: /chatter \(std_msgs/msg/String\)$"):
        read_demos(bag)


def test_a_folder_that_is_not_a_bag(tmp_path):
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "run.mcap").write_bytes(b"")
    with pytest.raises(
        DataError,
        match=exact(f"{tmp_path / 'notes'}: a folder without metadata.yaml is not a rosbag2 bag"),
    ):
        read_demos(tmp_path / "notes")


def test_a_bag_whose_storage_file_is_missing(tmp_path):
    msgs, _, _ = arm_messages(typestore())
    bag = write_bag(tmp_path / "gone", msgs)
    os.remove(Path(bag) / "gone.mcap")
    with pytest.raises(
        DataError, match=exact(f"{bag}: gone.mcap, listed in metadata.yaml, is missing")
    ):
        read_demos(bag)


def test_the_sample_bag_is_what_make_bag_writes(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "dont_write_bytecode", True)  # no __pycache__ in sample_data/
    spec = importlib.util.spec_from_file_location("make_bag", SAMPLES / "make_bag.py")
    make_bag = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_bag)
    make_bag.write(tmp_path / "panda_bag")
    for name in ("metadata.yaml", "panda_bag.mcap"):
        assert (tmp_path / "panda_bag" / name).read_bytes() == (
            SAMPLES / "panda_bag" / name
        ).read_bytes()
    assert (SAMPLES / "panda_bag" / "panda_bag.mcap").stat().st_size < 400_000


def test_the_sample_bag_holds_an_arm_a_gripper_and_a_tf_tree():
    bag = SAMPLES / "panda_bag"
    info = inspect_file(bag)
    (js,) = [t for t in info["topics"] if t["topic"] == "/joint_states"]
    assert [(s["joints"], s["messages"]) for s in js["joint_sets"]] == [
        (list(ARM), 301),
        (["panda_finger_joint1", "panda_finger_joint2"], 91),
    ]
    assert [s["rate_hz"] for s in js["joint_sets"]] == pytest.approx([100.0, 30.0], rel=1e-6)
    links = {(lk["parent"], lk["child"]): lk for lk in info["tf"]}
    assert len(links) == 12 and links[("panda_link8", "panda_hand")]["static"] is True
    assert links[("panda_link0", "panda_link1")]["rate_hz"] == pytest.approx(100.0)


def test_pose_stamped_in_a_bag(tmp_path):
    ts = typestore()
    T = ts.types
    ns = T0 + 10_000_000 * np.arange(50)
    want = np.column_stack([np.linspace(0, 1, 50), np.zeros(50), np.ones(50)])
    msgs = []
    for t, p in zip(ns, want, strict=True):
        stamp = T["builtin_interfaces/msg/Time"](sec=int(t) // S, nanosec=int(t) % S)
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=1.0, z=0.0, w=0.0),
        )
        msg = T["geometry_msgs/msg/PoseStamped"](
            header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="base"), pose=pose
        )
        msgs.append(("/ee", "geometry_msgs/msg/PoseStamped", int(t), msg))
    (d,) = read_demos(write_bag(tmp_path / "pose", msgs, storage="sqlite3"))
    assert d.names == ("x", "y", "z", "qw", "qx", "qy", "qz") and d.meta["kind"] == "pose"
    np.testing.assert_array_equal(d.y[:, :3], want)
    np.testing.assert_array_equal(d.y[:, 3:], np.tile([0.0, 0.0, 1.0, 0.0], (50, 1)))


def test_a_sqlite3_bag_without_message_definitions(tmp_path):
    """ROS 2 Humble's sqlite3 storage keeps no message definitions: the standard types'
    definitions of rosbags' Humble type store decode it."""
    import sqlite3

    msgs, ns, q = arm_messages(typestore())
    bag = write_bag(tmp_path / "humble", msgs, storage="sqlite3")
    (db3,) = Path(bag).glob("*.db3")
    with sqlite3.connect(db3) as db:
        db.execute("DELETE FROM message_definitions")
    (d,) = read_demos(bag)
    check_arm(d, ns, q)
