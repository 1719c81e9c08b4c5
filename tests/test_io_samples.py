"""The shipped sample data: exact counts and values, and a deterministic generator."""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from dmpctl.io import inspect_file, read_demos
from dmpctl.io.preprocess import quaternion_continuity

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"
PANDA = tuple(f"panda_joint{i}" for i in range(1, 8))
HOME = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
T0 = 1_700_000_000_000_000_000
STROKE_COUNTS = {
    "s": (153, 150, 133),
    "loop": (173, 130, 153),
    "w": (174, 134, 123),
    "o": (146, 133, 169),
}


def sample(name: str) -> str:
    return str(SAMPLES / name)


def data_files() -> list[Path]:
    """What generate.py writes (the bag folder is make_bag.py's: tests/test_io_rosbag.py)."""
    return sorted(
        p
        for p in SAMPLES.rglob("*")
        if p.suffix in (".csv", ".mcap") and "panda_bag" not in p.parts
    )


def test_total_size_is_small():
    files = data_files()
    assert len(files) == 29  # 8 of them the shelf reaches (issue 21)
    assert sum(p.stat().st_size for p in files) < 5 * 2**20


@pytest.mark.parametrize("shape", sorted(STROKE_COUNTS))
def test_strokes(shape):
    for k, n in enumerate(STROKE_COUNTS[shape], start=1):
        (d,) = read_demos(sample(f"strokes/{shape}_{k}.csv"))
        assert d.n_steps == n and d.names == ("x", "y")
        np.testing.assert_array_equal(d.t, np.arange(n) / 100)
        np.testing.assert_array_equal(d.y[0], [0, 0])
        extent = d.y.max(axis=0) - d.y.min(axis=0)
        assert 0.015 < extent.max() < 0.06  # a few centimetres
        speed = np.linalg.norm(np.diff(d.y, axis=0), axis=1) * 100
        assert speed[0] < 0.005 and speed[-1] < 0.005  # starts and ends at rest


def test_arm_csv_and_mcap_hold_the_same_demos():
    csv = read_demos(sample("arm_reach_place.csv"))
    mcap = read_demos(sample("arm_reach_place.mcap"))
    assert [d.meta["demo"] for d in csv] == ["1", "2", "3"]
    assert [d.n_steps for d in csv] == [401] * 3 == [d.n_steps for d in mcap]
    for c, m in zip(csv, mcap, strict=True):
        assert c.names == m.names == PANDA
        np.testing.assert_array_equal(c.y, m.y)
        np.testing.assert_array_equal(c.t, m.t)
        np.testing.assert_array_equal(c.y[0], HOME)
    assert [m.meta["t0_ns"] for m in mcap] == [T0, T0 + 7 * 10**9, T0 + 14 * 10**9]
    np.testing.assert_array_equal(
        mcap[0].y[-1], [-0.428317, 0.093504, 0.115338, -2.008692, -0.150436, 2.187531, 0.468408]
    )


def test_arm_mcap_really_shuffles_joint_names():
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(sample("arm_reach_place.mcap"), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        orders = [tuple(m.decoded_message.name) for m in reader.iter_decoded_messages()]
    shuffled = [i for i, o in enumerate(orders) if o != PANDA]
    assert len(orders) == 1203 and len(shuffled) == 120
    assert all(i % 10 == 7 for i in shuffled)


def test_pose_in_three_formats():
    demos = [
        read_demos(sample(f))[0]
        for f in ("ee_pose.csv", "ee_pose_ros2.mcap", "ee_pose_foxglove.mcap")
    ]
    for d in demos:
        assert d.n_steps == 361 and d.meta["kind"] == "pose"
        np.testing.assert_array_equal(d.y, demos[0].y)
        np.testing.assert_array_equal(d.t, np.arange(361) / 100)
    d = demos[0]
    np.testing.assert_array_equal(d.y[0, :3], [0.40, -0.20, 0.45])
    np.testing.assert_array_equal(d.y[-1, :3], [0.55, 0.20, 0.25])
    q = d.y[:, 3:]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1, atol=1e-6)
    flips = np.flatnonzero(np.einsum("ij,ij->i", q[1:], q[:-1]) < 0)
    assert flips.tolist() == [256]  # between t = 2.56 and 2.57 s
    c = quaternion_continuity(d).y[:, 3:]
    assert (np.einsum("ij,ij->i", c[1:], c[:-1]) > 0).all()
    angle = 2 * np.arccos(np.clip(abs(np.sum(c[0] * c[-1])), 0, 1))
    assert abs(np.rad2deg(angle) - 160) < 0.01  # 200 deg about z, the short way is 160 deg
    assert demos[1].meta["message_type"] == "geometry_msgs/msg/PoseStamped"
    assert demos[2].meta["message_type"] == "foxglove.PoseInFrame"


