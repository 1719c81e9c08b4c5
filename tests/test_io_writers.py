"""Atomic output and the MCAP trajectory writers, round-tripped through the readers."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

from dmpctl.errors import DataError
from dmpctl.io import read_demos
from dmpctl.io.writers import (
    atomic_output,
    write_joint_state_mcap,
    write_pose_in_frame_mcap,
    write_pose_mcap,
)


def exact(message: str) -> str:
    return "^" + re.escape(message) + "$"


def test_atomic_output_writes_and_gives_normal_permissions(tmp_path):
    p = tmp_path / "out.csv"
    with atomic_output(p) as f:
        f.write("t,x\n")
    assert p.read_text() == "t,x\n"
    ref = tmp_path / "ref"
    ref.write_text("")
    assert (p.stat().st_mode & 0o777) == (ref.stat().st_mode & 0o777)
    assert sorted(os.listdir(tmp_path)) == ["out.csv", "ref"]  # no temporary file left


def test_atomic_output_keeps_existing_mode(tmp_path):
    p = tmp_path / "out.bin"
    p.write_bytes(b"old")
    os.chmod(p, 0o640)
    with atomic_output(p, "wb") as f:
        f.write(b"new")
    assert p.read_bytes() == b"new"
    assert p.stat().st_mode & 0o777 == 0o640


def test_atomic_output_failure_leaves_nothing(tmp_path):
    p = tmp_path / "out.csv"
    p.write_text("old content")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_output(p) as f:
            f.write("half")
            raise RuntimeError("boom")
    assert p.read_text() == "old content"
    assert os.listdir(tmp_path) == ["out.csv"]
    q = tmp_path / "new.csv"
    with pytest.raises(KeyboardInterrupt):
        with atomic_output(q) as f:
            raise KeyboardInterrupt
    assert not q.exists()
    assert os.listdir(tmp_path) == ["out.csv"]


def test_atomic_output_missing_folder(tmp_path):
    p = tmp_path / "nope" / "out.csv"
    with pytest.raises(DataError, match=exact(f"{p}: folder does not exist")):
        with atomic_output(p):
            pass
    with pytest.raises(DataError, match=exact(f"{tmp_path}: is a folder")):
        with atomic_output(tmp_path):
            pass


def test_atomic_output_stdout(capsys):
    with atomic_output("-") as f:
        f.write("hello\n")
    assert capsys.readouterr().out == "hello\n"


def test_atomic_output_stdout_binary(capsysbinary):
    with atomic_output("-", "wb") as f:
        f.write(b"\x89MCAP")
    assert capsysbinary.readouterr().out == b"\x89MCAP"


def _traj(n=60):
    t = np.arange(n) * 0.01
    pos = np.column_stack([np.sin(t + k) for k in range(7)])
    return t, pos


def test_joint_state_round_trip(tmp_path):
    t, pos = _traj()
    names = [f"panda_joint{i}" for i in range(1, 8)]
    p = tmp_path / "js.mcap"
    assert write_joint_state_mcap(p, t, pos, -pos, names, t0_ns=5 * 10**9) == 60
    (d,) = read_demos(p)
    assert d.names == tuple(names)
    np.testing.assert_array_equal(d.y, pos)
    np.testing.assert_allclose(d.t, t, atol=1e-12)
    assert d.meta["topic"] == "/dmpctl/joint_states" and d.meta["t0_ns"] == 5 * 10**9
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(p, "rb") as f:
        msgs = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    m = msgs[3].decoded_message
    assert list(m.velocity) == (-pos[3]).tolist()
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (5, 30_000_000)
    assert msgs[3].message.log_time == 5_030_000_000


def test_joint_state_default_names_and_no_velocity(tmp_path):
    t, pos = _traj()
    p = tmp_path / "js.mcap"
    write_joint_state_mcap(p, t, pos[:, :2], topic="/out")
    (d,) = read_demos(p)
    assert d.names == ("joint1", "joint2") and d.meta["topic"] == "/out"


def test_joint_state_bad_input_writes_nothing(tmp_path):
    t, pos = _traj()
    p = tmp_path / "js.mcap"
    with pytest.raises(DataError, match=re.escape("position must have shape (60, 3), got (60, 7)")):
        write_joint_state_mcap(p, t, pos, None, ["a", "b", "c"])
    with pytest.raises(DataError, match="MCAP log times cannot be negative: t starts at -1.0 s"):
        write_joint_state_mcap(p, t - 1, pos)
    with pytest.raises(DataError, match=re.escape("t must be strictly increasing")):
        write_joint_state_mcap(p, t[::-1], pos)
    assert os.listdir(tmp_path) == []


def test_writer_failure_midway_leaves_no_file(tmp_path, monkeypatch):
    from mcap import writer as mcap_writer

    calls = []
    original = mcap_writer.Writer.add_message

    def failing(self, *a, **kw):
        calls.append(1)
        if len(calls) > 10:
            raise OSError("disk full")
        return original(self, *a, **kw)

    monkeypatch.setattr(mcap_writer.Writer, "add_message", failing)
    t, pos = _traj()
    with pytest.raises(OSError, match="disk full"):
        write_joint_state_mcap(tmp_path / "js.mcap", t, pos)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("writer", [write_pose_mcap, write_pose_in_frame_mcap])
def test_pose_round_trip(tmp_path, writer):
    t = np.arange(40) * 0.025
    xyz = np.column_stack([t, t**2, -t])
    th = t * 2
    quat = np.column_stack([np.cos(th / 2), np.sin(th / 2), 0 * t, 0 * t])
    p = tmp_path / "pose.mcap"
    assert writer(p, t, xyz, quat, topic="/ee", frame_id="base") == 40
    (d,) = read_demos(p)
    assert d.meta["kind"] == "pose" and d.meta["topic"] == "/ee"
    np.testing.assert_array_equal(d.y[:, :3], xyz)
    np.testing.assert_array_equal(d.y[:, 3:], quat)
    np.testing.assert_allclose(d.t, t, atol=1e-12)
    assert d.meta["time_source"] == "header"


def test_pose_writer_rejects_zero_quaternion(tmp_path):
    t = np.arange(5.0)
    with pytest.raises(DataError, match="quat_wxyz contains a zero quaternion"):
        write_pose_mcap(tmp_path / "p.mcap", t, np.zeros((5, 3)), np.zeros((5, 4)))


def test_protobuf_writer_is_deterministic(tmp_path):
    t = np.arange(10) * 0.1
    xyz, q = np.zeros((10, 3)), np.tile([1.0, 0, 0, 0], (10, 1))
    write_pose_in_frame_mcap(tmp_path / "a.mcap", t, xyz, q)
    write_pose_in_frame_mcap(tmp_path / "b.mcap", t, xyz, q)
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()
