"""MCAP files: topic selection, unreadable types, standard input, truncated and corrupt files."""

from __future__ import annotations

import io
import json
import re
import sys
import warnings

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
from dmpctl.io import DataWarning, read_demos
from dmpctl.io.writers import JOINT_STATE_MSGDEF

# --- topics and types ---------------------------------------------------------------------------


def _two_topics(tmp_path):
    chs = [
        ("/chatter", "std_msgs/msg/String", "ros2msg", "cdr", b"string data\n"),
        ("/js", "sensor_msgs/msg/JointState", "ros2msg", "cdr", JOINT_STATE_MSGDEF.encode()),
    ]
    from mcap_ros2._dynamic import serialize_dynamic

    enc = serialize_dynamic("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)[
        "sensor_msgs/msg/JointState"
    ]
    msgs = []
    for k in range(6):
        body = {"header": {"stamp": _stamp(S + k * 10**7)}, "name": ["a"], "position": [k]}
        msgs.append((1, S + k * 10**7, enc(body)))
        msgs.append((0, S + k * 10**7, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00"))
    return raw_file(tmp_path / "two.mcap", chs, msgs)


def test_single_readable_topic_is_picked(tmp_path):
    (d,) = read_demos(_two_topics(tmp_path))
    assert d.meta["topic"] == "/js"
    np.testing.assert_array_equal(d.y[:, 0], np.arange(6))


def test_absent_topic_lists_the_topics(tmp_path):
    p = _two_topics(tmp_path)
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}: no topic '/joint_states'; topics: /chatter (std_msgs/msg/String), "
            "/js (sensor_msgs/msg/JointState)"
        ),
    ):
        read_demos(p, topic="/joint_states")


def test_unreadable_type_is_named(tmp_path):
    p = _two_topics(tmp_path)
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}:/chatter: cannot read message type 'std_msgs/msg/String' (ros2msg/cdr); "
            "readable: sensor_msgs/msg/JointState, geometry_msgs/msg/PoseStamped (cdr or json), "
            "foxglove.JointStates, foxglove.PoseInFrame, foxglove.PosesInFrame (protobuf or json); "
            "TF frames: tf2_msgs/msg/TFMessage, foxglove.FrameTransform(s)"
        ),
    ):
        read_demos(p, topic="/chatter")


def test_no_readable_topic(tmp_path):
    ch = [("/chatter", "std_msgs/msg/String", "ros2msg", "cdr", b"string data\n")]
    p = raw_file(tmp_path / "a.mcap", ch, [(0, S, b"\x00\x01\x00\x00\x01\x00\x00\x00\x00")])
    with pytest.raises(
        DataError,
        match=exact(
            f"{p}: no topic of a readable type (sensor_msgs/msg/JointState, "
            "geometry_msgs/msg/PoseStamped (cdr or json), foxglove.JointStates, "
            "foxglove.PoseInFrame, foxglove.PosesInFrame (protobuf or json); TF frames: "
            "tf2_msgs/msg/TFMessage, foxglove.FrameTransform(s)); topics: /chatter "
            "(std_msgs/msg/String)"
        ),
    ):
        read_demos(p)


def test_topic_without_messages(tmp_path):
    ch = [("/js", "sensor_msgs/msg/JointState", "ros2msg", "cdr", JOINT_STATE_MSGDEF.encode())]
    p = raw_file(tmp_path / "a.mcap", ch, [])
    with pytest.raises(DataError, match=exact(f"{p}:/js: topic has no messages")):
        read_demos(p)


def test_bad_arguments(tmp_path):
    p = ros2_file(tmp_path / "a.mcap", joint_messages())
    with pytest.raises(UsageError, match="time source must be 'header' or 'log', got 'wall'"):
        read_demos(p, time_source="wall")
    with pytest.raises(UsageError, match="joints: a joint is selected twice"):
        read_demos(p, joints=["j1", "j1"])


def test_stdin_mcap(tmp_path, monkeypatch):
    p = ros2_file(tmp_path / "a.mcap", joint_messages())
    data = open(p, "rb").read()
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data)))
    (d,) = read_demos("-")  # sniffed by the magic bytes
    assert d.source == "<stdin>:/joint_states"
    np.testing.assert_array_equal(d.y, expected())


