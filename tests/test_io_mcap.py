"""MCAP demonstrations: ROS 2 CDR, protobuf and JSON messages; time, splitting, dedupe."""

from __future__ import annotations

import math
import re
import struct

import numpy as np
import pytest
from mcap_helpers import (  # noqa: F401,E501
    J3,
    S,
    _stamp,
    exact,
    expected,
    joint_messages,
    json_file,
    raw_file,
    ros2_file,
)

from dmpctl.errors import DataError, UsageError
from dmpctl.io import read_demos
from dmpctl.io.common import DataWarning
from dmpctl.io.writers import JOINT_STATE_MSGDEF, POSE_STAMPED_MSGDEF

# --- JointState ------------------------------------------------------------------------------


def test_joint_state_order_is_taken_from_names(tmp_path):
    p = ros2_file(
        tmp_path / "a.mcap", joint_messages(shuffle=lambda k: [(k + i) % 3 for i in range(3)])
    )
    (d,) = read_demos(p)
    assert d.names == J3
    np.testing.assert_array_equal(d.y, expected())
    np.testing.assert_array_equal(d.t, np.arange(10) * 0.01)
    assert d.source == f"{p}:/joint_states"
    m = d.meta
    assert m["kind"] == "joint" and m["topic"] == "/joint_states"
    assert m["message_type"] == "sensor_msgs/msg/JointState"
    assert m["time_source"] == "header" and m["t0_ns"] == S
    assert m["joints"] == list(J3) and len(m["sha256"]) == 64


def test_joint_selection(tmp_path):
    p = ros2_file(tmp_path / "a.mcap", joint_messages())
    (d,) = read_demos(p, joints=["j3", "j1"])
    assert d.names == ("j3", "j1")
    np.testing.assert_array_equal(d.y, expected()[:, [2, 0]])
    (d,) = read_demos(p, joints="j2")
    np.testing.assert_array_equal(d.y[:, 0], expected()[:, 1])


def test_many_layouts_one_by_one(tmp_path):
    rng = np.random.default_rng(0)
    names = tuple(f"joint{i}" for i in range(7))
    perms = [rng.permutation(7) for _ in range(200)]
    p = ros2_file(tmp_path / "a.mcap", joint_messages(200, names, shuffle=lambda k: perms[k]))
    (d,) = read_demos(p, joints=names)
    np.testing.assert_array_equal(d.y, expected(200, 7))


def test_bulk_and_generic_decoders_agree(tmp_path, monkeypatch):
    import dmpctl.io.msgdecode as md

    msgs = joint_messages(50, shuffle=lambda k: [2, 0, 1] if k % 7 == 3 else [0, 1, 2])
    p = ros2_file(tmp_path / "a.mcap", msgs)
    (fast,) = read_demos(p)
    monkeypatch.setattr(md, "is_standard_definition", lambda kind, text: False)
    (slow,) = read_demos(p)
    np.testing.assert_array_equal(fast.y, slow.y)
    np.testing.assert_array_equal(fast.t, slow.t)


