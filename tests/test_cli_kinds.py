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
    # the listing's duration is the demonstration's (6 cycles), not the period
    assert kinds["wipe"]["duration"] == pytest.approx(6 * 1.25, rel=1e-3)
    assert kinds["wipe"]["period"] == pytest.approx(1.25, rel=1e-3)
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
        (["--goal", "0.5,0", "--anchor", "0.5,0"], "give --goal or --anchor, not both"),
        (["--cycles", "2", "--duration", "1"], "give --duration or --cycles, not both"),
        (["--amplitude", "1,2,3"], "--amplitude: 1 or 2 values, got 3"),
        (["--period", "-1"], "--period must be positive, got -1.0"),
        (["--goal-quat", "1,0,0,0"], "--goal-quat does not apply to rhythmic primitives"),
        (["--obstacle", "0,0,r=0.1"], "do not apply to rhythmic primitives"),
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


def test_rhythmic_goal_is_its_anchor(kinds_library):
    by_goal = run("rollout", "--library", kinds_library, "wipe", "--goal", "0.5,0.25", "--json")
    by_anchor = run("rollout", "--library", kinds_library, "wipe", "--anchor", "0.5,0.25", "--json")
    assert by_goal.exit_code == 0, by_goal.stderr
    assert json.loads(by_goal.stdout) == json.loads(by_anchor.stdout)
    assert json.loads(by_goal.stdout)["anchor"] == {"x": 0.5, "y": 0.25}


def test_generalize_rhythmic_over_anchors(kinds_library):
    r = run(
        "generalize", "--library", kinds_library, "wipe", "--goal-grid", "x=0:1:3", "--cycles", "2"
    )
    assert r.exit_code == 0, r.stderr
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    assert [float(row["goal_x"]) for row in rows] == [0.0, 0.5, 1.0]
    assert all(float(row["duration"]) == pytest.approx(2 * 1.25, rel=1e-3) for row in rows)
    # the same path about another centre: the same peaks
    assert len({round(float(row["peak_vel_x"]), 9) for row in rows}) == 1
    assert all(row["final_error"] == "nan" for row in rows)  # no goal to reach


def test_generalize_poses(kinds_library, tmp_path):
    out = tmp_path / "runs.csv"
    r = run(
        "generalize",
        "--library",
        kinds_library,
        "pose",
        "--goal-grid",
        "z=0.2:0.3:2",
        "--goal-quat",
        "0,1,0,0",
        "--summary",
        "-",
        "-o",
        out,
    )
    assert r.exit_code == 0, r.stderr
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    assert [float(row["goal_z"]) for row in rows] == [0.2, 0.3]
    assert all(float(row["final_error"]) < 1e-4 for row in rows)
    assert all(float(row["final_angle_error"]) < 1e-3 for row in rows)
    header = out.read_text().splitlines()[0].split(",")
    assert header[:5] == ["run", "t", "x", "x_vel", "x_acc"] and "qw" in header