# --- damaged files ------------------------------------------------------------------------------


def _chunked(tmp_path, n=400, compression=None):
    from mcap.writer import CompressionType

    kw = {"chunk_size": 4096, "compression": compression or CompressionType.ZSTD}
    return ros2_file(tmp_path / "big.mcap", joint_messages(n, dt=10**7), **kw)


def _chunk_ends(path):
    """(end offset, messages up to and including that chunk) for each chunk of a file."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        times = [m.log_time for _, _, m in r.iter_messages()]
    out = []
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        out.append(
            (ci.chunk_start_offset + ci.chunk_length, sum(t <= ci.message_end_time for t in times))
        )
    return out


def test_truncated_file_keeps_complete_chunks(tmp_path):
    p = _chunked(tmp_path)
    ends = _chunk_ends(p)
    assert len(ends) > 3
    end, count = ends[2]
    data = open(p, "rb").read()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: end + 100])  # into the fourth chunk
    with pytest.warns(
        DataWarning,
        match=exact(
            f"{cut}: truncated or corrupt MCAP (the file ends early); recovered {count} "
            "messages on /joint_states from the complete chunks"
        ),
    ):
        (d,) = read_demos(cut)
    assert d.n_steps == count and d.meta["recovered"] is True
    np.testing.assert_array_equal(d.y, expected(count))


def test_truncated_before_any_chunk(tmp_path):
    data = open(_chunked(tmp_path), "rb").read()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:200])
    with pytest.raises(
        DataError,
        match=exact(
            f"{cut}: truncated or corrupt MCAP, nothing could be read (the file ends early)"
        ),
    ):
        read_demos(cut)
    cut.write_bytes(data[:5])
    with pytest.raises(
        DataError,
        match=exact(
            f"{cut}: truncated or corrupt MCAP, nothing could be read (the file ends early)"
        ),
    ):
        read_demos(cut)


def test_flipped_byte_is_caught_by_the_crc(tmp_path):
    from mcap.writer import CompressionType

    p = _chunked(tmp_path, compression=CompressionType.NONE)
    ends = _chunk_ends(p)
    data = bytearray(open(p, "rb").read())
    data[ends[2][0] - 100] ^= 0x10  # a byte inside the third chunk
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        (d,) = read_demos(bad)
    assert [str(w.message) for w in caught] == [
        f"{bad}: truncated or corrupt MCAP (CRC mismatch in a chunk); recovered "
        f"{ends[1][1]} messages on /joint_states from the complete chunks"
    ]
    np.testing.assert_array_equal(d.y, expected(ends[1][1]))


def test_not_mcap_and_empty(tmp_path):
    p = tmp_path / "a.mcap"
    p.write_bytes(b"t,x\n0,1\n")
    with pytest.raises(DataError, match=exact(f"{p}: not an MCAP file (bad magic)")):
        read_demos(p)
    p.write_bytes(b"")
    with pytest.raises(DataError, match=exact(f"{p}: empty file")):
        read_demos(p)


def test_truncated_unchunked_file_keeps_every_complete_message(tmp_path):
    from mcap.writer import Writer

    p = tmp_path / "flat.mcap"
    with open(p, "wb") as f:
        w = Writer(f, use_chunking=False)
        w.start()
        sid = w.register_schema("foxglove.PoseInFrame", "jsonschema", b"{}")
        cid = w.register_channel("/pose", "json", sid)
        pose = {
            "position": {"x": 0, "y": 0, "z": 0},
            "orientation": {"x": 0, "y": 0, "z": 0, "w": 1},
        }
        for k in range(20):
            w.add_message(cid, S + k * 10**7, json.dumps({"pose": pose}).encode(), 0)
        w.finish()
    data = p.read_bytes()
    one = (len(data) - 200) // 20  # about one message record
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: data.index(b'{"pose"', 10 * one) - 20])  # inside a message header
    with pytest.warns(DataWarning, match=r"recovered (\d+) messages on /pose") as rec:
        (d,) = read_demos(cut)
    n = int(re.search(r"recovered (\d+)", str(rec[0].message))[1])
    assert d.n_steps == n and 8 <= n < 20