def test_wiping_is_periodic():
    (d,) = read_demos(sample("wiping.csv"))
    assert d.n_steps == 751 and d.duration == 7.5
    period = 125  # samples: 1.25 s
    np.testing.assert_allclose(d.y[period:], d.y[:-period], atol=1.1e-6)
    np.testing.assert_allclose(d.y[0], [0.5 + 0.015 * np.sin(0.6), 0], atol=1e-6)


POUR_RESTS = [(0.0, 0.5), (2.1, 2.5), (3.1, 3.6), (4.6, 4.9), (6.3, 6.8), (8.0, 8.3), (9.5, 10.0)]


def test_pour_csv_and_mcap():
    (c,) = read_demos(sample("pour.csv"))
    (m,) = read_demos(sample("pour.mcap"))  # the gripper topic is not readable: ignored
    assert c.n_steps == m.n_steps == 1001 and m.meta["topic"] == "/joint_states"
    np.testing.assert_array_equal(c.y, m.y)
    np.testing.assert_array_equal(c.t, m.t)
    np.testing.assert_array_equal(c.y[0], HOME)
    moving = np.any(np.diff(c.y, axis=0) != 0, axis=1)
    for a, b in POUR_RESTS:
        i, j = round(a * 100), round(b * 100)
        assert not moving[i:j].any(), (a, b)  # exactly still
        if j < 1000:
            assert moving[j]  # and moving right after
    tilt = c.y[:, 6]
    assert tilt.max() == 2.7 and tilt[0] == 0.785


def test_noisy_recording():
    (d,) = read_demos(sample("noisy_reach.csv"))
    assert d.n_steps == 237
    dt = np.diff(d.t)
    assert dt.min() == pytest.approx(0.004329, abs=1e-9)
    assert dt.max() == pytest.approx(0.033058, abs=1e-9)
    info = inspect_file(sample("noisy_reach.csv"))
    assert info["demos"][0]["uniform"] is False


@pytest.mark.parametrize("path", data_files(), ids=lambda p: str(p.relative_to(SAMPLES)))
def test_inspect_every_sample_file(path):
    info = inspect_file(str(path))
    json.dumps(info, allow_nan=False)
    if path.suffix == ".csv":
        assert info["samples"] > 100
    else:
        assert info["summary"] is True and info["complete"] is True
        assert info["messages"] > 300


def _load_generator():
    spec = importlib.util.spec_from_file_location("dmpctl_sample_generate", SAMPLES / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_generator_is_deterministic_and_matches_the_committed_files(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "dont_write_bytecode", True)  # no __pycache__ in sample_data/
    gen = _load_generator()
    a, b = tmp_path / "a", tmp_path / "b"
    gen.main(["--out", str(a)])
    gen.main(["--out", str(b)])
    for p in data_files():
        rel = p.relative_to(SAMPLES)
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
        if p.suffix == ".csv":
            assert (a / rel).read_bytes() == p.read_bytes(), rel
        else:  # MCAP headers name library versions: compare content
            for x, y in zip(read_demos(a / rel), read_demos(p), strict=True):
                np.testing.assert_array_equal(x.y, y.y)
                np.testing.assert_array_equal(x.t, y.t)
    made = sorted(str(q.relative_to(a)) for q in a.rglob("*") if q.is_file())
    assert made == sorted(str(p.relative_to(SAMPLES)) for p in data_files())
    assert not os.path.exists(Path.cwd() / "strokes")
