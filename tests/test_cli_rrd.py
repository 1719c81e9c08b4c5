"""Rerun output of rollout and generalize, read back with Rerun's own reader."""

from cli_helpers import SAMPLES, run

from dmpctl.viz.rerun_log import read_rrd_summary


def test_rollout_rrd_has_series_path_and_demo(built_library, tmp_path):
    rrd = tmp_path / "s.rrd"
    r = run(
        "rollout",
        "--library",
        built_library,
        "s_1",
        "--goal",
        "0.02,0.03",
        "--rrd",
        rrd,
        "--demo",
        SAMPLES / "strokes" / "s_1.csv",
    )
    assert r.exit_code == 0, r.stderr
    assert r.stdout == ""  # --rrd alone writes no CSV to stdout
    summary = read_rrd_summary(rrd)
    n = 153  # samples of the learned stroke (its own dt and duration)
    for dim in ("x", "y"):
        for what in ("position", "velocity", "acceleration"):
            assert summary[f"/rollout/s_1/{what}/{dim}"] == n
        assert summary[f"/demo/{dim}"] == n
    assert summary["/paths/rollouts"] == 1
    assert summary["/paths/starts"] == 1 and summary["/paths/goals"] == 1
    assert summary["/paths/demo"] == 1


def test_generalize_rrd_has_every_path(built_library, tmp_path):
    rrd = tmp_path / "g.rrd"
    r = run(
        "generalize",
        "--library",
        built_library,
        "s_1",
        "--goal-grid",
        "x=0:0.04:5",
        "--rrd",
        rrd,
        "--summary",
        tmp_path / "s.csv",
    )
    assert r.exit_code == 0, r.stderr
    summary = read_rrd_summary(rrd)
    series = [k for k in summary if k.startswith("/rollout/") and k.endswith("/position/x")]
    assert len(series) == 5
    assert summary["/paths/rollouts"] == 1


def test_rrd_missing_folder(built_library, tmp_path):
    rrd = tmp_path / "nope" / "s.rrd"
    r = run("rollout", "--library", built_library, "s_1", "--rrd", rrd)
    assert r.exit_code == 1
    assert r.stderr == f"Error: {rrd}: folder does not exist\n"