def _cdr_be_joint_state(stamp: int, names, pos) -> bytes:
    """A big-endian CDR JointState, built by hand (mcap-ros2 only writes little-endian)."""
    out = bytearray(b"\x00\x00\x00\x00")

    def align(n):
        out.extend(b"\x00" * ((-(len(out) - 4)) % n))

    def string(s):
        align(4)
        b = s.encode() + b"\x00"
        out.extend(struct.pack(">I", len(b)) + b)

    out.extend(struct.pack(">iI", stamp // S, stamp % S))
    string("base")
    align(4)
    out.extend(struct.pack(">I", len(names)))
    for n in names:
        string(n)
    for arr in (pos, [], []):
        align(4)
        out.extend(struct.pack(">I", len(arr)))
        if arr:
            align(8)
            out.extend(struct.pack(f">{len(arr)}d", *arr))
    return bytes(out)


def test_big_endian_cdr(tmp_path, monkeypatch):
    import dmpctl.io.msgdecode as md

    msgs = [
        (0, S + k * 10**7, _cdr_be_joint_state(S + k * 10**7, ["b", "a"], [k, -k]))
        for k in range(6)
    ]
    ch = [("/js", "sensor_msgs/msg/JointState", "ros2msg", "cdr", JOINT_STATE_MSGDEF.encode())]
    p = raw_file(tmp_path / "be.mcap", ch, msgs)
    (d,) = read_demos(p, joints=["a", "b"])
    np.testing.assert_array_equal(d.y, np.column_stack([-np.arange(6), np.arange(6)]))
    monkeypatch.setattr(md, "is_standard_definition", lambda kind, text: False)
    (g,) = read_demos(p, joints=["a", "b"])
    np.testing.assert_array_equal(g.y, d.y)


def test_a_message_of_another_joint_set_is_left_out_with_a_warning(tmp_path):
    msgs = joint_messages(10)
    msgs[3] = (msgs[3][0], msgs[3][1], ["j1", "j2"], [1.0, 2.0])
    p = ros2_file(tmp_path / "a.mcap", msgs)
    with pytest.warns(DataWarning) as w:
        (d,) = read_demos(p)
    assert str(w[0].message) == (
        f"{p}:/joint_states: 2 joint sets on one topic; reading j1, j2, j3 (9 messages, "
        "88.9 Hz), not j1, j2 (1 messages, -) (select them with joints)"
    )
    np.testing.assert_array_equal(d.y, np.delete(expected(10), 3, axis=0))
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:/joint_states: message at t = 0.000 s (log time 1.000000000): "
            "no joint 'elbow' (messages have: j1, j2, j3)"
        ),
    ):
        read_demos(p, joints=["j1", "elbow"])


def test_fewer_positions_than_names(tmp_path):
    msgs = joint_messages(10)
    msgs[2] = (msgs[2][0], msgs[2][1], list(J3), [1.0])
    p = ros2_file(tmp_path / "a.mcap", msgs)
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:/joint_states: message at t = 0.020 s (log time 1.020000000): "
            "3 joint names but 1 positions"
        ),
    ):
        read_demos(p)


def test_nan_position(tmp_path):
    msgs = joint_messages(10)
    msgs[4] = (msgs[4][0], msgs[4][1], list(J3), [1.0, float("nan"), 2.0])
    p = ros2_file(tmp_path / "a.mcap", msgs)
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:/joint_states: message at t = 0.040 s (log time 1.040000000): "
            "a value is NaN or inf"
        ),
    ):
        read_demos(p)


# --- time ------------------------------------------------------------------------------------


def test_header_versus_log_time_and_sorting(tmp_path):
    # log times arrive late and out of order; header stamps are the truth
    msgs = [(S + k * 10**7, 5 * S + (9 - k) * 10**6, J3, [k, k, k]) for k in range(10)]
    p = ros2_file(tmp_path / "a.mcap", msgs)
    (d,) = read_demos(p)
    np.testing.assert_array_equal(d.y[:, 0], np.arange(10))
    assert d.meta["time_source"] == "header"
    (d,) = read_demos(p, time_source="log")
    np.testing.assert_array_equal(d.y[:, 0], np.arange(10)[::-1])  # sorted by log time
    np.testing.assert_allclose(d.t, np.arange(10) * 0.001)
    assert d.meta["time_source"] == "log" and d.meta["t0_ns"] == 5 * S


def test_zero_stamps_fall_back_to_log_time(tmp_path):
    msgs = [(0, S + k * 10**7, J3, [k, k, k]) for k in range(6)]
    (d,) = read_demos(ros2_file(tmp_path / "a.mcap", msgs))
    assert d.meta["time_source"] == "log"
    np.testing.assert_allclose(d.t, np.arange(6) * 0.01)


def test_split_at_gaps(tmp_path):
    msgs = joint_messages(10) + joint_messages(7, t0=S + 90_000_000 + 2 * S)
    p = ros2_file(tmp_path / "a.mcap", msgs)
    a, b = read_demos(p)
    assert (a.n_steps, b.n_steps) == (10, 7)
    assert b.source == f"{p}:/joint_states (segment 2 of 2)"
    assert b.meta["t0_ns"] == 3 * S + 90_000_000 and b.meta["segment"] == 2
    assert b.t[0] == 0
    assert len(read_demos(p, split_gap=5.0)) == 1
    assert len(read_demos(p, split_gap=math.inf)) == 1
    with pytest.raises(UsageError, match="split gap must be positive, got 0"):
        read_demos(p, split_gap=0)


