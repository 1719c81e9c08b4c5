"""Rhythmic and Cartesian primitives end to end from the command line."""

import csv
import io
import json

import numpy as np
import pytest
from cli_helpers import SAMPLES, run

from dmpctl.io import read_demos
from dmpctl.viz.rerun_log import read_rrd_summary


@pytest.fixture(scope="module")
def kinds_library(tmp_path_factory):
    lib = tmp_path_factory.mktemp("kinds") / "k.h5"
    r = run(
        "learn", "--library", lib, SAMPLES / "wiping.csv", "--kind", "rhythmic", "--name", "wipe"
    )
    assert r.exit_code == 0, r.stderr
    r = run("learn", "--library", lib, SAMPLES / "ee_pose_ros2.mcap", "--name", "pose")
    assert r.exit_code == 0, r.stderr
    return lib


def test_learn_picks_kinds(kinds_library):
    info = json.loads(run("inspect", "--library", kinds_library, "--json").stdout)
    kinds = {p["name"]: p for p in info["primitives"]}
    assert kinds["wipe"]["kind"] == "rhythmic"
    assert kinds["wipe"]["duration"] == pytest.approx(1.25, rel=1e-3)  # the period
    assert kinds["pose"]["kind"] == "cartesian" and kinds["pose"]["n_dims"] == 7
    one = json.loads(run("inspect", "--library", kinds_library, "pose", "--json").stdout)
    assert one["fit"]["angle_rmse"] < 1e-3 and one["fit"]["rmse"] < 1e-4


def test_rhythmic_rollout_cycles_and_amplitude(kinds_library):
    base = json.loads(
        run("rollout", "--library", kinds_library, "wipe", "--cycles", "4", "--json").stdout
    )
    assert base["duration"] == pytest.approx(4 * 1.25, rel=1e-3)
    big = json.loads(
        run(
            "rollout",
            "--library",
            kinds_library,
            "wipe",
            "--cycles",
            "4",
            "--amplitude",
            "2",
            "--json",
        ).stdout
    )
    for d in ("x", "y"):
        assert big["peak_vel"][d] == pytest.approx(2 * base["peak_vel"][d], rel=1e-3)
    slow = json.loads(
        run(
            "rollout",
            "--library",
            kinds_library,
            "wipe",
            "--cycles",
            "4",
            "--period",
            "2.5",
            "--json",
        ).stdout
    )
    assert slow["duration"] == pytest.approx(10.0, rel=1e-3)
    assert slow["peak_vel"]["x"] == pytest.approx(base["peak_vel"]["x"] / 2, rel=1e-3)


def test_rhythmic_csv(kinds_library):
    r = run("rollout", "--library", kinds_library, "wipe", "--duration", "2.5")
    assert r.exit_code == 0
    rows = list(csv.reader(io.StringIO(r.stdout)))
    assert rows[0] == ["t", "x", "x_vel", "x_acc", "y", "y_vel", "y_acc"]
    data = np.array(rows[1:], dtype=float)
    # two cycles: the end is where it started
    np.testing.assert_allclose(data[-1, [1, 4]], data[0, [1, 4]], atol=1e-4)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--goal", "0.5,0"], "--goal (use --anchor) does not apply to rhythmic primitives"),
        (["--cycles", "2", "--duration", "1"], "give --duration or --cycles, not both"),
        (["--amplitude", "1,2,3"], "--amplitude: 1 or 2 values, got 3"),
        (["--period", "-1"], "--period must be positive, got -1.0"),
    ],
)
def test_rhythmic_bad_options(kinds_library, args, message):
    r = run("rollout", "--library", kinds_library, "wipe", *args)
    assert r.exit_code == 2
    assert message in r.stderr


def test_cartesian_rollout_to_a_new_pose(kinds_library, tmp_path):
    r = run(
        "rollout",
        "--library",
        kinds_library,
        "pose",
        "--goal",
        "z=0.3",
        "--goal-quat",
        "0,1,0,0",
        "--json",
    )
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["goal"]["z"] == 0.3 and s["final_error"] < 1e-4
    assert s["final_angle_error"] < 1e-3
    mc = tmp_path / "pose.mcap"
    assert (
        run(
            "rollout", "--library", kinds_library, "pose", "--goal-quat", "0,1,0,0", "-o", mc
        ).exit_code
        == 0
    )
    demo = read_demos(mc)[0]
    assert demo.names == ("x", "y", "z", "qw", "qx", "qy", "qz")
    q = demo.y[:, 3:]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1, atol=1e-9)
    assert (np.sum(q[1:] * q[:-1], axis=1) > 0).all()  # never flips sign
    assert abs(abs(q[-1, 1]) - 1) < 1e-3


def test_cartesian_rrd_draws_the_pose(kinds_library, tmp_path):
    rrd = tmp_path / "pose.rrd"
    r = run("rollout", "--library", kinds_library, "pose", "--rrd", rrd)
    assert r.exit_code == 0, r.stderr
    summary = read_rrd_summary(rrd)
    assert summary["/poses/0/frame"] == 361
    assert summary["/rollout/pose/position/x"] == 361
    assert summary["/paths/rollouts"] == 1


def test_cartesian_bad_quaternion(kinds_library):
    r = run("rollout", "--library", kinds_library, "pose", "--goal-quat", "1,0,0")
    assert r.exit_code == 2 and "--goal-quat: expected 4 values (w, x, y, z), got 3" in r.stderr
    r = run("rollout", "--library", kinds_library, "pose", "--goal-quat", "0,0,0,0")
    assert r.exit_code == 2 and "the zero quaternion is not a rotation" in r.stderr


def test_not_periodic_is_reported(tmp_path):
    r = run(
        "learn",
        "--library",
        tmp_path / "l.h5",
        SAMPLES / "strokes" / "s_1.csv",
        "--kind",
        "rhythmic",
        "--name",
        "s",
    )
    assert r.exit_code == 1
    assert "no periodic motion found" in r.stderr
    assert not (tmp_path / "l.h5").exists()


def test_generalize_is_for_discrete_primitives(kinds_library):
    r = run("generalize", "--library", kinds_library, "wipe", "--goal-grid", "x=0:1:2")
    assert r.exit_code == 2
    assert "generalize rolls out discrete primitives; 'wipe' is rhythmic: use rollout" in r.stderr
