"""Limits hold in continuous time: a re-roll at dt/50 stays within what was fitted or judged.

On the shipped library (library/primitives.h5) the short segments of the pouring task
ripple between their samples; their sampled peak acceleration is low by about 1%.
"""

import csv
import io
import json

import numpy as np
import pytest
from cli_helpers import REPO, run

from dmpctl.catalog import load_primitive
from dmpctl.core.batch import PEAK_RTOL, envelope
from dmpctl.core.primitive import RolloutRequest
from dmpctl.storage import Library

SHIPPED = REPO / "library" / "primitives.h5"


@pytest.fixture(scope="module")
def shipped():
    return Library(SHIPPED)


def dense_peak_acc(prim, duration: float, goal=None) -> float:
    """The largest |a| of a rollout at dt/50 (the check a user would make)."""
    r = prim.rollout(RolloutRequest(duration=duration, goal=goal, dt=prim.dt / 50))
    return float(np.abs(r.path.a).max())


def test_envelope_bounds_a_signal_between_its_samples():
    # cos peaks between the samples of a coarse grid: the bound is above the continuous
    # peak and, on a grid fine enough (oversampling says how much), within PEAK_RTOL of it.
    w, t0 = 7.0, 0.0123
    coarse = np.linspace(0, 1, 21)
    e = envelope(np.stack([np.cos(w * (coarse - t0)), -2 * np.cos(w * (coarse - t0))], 1))
    assert (e.peak >= [1.0, 2.0]).all()
    assert e.upper[0] >= 1.0 and e.lower[1] <= -2.0 and e.upper[1] >= 2.0
    m = int(e.oversampling())
    assert m > 1
    fine = np.linspace(0, 1, 20 * m + 1)
    f = envelope(np.cos(w * (fine - t0)))
    assert 1.0 <= f.peak <= 1.0 + PEAK_RTOL
    assert int(f.oversampling()) == 1


@pytest.mark.parametrize("name", ["pour.5", "pour.2"])
def test_rollout_fit_limits_holds_at_dt_over_50(shipped, name):
    r = run("rollout", "--library", SHIPPED, name, "--max-acc", 2, "--fit-limits", "--json")
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["within_limits"] is True
    assert max(s["peak_acc"].values()) <= 2.0
    prim = load_primitive(shipped, name)
    assert dense_peak_acc(prim, s["duration"]) <= 2.0
    # the shortest admissible duration: the continuous peak scales with 1 / duration^2
    shortest = prim.duration * np.sqrt(dense_peak_acc(prim, prim.duration) / 2.0)
    assert shortest <= s["duration"] <= 1.01 * shortest


def test_rollout_judges_the_continuous_peak(shipped):
    # a limit between pour.5's sampled peak acceleration and its continuous one
    prim = load_primitive(shipped, "pour.5")
    true = dense_peak_acc(prim, prim.duration)
    sampled = float(np.abs(prim.rollout(RolloutRequest()).path.a).max())
    assert sampled < true
    r = run(
        "rollout", "--library", SHIPPED, "pour.5", "--max-acc", 0.5 * (true + sampled), "--json"
    )
    assert r.exit_code == 3
    s = json.loads(r.stdout)
    assert true <= max(s["peak_acc"].values()) <= true * (1 + PEAK_RTOL)


def test_generalize_fit_limits_reports_what_it_rolls_out(shipped):
    r = run(
        "generalize",
        "--library",
        SHIPPED,
        "pour.5",
        "--goal-grid",
        "panda_joint1=0.0:0.6:4",
        "--max-acc",
        2,
        "--fit-limits",
        "--summary",
        "-",
    )
    assert r.exit_code == 0, r.stderr
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    prim = load_primitive(shipped, "pour.5")
    acc = [f"peak_acc_{n}" for n in prim.names]
    for row in rows:
        assert row["within_limits"] == "true"
        goal = np.array([float(row[f"goal_{n}"]) for n in prim.names])
        T = float(row["duration"])
        true = dense_peak_acc(prim, T, goal)
        reported = max(float(row[c]) for c in acc)
        assert true <= 2.0
        assert true <= reported <= true * (1 + PEAK_RTOL)  # the peak of the rollout at T
        shortest = T * np.sqrt(true / 2.0)
        assert shortest <= T <= 1.01 * shortest


def test_rollout_hold_goes_on_at_rest(shipped):
    prim = load_primitive(shipped, "arm_reach")
    r = run("rollout", "--library", SHIPPED, "arm_reach", "--hold", 2)
    assert r.exit_code == 0, r.stderr
    rows = list(csv.reader(io.StringIO(r.stdout)))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    T = prim.duration
    assert data.shape[0] == int(round((T + 2.0) / prim.dt)) + 1
    assert data[-1, 0] == pytest.approx(T + 2.0, abs=1e-9)
    x = data[-1, [header.index(n) for n in prim.names]]
    v = data[-1, [header.index(f"{n}_vel") for n in prim.names]]
    extent = np.ptp(data[:, [header.index(n) for n in prim.names]], axis=0).max()
    assert np.abs(x - prim.goal).max() < 1e-3 * extent and np.abs(v).max() < 1e-3 * extent
    s = json.loads(run("rollout", "--library", SHIPPED, "arm_reach", "--hold", 2, "--json").stdout)
    assert s["duration"] == pytest.approx(T) and s["hold"] == pytest.approx(2.0)
    assert s["n_steps"] == data.shape[0]


def test_hold_after_fitting_and_bad_holds(shipped):
    args = ("rollout", "--library", SHIPPED, "pour.5", "--max-acc", 2, "--fit-limits")
    held = json.loads(run(*args, "--hold", 1, "--json").stdout)
    dt = held["dt"]  # the hold is rounded to the grid
    assert held["hold"] == pytest.approx(1.0, abs=0.5 * dt)
    assert (
        held["within_limits"]
        and held["n_steps"] == int(round(held["duration"] / dt + 1.0 / dt)) + 1
    )
    # the fitted movement, then the hold: within the limit over the whole rollout at dt/50
    prim = load_primitive(shipped, "pour.5")
    k = held["duration"] / prim.duration
    request = RolloutRequest(time_scale=k, t_end=held["duration"] + 1.0, dt=prim.dt / 50)
    assert np.abs(prim.rollout(request).path.a).max() <= 2.0
    r = run("rollout", "--library", SHIPPED, "arm_reach", "--hold", -1)
    assert r.exit_code == 2 and r.stderr == "Error: --hold must be zero or positive, got -1.0\n"
