"""The gated forcing term (mapping version 2) and the ungated form it replaced (version 1)."""

import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import SAMPLES
from core_demos import smooth_demo

import dmpctl
from dmpctl.core import lti
from dmpctl.core.batch import envelope, peak
from dmpctl.core.defaults import DEFAULT_GATE
from dmpctl.core.discrete.endpoint import end_weights
from dmpctl.core.discrete.fit import fit_samples
from dmpctl.core.discrete.model import DMP
from dmpctl.core.discrete.quality import reproduction_error
from dmpctl.core.discrete.summary import batch_peaks
from dmpctl.core.primitive import BatchRequest
from dmpctl.errors import DataError, UsageError
from dmpctl.io import read_demos
from dmpctl.tasks.segment import segment_auto

DATA = Path(__file__).resolve().parent / "data"


def _fixtures():
    spec = importlib.util.spec_from_file_location("make_v1_fixtures", DATA / "make_v1_fixtures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("version", [1, 2])
def test_stored_primitives_roll_out_bit_for_bit_as_before(version):
    """Exports of the shipped library in mapping versions 1 (ungated) and 2 (linear_fast,
    before the tail signals), rolled out by today's code: the same bits as by their own."""
    fx = _fixtures()
    want = json.loads((DATA / f"v{version}_rollouts.json").read_text())
    got = {k: fx.digest(v) for k, v in fx.rollouts(version).items()}
    assert sorted(got) == sorted(want)
    for key in want:
        assert got[key] == want[key], key


# -- the gated form ---------------------------------------------------------------------------


def _demos():
    pour = read_demos(str(SAMPLES / "pour.csv"))[0]
    return {
        "smooth-2d": smooth_demo(2, seed=3),
        "smooth-7d": smooth_demo(7, seed=11, duration=1.0, n_steps=120),
        "stroke-s_1": read_demos(str(SAMPLES / "strokes" / "s_1.csv"))[0],
        "pour.2": segment_auto(pour).segments(pour)[1],  # 0.6 s, 61 samples
    }


DEMOS = _demos()


def _extent(y: np.ndarray) -> float:
    return float(np.linalg.norm(np.ptp(y, axis=0)))


@pytest.mark.parametrize("name", sorted(DEMOS))
@pytest.mark.parametrize("n_kernels", [10, 50])
@pytest.mark.parametrize("regression", ["ridge", "lwr"])
def test_settles_at_the_goal_by_T_and_stays_there(name, n_kernels, regression):
    demo = DEMOS[name]
    ext = _extent(demo.y)
    dmp = dmpctl.learn(demo, n_kernels, regression=regression)
    assert dmp.gate == DEFAULT_GATE
    T = dmp.tau
    moved = dmp.goal + 0.2 * np.ptp(demo.y, axis=0)
    for goal in (dmp.goal, moved):
        tr = dmpctl.rollout(dmp, goal=goal, t_end=3 * T, dt=T / 1000)
        err = np.linalg.norm(tr.x - goal, axis=1)
        k = int(np.argmin(np.abs(tr.t - T)))
        assert tr.t[k] == pytest.approx(T)
        assert err[k:].max() <= err[k] + 1e-6 * ext
        if goal is dmp.goal:
            assert err[k] <= 1e-4 * ext
    # After T the forcing term and the Pastor term are exactly 0: the free spring to g.
    s_after = np.exp(-dmp.alpha * np.array([1.0, 1.5, 3.0]))
    p, f = dmp.drive(s_after)
    assert np.array_equal(p, np.zeros(3)) and np.array_equal(f, np.zeros((3, dmp.n_dims)))


@pytest.mark.parametrize("name", sorted(DEMOS))
def test_tail_signals_reproduce_better_than_the_ungated_form(name):
    """The tails follow the deceleration into the goal (dmpctl.core.gating): with the end
    rows, the default form reproduces each demo no worse than the ungated alpha = 4.6 form
    (which ends off its goal), and at 10 kernels no worse than without tails."""
    demo = DEMOS[name]
    for n in (10, 20, 50):
        tail = reproduction_error(dmpctl.learn(demo, n), demo).rmse
        ungated = reproduction_error(dmpctl.learn(demo, n, gate="phase", alpha=4.6), demo).rmse
        assert tail <= ungated, n
        if n == 10:
            fast = reproduction_error(dmpctl.learn(demo, n, gate="linear_fast"), demo).rmse
            assert tail <= fast


@pytest.mark.parametrize("n", [401, 1000])
def test_end_rows_are_the_exact_rollouts_end_state(n):
    """The end-state functional on n nodes (dmpctl.core.discrete.endpoint.end_weights)
    against the exact stepping of dmpctl.core.lti with the input's true derivatives on a
    grid 16 times as fine (the continuous solution to 1e-12), for inputs like the regressors:
    a kernel-like bump, a tail signal (1 - u) u^24 with its kink at u = 1, and a constant;
    from a nonzero start."""
    K, D = 156.25, 25.0
    m = 16 * (n - 1) + 1
    u = np.linspace(0.0, 1.0, m)
    F = np.stack([np.exp(-((u - 0.7) ** 2) / 0.002), (1 - u) * u**24, np.ones(m)], axis=1)
    dF = np.stack([-(u - 0.7) / 0.001 * F[:, 0], 24 * u**23 - 25 * u**24, np.zeros(m)], axis=1)
    z0 = (np.array([0.3, -1.0, 2.0]), np.array([1.5, 0.0, -0.5]))
    b = lti.step_inputs(lti.hermite_step(K, D, 1.0 / (m - 1)), F, dF)
    x, v = lti.propagate(K, D, 1.0 / (m - 1), z0[0], z0[1], b)
    C, end = end_weights(K, D, n)
    got = C @ F[::16] + end @ np.stack(z0)
    np.testing.assert_allclose(got[0], x[-1], rtol=0, atol=1e-10 * np.abs(x).max())
    np.testing.assert_allclose(got[1], v[-1], rtol=0, atol=1e-10 * np.abs(v).max())


@pytest.mark.parametrize("name", sorted(DEMOS))
def test_weights_stay_within_the_scale_of_their_targets(name):
    demo = DEMOS[name]
    gated = dmpctl.learn(demo, 50)
    f = fit_samples(demo, "pastor", gated.K, gated.D, gated.alpha, gated.gate).f_target
    assert np.abs(gated.weights).max() < 100 * np.abs(f).max()
    # The ungated form at alpha 15 divides the last targets by s(T) = 3e-7.
    old = dmpctl.learn(demo, 50, gate="phase", alpha=15.0)
    f_old = fit_samples(demo, "pastor", old.K, old.D, 15.0).f_target
    assert np.abs(old.weights).max() > 1e3 * np.abs(f_old).max()


def test_the_fast_summary_is_the_batch_rollout():
    dmp = dmpctl.learn(DEMOS["smooth-7d"], 20)
    goals = dmp.goal + np.linspace(-0.3, 0.3, 5)[:, None]
    req = BatchRequest(goals=goals)
    fast = batch_peaks(dmp, req)
    full = dmp.rollout_batch(req).traj
    for key, series in (("acc", full.a), ("vel", full.v)):  # bounds between the samples
        rolled = envelope(np.ascontiguousarray(np.swapaxes(series, 1, 2)), axis=2)
        np.testing.assert_allclose(fast[key].peak, rolled.peak, rtol=1e-12)
        assert (fast[key].peak >= peak(np.abs(series), axis=1)).all()
    assert np.array_equal(fast["final_error"], np.abs(full.x[:, -1] - goals).max(axis=1))


def test_a_grid_off_the_kink_at_T_is_still_exact():
    """q = 1 - u has a kink at u = 1: a grid that does not land on T (a task's) splits the
    step across it (dmpctl.core.lti.split_step); a 7 times finer grid agrees to 1e-8 (without
    the split: 2.6e-7 of the extent at T / 333)."""
    dmp = dmpctl.learn(DEMOS["smooth-2d"], 30)
    ext = _extent(DEMOS["smooth-2d"].y)
    T = dmp.tau
    for h in (T / 333.3, T / 97.1):
        off = dmpctl.rollout(dmp, grid=np.arange(0, 2 * T, h))
        fine = dmpctl.rollout(dmp, grid=np.arange(0, 2 * T, h / 7))
        n = off.n_steps
        assert np.abs(off.x - fine.x[::7][:n]).max() < 1e-8 * ext
        assert np.abs(off.a - fine.a[::7][:n]).max() < 1e-6 * np.abs(fine.a).max()


def test_mapping_versions():
    dmp = dmpctl.learn(DEMOS["smooth-2d"], 20)
    m = dmp.to_mapping()
    assert m["version"] == 3 and m["gate"] == DEFAULT_GATE == "linear_tail"
    assert m["pastor_weights"].shape == (2,) and m["tail_weights"].shape == (1, 2)
    back = DMP.from_mapping(m)
    assert np.array_equal(dmpctl.rollout(back).x, dmpctl.rollout(dmp).x)
    for key in ("gate", "pastor_weights", "tail_weights"):
        bad = {k: v for k, v in m.items() if k != key}
        with pytest.raises(DataError, match=f"^p: discrete primitive is missing {key}$"):
            DMP.from_mapping(bad, "p")
    with pytest.raises(DataError, match=r"^p: unknown gate 'linear_fast' \(known: linear_tail\)$"):
        DMP.from_mapping({**m, "gate": "linear_fast"}, "p")  # version 3 has tails
    with pytest.raises(DataError, match=r"^p: pastor_weights must have shape \(2,\), got \(3,\)$"):
        DMP.from_mapping({**m, "pastor_weights": np.zeros(3)}, "p")
    with pytest.raises(DataError, match=r"^p: tail_weights must have shape \(1, 2\), got \(3, 2\)"):
        DMP.from_mapping({**m, "tail_weights": np.zeros((3, 2))}, "p")
    with pytest.raises(DataError, match="^p: unsupported discrete primitive version 4$"):
        DMP.from_mapping({**m, "version": 4}, "p")
    # Version 2: gated without tails, written back as version 2 without tail_weights.
    v2 = dmpctl.learn(DEMOS["smooth-2d"], 20, gate="linear_fast").to_mapping()
    assert v2["version"] == 2 and "tail_weights" not in v2
    assert DMP.from_mapping(v2).tail_weights is None
    with pytest.raises(DataError, match=r"^p: unknown gate 'phase' \(known: linear, "):
        DMP.from_mapping({**v2, "gate": "phase"}, "p")  # version 2 is always gated
    with pytest.raises(DataError, match=r"^p: unknown gate 'linear_tail' \(known: linear, "):
        DMP.from_mapping({**v2, "gate": "linear_tail"}, "p")  # and has no tails
    with pytest.raises(
        UsageError, match=r"^tail_weights of gate 'linear_tail': shape \(1, 2\), got None$"
    ):
        dataclasses.replace(dmp, tail_weights=None)
    with pytest.raises(
        UsageError, match=r"^tail_weights of gate 'linear_fast': none, got \(1, 2\)$"
    ):
        dataclasses.replace(dmp, gate="linear_fast")
    # A version-1 primitive is written back as version 1, without the new keys.
    old = dmpctl.learn(DEMOS["smooth-2d"], 20, gate="phase", alpha=15.0).to_mapping()
    assert old["version"] == 1 and "gate" not in old and "pastor_weights" not in old
    assert DMP.from_mapping(old).gate == "phase"


def test_a_short_segment_reproduces_its_peak_acceleration():
    """pour.2 (0.6 s) at 20 kernels: the ungated alpha-15 form rippled to 2.9x the demo's peak
    acceleration; the gated one is within 5% (bench/results.md, "Fidelity")."""
    from dmpctl.core.derivatives import velocity_acceleration

    demo = DEMOS["pour.2"]
    t = demo.t - demo.t[0]
    _, a_demo = velocity_acceleration(t, demo.y)
    dmp = dmpctl.learn(demo, 20)
    T = dmp.tau
    rep = dmpctl.rollout(dmp, x0=demo.y[0], goal=demo.y[-1], duration=T, dt=T / 600)
    assert np.abs(rep.a).max() == pytest.approx(np.abs(a_demo).max(), rel=0.05)
    old = dmpctl.learn(demo, 20, gate="phase", alpha=15.0)
    ripple = dmpctl.rollout(old, x0=demo.y[0], goal=demo.y[-1], duration=T, dt=T / 600)
    assert np.abs(ripple.a).max() > 2 * np.abs(a_demo).max()
