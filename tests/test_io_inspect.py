"""inspect_file on CSV and MCAP: columns, topics, counts, rates, joint names, damage."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from dmpctl.errors import DataError
from dmpctl.io import inspect_file

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"


def test_csv_with_demo_column():
    info = inspect_file(str(SAMPLES / "arm_reach_place.csv"))
    assert info["format"] == "csv"
    assert info["columns"][:2] == ["demo", "t"]
    assert info["time_column"] == "t"
    assert info["dimensions"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert info["samples"] == 1203
    assert info["duration_s"] == pytest.approx(12.0)
    assert info["rate_hz"] == pytest.approx(100.0)
    assert [d["demo"] for d in info["demos"]] == ["1", "2", "3"]
    assert all(d["samples"] == 401 and d["uniform"] for d in info["demos"])
    json.dumps(info, allow_nan=False)


def test_mcap_topics_counts_rates_and_joints():
    info = inspect_file(str(SAMPLES / "pour.mcap"))
    assert info["format"] == "mcap" and info["summary"] and info["complete"]
    assert info["profile"] == "ros2"
    assert info["messages"] == 1202
    gripper, joints = info["topics"]
    assert gripper["topic"] == "/gripper/width"
    assert gripper["type"] == "std_msgs/msg/Float64"
    assert gripper["messages"] == 201 and gripper["readable"] is False
    assert gripper["rate_hz"] == pytest.approx(20.0)
    assert joints["type"] == "sensor_msgs/msg/JointState"
    assert joints["messages"] == 1001 and joints["kind"] == "joint"
    assert joints["rate_hz"] == pytest.approx(100.0, rel=1e-3)  # log times jitter by < 1 ms
    assert joints["joints"] == [f"panda_joint{i}" for i in range(1, 8)]


def test_mcap_topic_filter():
    info = inspect_file(str(SAMPLES / "pour.mcap"), topic="joint_states")
    assert [t["topic"] for t in info["topics"]] == ["/joint_states"]
    p = str(SAMPLES / "pour.mcap")
    with pytest.raises(
        DataError,
        match="^" + re.escape(f"{p}: no topic '/tf'; topics: /gripper/width, /joint_states") + "$",
    ):
        inspect_file(p, topic="/tf")


def test_truncated_mcap_is_described_from_a_scan(tmp_path):
    from mcap_ros2.writer import Writer

    from dmpctl.io.writers import JOINT_STATE_MSGDEF

    p = tmp_path / "a.mcap"
    with open(p, "wb") as f:
        w = Writer(f, chunk_size=4096)
        schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)
        for k in range(600):
            ns = 10**9 + k * 10**7
            msg = {
                "header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}},
                "name": ["a", "b"],
                "position": [np.sin(k / 100), np.cos(k / 100)],
            }
            w.write_message("/js", schema, msg, log_time=ns)
        w.finish()
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    info = inspect_file(str(cut))
    assert info["summary"] is False and info["complete"] is False
    assert info["damage"] == "the file ends early"
    (topic,) = info["topics"]
    assert 0 < topic["messages"] < 600 and topic["joints"] == ["a", "b"]
    assert topic["rate_hz"] == pytest.approx(100.0)
    json.dumps(info, allow_nan=False)


def test_inspect_errors(tmp_path):
    p = tmp_path / "x.mcap"
    p.write_bytes(b"not an mcap")
    with pytest.raises(DataError, match=re.escape(f"{p}: not an MCAP file (bad magic)")):
        inspect_file(str(p))
    q = tmp_path / "x.csv"
    q.write_text("")
    with pytest.raises(DataError, match=re.escape(f"{q}: empty file")):
        inspect_file(str(q))


def test_a_bit_flip_inside_a_chunk_is_not_complete(tmp_path):
    # the summary alone would list the file as whole; learning checks the CRCs, so must inspect
    src = Path(__file__).resolve().parents[1] / "sample_data" / "arm_reach_place.mcap"
    data = bytearray(src.read_bytes())
    assert inspect_file(src)["complete"] is True
    data[len(data) // 2] ^= 0xFF
    flipped = tmp_path / "flipped.mcap"
    flipped.write_bytes(bytes(data))
    assert inspect_file(flipped)["complete"] is False