def test_split_segment_too_short(tmp_path):
    p = ros2_file(tmp_path / "a.mcap", joint_messages(10) + joint_messages(2, t0=5 * S))
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:/joint_states (segment 2 of 2): 2 messages between gaps over 1 s; "
            "at least 5 are needed (a larger split_gap joins segments)"
        ),
    ):
        read_demos(p)


def test_repeated_timestamps(tmp_path):
    msgs = joint_messages(8)
    msgs.insert(4, (msgs[3][0], msgs[3][1] + 1, J3, [99, 99, 99]))
    p = ros2_file(tmp_path / "a.mcap", msgs)
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:/joint_states: repeated timestamp: two messages at header time 1.030000000 s "
            "(dedupe=True keeps the first)"
        ),
    ):
        read_demos(p)
    (d,) = read_demos(p, dedupe=True)
    np.testing.assert_array_equal(d.y, expected(8))
    assert d.meta["dropped_repeats"] == 1


def test_too_few_messages(tmp_path):
    p = ros2_file(tmp_path / "a.mcap", joint_messages(3))
    with pytest.raises(
        DataError,
        match=exact(f"{p}:/joint_states: demonstration has 3 samples; at least 5 are needed"),
    ):
        read_demos(p)


# --- poses, protobuf, JSON ----------------------------------------------------------------------


def test_pose_stamped_with_frame_and_log_time(tmp_path):
    from mcap_ros2.writer import Writer

    p = str(tmp_path / "pose.mcap")
    with open(p, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED_MSGDEF)
        for k in range(6):
            msg = {
                "header": {"stamp": _stamp(2 * S + k * 10**7), "frame_id": "world" * k},
                "pose": {
                    "position": {"x": k, "y": 2 * k, "z": 3 * k},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.6, "w": 0.8},
                },
            }
            w.write_message("/pose", schema, msg, log_time=S + k * 10**6)
        w.finish()
    (d,) = read_demos(p)
    assert d.names == ("x", "y", "z", "qw", "qx", "qy", "qz")
    assert d.units == ("m", "m", "m", "", "", "", "")
    assert d.meta["kind"] == "pose"
    np.testing.assert_array_equal(d.y[:, :3], np.arange(6)[:, None] * [1, 2, 3])
    np.testing.assert_array_equal(d.y[:, 3:], np.tile([0.8, 0, 0, 0.6], (6, 1)))
    np.testing.assert_allclose(d.t, np.arange(6) * 0.01)


def test_protobuf_pose_in_frame_and_joint_states(tmp_path):
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from mcap_protobuf.writer import Writer

    p = str(tmp_path / "fox.mcap")
    with open(p, "wb") as f:
        w = Writer(f)
        for k in range(6):
            m = PoseInFrame(frame_id="map")
            m.timestamp.seconds, m.timestamp.nanos = 7, k * 10**7
            m.pose.position.x = k
            m.pose.orientation.w = 1.0
            w.write_message("/pose", m, log_time=S + k, publish_time=S + k)
            js = JointStates()
            js.timestamp.seconds, js.timestamp.nanos = 8, k * 10**7
            for name in ["b", "a"] if k % 2 else ["a", "b"]:
                js.joints.add(name=name, position=k if name == "a" else -k)
            w.write_message("/joints", js, log_time=S + k, publish_time=S + k)
        w.finish()
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}: 2 readable topics, choose one with topic: /joints (foxglove.JointStates), "
            "/pose (foxglove.PoseInFrame)"
        ),
    ):
        read_demos(p)
    (pose,) = read_demos(p, topic="/pose")
    np.testing.assert_array_equal(pose.y[:, 0], np.arange(6))
    assert pose.meta["message_encoding"] == "protobuf" and pose.meta["t0_ns"] == 7 * S
    (j,) = read_demos(p, topic="joints")  # the leading slash may be left out
    assert j.names == ("a", "b")
    np.testing.assert_array_equal(j.y, np.column_stack([np.arange(6), -np.arange(6)]))


