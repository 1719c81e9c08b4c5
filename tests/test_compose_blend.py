"""Blending hand-overs without adding acceleration; a task's peaks are its continuous ones.

On the shipped library and examples/pour_new_cup.toml (blend 0.15 s), against the same
task with blend 0.
"""

import json
from dataclasses import replace

import numpy as np
import pytest
from cli_helpers import REPO, run

from dmpctl.core.batch import PEAK_RTOL
from dmpctl.storage import Library
from dmpctl.tasks import compose, load_primitives, read_task_file

SHIPPED = REPO / "library" / "primitives.h5"
CUP = REPO / "examples" / "pour_new_cup.toml"


@pytest.fixture(scope="module")
def cup():
    task = read_task_file(str(CUP))
    return task, load_primitives(Library(SHIPPED), task)


def one_sided_jerks(a: np.ndarray, k: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The jerk just before and just after sample k (second-order one-sided differences)."""
    left = (3 * a[k] - 4 * a[k - 1] + a[k - 2]) / (2 * h)
    right = (-3 * a[k] + 4 * a[k + 1] - a[k + 2]) / (2 * h)
    return left, right


def test_blending_adds_no_peak_acceleration_on_the_pouring_example(tmp_path):
    assert read_task_file(str(CUP)).blend == pytest.approx(0.15)
    blended = run("compose", "--library", SHIPPED, CUP, "--json")
    assert blended.exit_code == 0, blended.stderr
    plain_file = tmp_path / "plain.toml"
    plain_file.write_text(CUP.read_text().replace("blend = 0.15", "blend = 0.0"))
    plain = run("compose", "--library", SHIPPED, plain_file, "--json")
    assert plain.exit_code == 0, plain.stderr
    b, p = json.loads(blended.stdout), json.loads(plain.stdout)
    assert b["blend"] == pytest.approx(0.15) and p["blend"] == 0
    assert max(b["peak_acc"].values()) <= 1.05 * max(p["peak_acc"].values())
    assert b["max_jump"] == {"position": 0.0, "velocity": 0.0, "acceleration": 0.0}
    assert p["max_jump"]["acceleration"] > 0.05  # the jumps blending takes out


def test_blended_windows_have_continuous_jerk_at_both_ends(cup):
    task, prims = cup
    m = 16  # a fine grid, so that finite differences see the jerk
    blended = compose(task, prims, oversampling=m)
    plain = compose(replace(task, blend=0.0), prims, oversampling=m)
    h = blended.dt
    for bb, pb in zip(blended.boundaries, plain.boundaries, strict=True):
        k = int(round(pb.t / h))
        left, right = one_sided_jerks(plain.trajectory.a, k, h)
        unblended = np.abs(left - right).max()  # the jerk jump of the plain hand-over
        assert unblended > 50
        for edge in (bb.t, bb.t + bb.blend):
            left, right = one_sided_jerks(blended.trajectory.a, int(round(edge / h)), h)
            assert np.abs(left - right).max() < 0.05 * unblended


def test_a_tasks_peaks_are_those_of_its_continuous_trajectory(cup):
    task, prims = cup
    for t in (task, replace(task, blend=0.0)):
        s = compose(t, prims).summary("cup")
        dense = compose(t, prims, oversampling=64).trajectory
        for key, arr in (("peak_vel", dense.v), ("peak_acc", dense.a)):
            got = np.array(list(s[key].values()))
            true = np.abs(arr).max(axis=0)
            assert (got >= true).all() and (got <= true * (1 + 2 * PEAK_RTOL) + 1e-12).all()


def test_oversampling_keeps_the_layout(cup):
    task, prims = cup
    coarse, fine = compose(task, prims), compose(task, prims, oversampling=4)
    assert fine.dt == pytest.approx(coarse.dt / 4)
    assert np.array_equal(fine.trajectory.t[::4], coarse.trajectory.t)
    assert [b.t for b in fine.boundaries] == pytest.approx([b.t for b in coarse.boundaries])
    # the same trajectory: the rollouts' own grid dependence (their input's Hermite
    # interpolation, ~1e-7 rad here) and the hand-overs' jerks read from the samples
    np.testing.assert_allclose(fine.trajectory.x[::4], coarse.trajectory.x, atol=1e-6)
    np.testing.assert_allclose(fine.trajectory.a[::4], coarse.trajectory.a, atol=1e-3)
