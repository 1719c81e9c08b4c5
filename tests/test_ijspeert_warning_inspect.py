"""The ijspeert warning where a goal change is amplified; inspect's period and duration."""

import json
import warnings

import numpy as np
import pytest
from cli_helpers import REPO, SAMPLES, run

import dmpctl
from dmpctl.core.demo import Demo
from dmpctl.errors import DmpctlWarning


def test_loop_1_warns_and_a_goal_change_is_amplified_as_stated(tmp_path):
    r = run(
        "learn",
        "--library",
        tmp_path / "l.h5",
        SAMPLES / "strokes" / "loop_1.csv",
        "--name",
        "loop",
        "--formulation",
        "ijspeert",
    )
    assert r.exit_code == 0, r.stderr
    line = next(x for x in r.stderr.splitlines() if x.startswith("Warning: "))
    assert "loop_1.csv: dimension 'y': start and goal nearly coincide (g - x0 = 0.000436" in line
    assert "so a change of goal moves this dimension up to 98.8 times as far" in line
    assert line.endswith("(use the pastor formulation)")
    # the stated amplification: a 1 mm goal change moves the rollout by about 99 mm
    prim = dmpctl.load("loop", library=tmp_path / "l.h5")
    goal = prim.goal + np.array([0.0, 1e-3])
    a = prim.rollout(dmpctl.RolloutRequest()).path.x[:, 1]
    b = prim.rollout(dmpctl.RolloutRequest(goal=goal)).path.x[:, 1]
    assert np.abs(b - a).max() == pytest.approx(98.8e-3, rel=0.02)


def test_no_warning_where_the_goal_change_is_not_amplified_ten_times():
    t = np.linspace(0, 1, 200)
    # dimension b moves about 0.31 out and ends 0.04 from its start: amplified 7.7 times
    y = np.stack([t, 0.3 * np.sin(np.pi * t) + 0.04 * t], 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dmpctl.learn(Demo(t, y, names=("a", "b")), 20, formulation="ijspeert")
    y[:, 1] = 0.3 * np.sin(np.pi * t) + 0.02 * t  # 15.5 times
    with pytest.warns(DmpctlWarning, match=r"dimension 'b'.* up to 15.5 times as far"):
        dmpctl.learn(Demo(t, y, names=("a", "b")), 20, formulation="ijspeert")


def test_inspect_shows_period_and_duration_of_rhythmic_primitives():
    lib = REPO / "library" / "primitives.h5"
    text = run("inspect", "--library", lib).stdout.splitlines()
    header = text[0].split()
    assert header[4:6] == ["duration", "period"]
    wiping = next(r.split() for r in text if r.startswith("wiping "))
    arm = next(r.split() for r in text if r.startswith("arm_reach "))
    prim = dmpctl.load("wiping", library=lib)
    assert float(wiping[5]) == pytest.approx(prim.period, abs=5e-4)
    assert float(wiping[4]) == pytest.approx(prim.cycles * prim.period, abs=5e-4)
    assert arm[5] == "-"
    one = json.loads(run("inspect", "--library", lib, "wiping", "--json").stdout)
    assert one["period"] == prim.period and one["duration"] == prim.duration
    shown = run("inspect", "--library", lib, "wiping").stdout
    assert f"duration:       {prim.duration:g}" in shown