def test_fresh_decoder_factories_per_file(tmp_path):
    # both files give schema id 1 to a different type: a shared factory would mix them up
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from mcap_protobuf.writer import Writer

    paths = []
    for kind in ("pose", "joint"):
        p = str(tmp_path / f"{kind}.mcap")
        with open(p, "wb") as f:
            w = Writer(f)
            for k in range(5):
                if kind == "pose":
                    m = PoseInFrame()
                    m.pose.position.y = k
                    m.pose.orientation.w = 1
                else:
                    m = JointStates()
                    m.joints.add(name="q", position=2 * k)
                w.write_message("/x", m, log_time=S + k * 10**7, publish_time=0)
            w.finish()
        paths.append(p)
    (pose,) = read_demos(paths[0])
    (joint,) = read_demos(paths[1])
    np.testing.assert_array_equal(pose.y[:, 1], np.arange(5))
    np.testing.assert_array_equal(joint.y[:, 0], 2 * np.arange(5))
    assert pose.meta["time_source"] == "log"  # no timestamp set: log time


def test_protobuf_joint_without_position(tmp_path):
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
    from mcap_protobuf.writer import Writer

    p = str(tmp_path / "j.mcap")
    with open(p, "wb") as f:
        w = Writer(f)
        for k in range(5):
            m = JointStates()
            j = m.joints.add(name="q")
            if k != 2:
                j.position = k
            w.write_message("/j", m, log_time=S + k * 10**7, publish_time=0)
        w.finish()
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:/j: message at t = 0.020 s (log time 1.020000000): "
            "not a joint state (ValueError: joint 'q' has no position)"
        ),
    ):
        read_demos(p)


def test_json_joint_state_shapes(tmp_path):
    ros = [
        {
            "header": {"stamp": {"sec": 3, "nanosec": k * 10**7}},
            "name": ["b", "a"],
            "position": [k, -k],
        }
        for k in range(6)
    ]
    (d,) = read_demos(json_file(tmp_path / "ros.mcap", "sensor_msgs/msg/JointState", ros))
    assert d.names == ("b", "a") and d.meta["t0_ns"] == 3 * S
    np.testing.assert_array_equal(d.y[:, 1], -np.arange(6))
    fox = [
        {"timestamp": {"sec": 4, "nsec": k * 10**7}, "joints": [{"name": "a", "position": k}]}
        for k in range(6)
    ]
    (d,) = read_demos(json_file(tmp_path / "fox.mcap", "foxglove.JointStates", fox))
    assert d.names == ("a",) and d.meta["message_encoding"] == "json"
    assert d.meta["t0_ns"] == 4 * S


def test_json_pose_shapes(tmp_path):
    pose = {"position": {"x": 1, "y": 2, "z": 3}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}
    fox = [{"frame_id": "map", "pose": pose} for _ in range(6)]  # no timestamp: log time
    (d,) = read_demos(json_file(tmp_path / "fox.mcap", "foxglove.PoseInFrame", fox))
    np.testing.assert_array_equal(d.y[0], [1, 2, 3, 1, 0, 0, 0])
    assert d.meta["time_source"] == "log"
    ros = [{"header": {"stamp": {"sec": 1, "nanosec": k}}, "pose": pose} for k in range(6)]
    (d,) = read_demos(json_file(tmp_path / "ros.mcap", "geometry_msgs/msg/PoseStamped", ros))
    assert d.meta["time_source"] == "header"
    np.testing.assert_allclose(d.t, np.arange(6) * 1e-9)


def test_json_bad_messages(tmp_path):
    good = {"name": ["a"], "position": [1.0]}
    p = json_file(tmp_path / "a.mcap", "sensor_msgs/msg/JointState", [good] * 3 + [{"name": ["a"]}])
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:/demo: message at t = 0.030 s (log time 1.030000000): "
            "not a joint state (KeyError: 'position')"
        ),
    ):
        read_demos(p)
    from mcap.writer import Writer  # noqa: F401 - raw bytes that are not JSON

    ch = [("/demo", "foxglove.PoseInFrame", "jsonschema", "json", b"{}")]
    p = raw_file(tmp_path / "b.mcap", ch, [(0, S, b"{not json")])
    with pytest.raises(
        DataError,
        match=re.escape(
            f"{p}:/demo: message at t = 0.000 s (log time 1.000000000) cannot be decoded as "
            "foxglove.PoseInFrame (JSONDecodeError: "
        ),
    ):
        read_demos(p)


def test_zero_quaternion(tmp_path):
    pose = {"position": {"x": 1, "y": 2, "z": 3}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 0}}
    p = json_file(tmp_path / "a.mcap", "foxglove.PoseInFrame", [{"pose": pose}] * 6)
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:/demo: message at t = 0.000 s (log time 1.000000000): "
            "the orientation quaternion is zero"
        ),
    ):
        read_demos(p)
