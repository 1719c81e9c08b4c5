"""Rhythmic DMPs: period estimation, learning, exact rollout, modulation, storage."""

import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dmpctl.catalog import primitive_from_record, record_from_primitive
from dmpctl.core.demo import Demo
from dmpctl.core.rhythmic import (
    TWO_PI,
    RhythmicDMP,
    estimate_period,
    learn_rhythmic,
    place_von_mises,
    rhythmic_reproduction_error,
    rollout_rhythmic,
    rollout_rhythmic_batch,
)
from dmpctl.errors import DataError, UsageError
from dmpctl.io import read_demos

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"
WIPING_PERIOD = 1.25  # sample_data/README.md: "period exactly 1.25 s, 6 cycles"


@pytest.fixture(scope="module")
def wiping() -> Demo:
    return read_demos(str(SAMPLES / "wiping.csv"))[0]


@pytest.fixture(scope="module")
def dmp(wiping) -> RhythmicDMP:
    return learn_rhythmic(wiping)


def synthetic(period, noise, seed, *, cycles=5.3, dt=0.01, dims=2, jitter=0.0) -> Demo:
    """A two-harmonic periodic signal with white noise (seeded), optionally jittered times."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, cycles * period, dt)
    if jitter:
        t = t + rng.uniform(-jitter, jitter, t.shape) * dt
        t.sort()
    w = TWO_PI / period
    phases = rng.uniform(0, TWO_PI, (dims, 2))
    amps = rng.uniform(0.3, 1.0, (dims, 2)) * [1.0, 0.5]
    y = np.stack(
        [
            amps[i, 0] * np.sin(w * t + phases[i, 0])
            + amps[i, 1] * np.sin(2 * w * t + phases[i, 1])
            for i in range(dims)
        ],
        axis=1,
    )
    y += noise * rng.normal(size=y.shape)
    return Demo(t, y + rng.uniform(-1, 1, dims), source=f"synthetic-{seed}")


def rms(a) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


# -- period estimation ------------------------------------------------------------------------


def test_period_of_the_wiping_demo(wiping):
    period = estimate_period(wiping.t, wiping.y)
    assert abs(period - WIPING_PERIOD) <= 0.01 * WIPING_PERIOD  # the requirement: 1%
    assert abs(period - WIPING_PERIOD) <= 1e-6 * WIPING_PERIOD  # measured: 7e-11


@pytest.mark.parametrize("period", [0.23, 0.61, 1.0, 1.37, 2.9])
@pytest.mark.parametrize("noise", [0.02, 0.1, 0.3])
def test_period_of_noisy_synthetic_signals(period, noise):
    demo = synthetic(period, noise, seed=int(period * 100) + int(noise * 1000))
    estimate = estimate_period(demo.t, demo.y)
    assert abs(estimate - period) <= 0.01 * period


@pytest.mark.parametrize("seed", range(8))
def test_period_is_sub_sample_precise(seed):
    """A period of 123.4567 samples, little noise: far better than one sample (0.8%)."""
    period = 1.234567
    demo = synthetic(period, 0.01, seed, cycles=6.0)
    assert abs(estimate_period(demo.t, demo.y) - period) <= 2e-4 * period


def test_period_on_a_non_uniform_grid():
    demo = synthetic(0.8, 0.05, seed=3, jitter=0.3)
    assert abs(estimate_period(demo.t, demo.y) - 0.8) <= 0.01 * 0.8


def test_period_of_a_one_dimensional_signal_with_a_strong_second_harmonic():
    t = np.arange(0, 6.0, 0.01)
    y = 0.3 * np.sin(TWO_PI * t / 1.5) + np.sin(2 * TWO_PI * t / 1.5 + 0.4)
    assert abs(estimate_period(t, y) - 1.5) <= 1e-3 * 1.5


def reach_demo() -> Demo:
    t = np.linspace(0.0, 3.0, 301)
    u = t / 3.0
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    return Demo(t, np.stack([0.2 + 0.3 * s, -0.1 * s], axis=1), source="reach.csv")


def test_a_reach_is_not_periodic():
    demo = reach_demo()
    msg = (
        "reach.csv: no periodic motion found (fewer than 2 cycles: no repetition at lags "
        "up to 1.5 s in the 3 s demonstration)"
    )
    with pytest.raises(DataError) as e:
        estimate_period(demo.t, demo.y, where=demo.source)
    assert str(e.value) == msg
    with pytest.raises(DataError) as e:
        learn_rhythmic(demo)
    assert str(e.value) == msg


def test_the_sample_pose_demo_is_not_periodic():
    demo = read_demos(str(SAMPLES / "ee_pose.csv"))[0]
    with pytest.raises(DataError, match=r"^.*ee_pose\.csv: no periodic motion found \(fewer"):
        learn_rhythmic(demo)


def test_a_still_demo_is_not_periodic():
    demo = Demo(np.linspace(0, 2, 50), np.full((50, 2), 0.3), source="still.csv")
    with pytest.raises(DataError) as e:
        learn_rhythmic(demo)
    assert str(e.value) == "still.csv: no periodic motion found (the demonstration does not move)"


def test_noise_is_not_periodic():
    rng = np.random.default_rng(5)
    demo = Demo(np.arange(400) * 0.01, rng.normal(size=(400, 2)), source="noise.csv")
    with pytest.raises(DataError) as e:
        learn_rhythmic(demo)
    assert str(e.value).startswith(
        "noise.csv: no periodic motion found (weak repetition: the best autocorrelation peak is "
    )
    assert str(e.value).endswith(", below 0.5)")


def test_one_and_a_half_cycles_are_not_enough():
    demo = synthetic(1.0, 0.0, seed=1, cycles=1.5)
    with pytest.raises(DataError, match=r"no periodic motion found \(fewer than 2 cycles"):
        estimate_period(demo.t, demo.y)


def test_a_given_period_skips_the_estimate_but_needs_one_cycle(wiping):
    dmp = learn_rhythmic(wiping, period=1.25)
    assert dmp.period == 1.25
    short = Demo(wiping.t[:100], wiping.y[:100], source="short.csv")
    with pytest.raises(DataError) as e:
        learn_rhythmic(short, period=1.25)
    assert str(e.value) == (
        "short.csv: the demonstration (0.99 s) is shorter than one period (1.25 s)"
    )


# -- learning and reproduction ----------------------------------------------------------------


def test_learned_meta_parameters(dmp, wiping):
    assert dmp.kind == "rhythmic"
    assert dmp.n_dims == 2 and dmp.names == ("x", "y") and dmp.n_kernels == 50
    assert dmp.seconds_per_radian == pytest.approx(WIPING_PERIOD / TWO_PI, rel=1e-7)
    assert dmp.cycles == pytest.approx(6.0, rel=1e-6)
    assert dmp.dt == pytest.approx(0.01)
    # anchor: the centre of x = 0.50 + ..., y = 0 + ...; amplitude sqrt(2) rms about it
    np.testing.assert_allclose(dmp.anchor, [0.5, 0.0], atol=1e-6)
    np.testing.assert_allclose(dmp.amplitude, [np.hypot(0.12, 0.015), 0.04], rtol=1e-4)


def test_steady_cycle_reproduces_the_wiping_demo(dmp, wiping):
    """Stated bound: RMSE <= 1 um (the CSV holds 6 decimals, +-0.5 um; measured 0.22 um)."""
    traj = rollout_rhythmic(dmp)
    assert traj.n_steps == wiping.n_steps
    np.testing.assert_allclose(traj.t, wiping.t - wiping.t[0], atol=1e-12)
    assert rms(traj.x - wiping.y) <= 1e-6
    assert np.abs(traj.x - wiping.y).max() <= 2e-6
    q = rhythmic_reproduction_error(dmp, wiping)
    assert q.rmse <= 1e-6 and q.max_error <= 2e-6


def test_reproduction_of_a_noisy_demo_is_bounded_by_the_noise():
    noise = 0.01
    demo = synthetic(0.9, noise, seed=2, cycles=8.0)
    dmp = learn_rhythmic(demo)
    clean = synthetic(0.9, 0.0, seed=2, cycles=8.0)
    err = rollout_rhythmic(dmp).x - clean.y
    # Averaging 8 cycles: well below the noise itself.
    assert rms(err) <= 0.5 * noise


def test_lwr_regression_is_supported(wiping):
    dmp = learn_rhythmic(wiping, 100, regression="lwr", overlap=0.5)
    assert dmp.regression == "lwr"
    assert rms(rollout_rhythmic(dmp).x - wiping.y) <= 2e-4  # measured 7.8e-5 m


def test_several_demos_at_different_phases_and_periods(wiping):
    """Later demos are phase-aligned to the first; each keeps its own period."""
    t = np.arange(0, 6.0, 0.01)

    def wipe(period, phase):
        w = TWO_PI / period
        x = 0.50 + 0.12 * np.sin(w * t + phase) + 0.015 * np.sin(2 * (w * t + phase) + 0.6)
        return Demo(t, np.stack([x, 0.04 * np.sin(2 * (w * t + phase))], axis=1))

    demos = [wipe(1.25, 0.0), wipe(1.2, 2.0), wipe(1.3, 4.5)]
    dmp = learn_rhythmic(demos)
    assert dmp.period == pytest.approx(np.mean([1.25, 1.2, 1.3]), rel=1e-6)
    for d in demos:
        q = rhythmic_reproduction_error(dmp, d)
        assert q.rmse <= 1e-5, q


def test_exact_rollout_matches_an_ode_solver(dmp):
    """Independent reference: the transformation system solved by DOP853 to 1e-12."""
    tau = dmp.seconds_per_radian
    traj = rollout_rhythmic(dmp, n_cycles=2, x0=[0.45, 0.05], v0=[0.3, -0.2], dt=0.01)

    def rhs(t, z):
        x, v = z[:2], z[2:]
        f = dmp.forcing(np.array([t / tau]))[0]
        return np.concatenate(
            [v / tau, (dmp.K * (dmp.anchor - x) - dmp.D * v + dmp.amplitude * f) / tau]
        )

    z0 = np.concatenate([[0.45, 0.05], tau * np.array([0.3, -0.2])])
    sol = solve_ivp(
        rhs, (0, traj.t[-1]), z0, t_eval=traj.t, rtol=1e-12, atol=1e-13, method="DOP853"
    )
    np.testing.assert_allclose(traj.x, sol.y[:2].T, atol=1e-9)
    np.testing.assert_allclose(traj.v, sol.y[2:].T / tau, atol=1e-7)
    # acceleration is the right-hand side on the returned states
    f = dmp.forcing(traj.t / tau)
    a = (dmp.K * (dmp.anchor - traj.x) - dmp.D * tau * traj.v + dmp.amplitude * f) / tau**2
    np.testing.assert_allclose(traj.a, a, atol=1e-8 * np.abs(a).max())


# -- modulation -------------------------------------------------------------------------------


def test_amplitude_scales_the_oscillation_about_the_anchor(dmp):
    base = rollout_rhythmic(dmp)
    twice = rollout_rhythmic(dmp, amplitude=2.0)
    np.testing.assert_allclose(
        twice.x - dmp.anchor, 2.0 * (base.x - dmp.anchor), rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(twice.v, 2.0 * base.v, atol=1e-13)
    np.testing.assert_allclose(twice.a, 2.0 * base.a, atol=1e-10)
    per_dim = rollout_rhythmic(dmp, amplitude=[0.5, 3.0])
    np.testing.assert_allclose(
        per_dim.x - dmp.anchor, [0.5, 3.0] * (base.x - dmp.anchor), atol=1e-15
    )
    flat = rollout_rhythmic(dmp, amplitude=0.0)
    np.testing.assert_allclose(flat.x, np.broadcast_to(dmp.anchor, flat.x.shape), atol=1e-15)


def test_period_change_stretches_the_same_shape(dmp):
    base = rollout_rhythmic(dmp, n_cycles=3)
    slow = rollout_rhythmic(dmp, n_cycles=3, period=2 * dmp.period, dt=2 * dmp.dt)
    assert slow.n_steps == base.n_steps
    np.testing.assert_allclose(slow.t, 2 * base.t, rtol=1e-15)
    np.testing.assert_allclose(slow.x, base.x, atol=1e-13)
    np.testing.assert_allclose(slow.v, base.v / 2, atol=1e-12)
    np.testing.assert_allclose(slow.a, base.a / 4, atol=1e-10)
    # On its own time grid the slow one is periodic with the new period.
    slow = rollout_rhythmic(dmp, n_cycles=3, period=2.5, dt=0.01)
    k = 250
    np.testing.assert_allclose(slow.x[k:], slow.x[:-k], atol=1e-9)


def test_anchor_shifts_the_oscillation(dmp):
    base = rollout_rhythmic(dmp)
    moved = rollout_rhythmic(dmp, anchor=dmp.anchor + [0.1, -0.2])
    np.testing.assert_allclose(moved.x, base.x + [0.1, -0.2], atol=1e-14)
    np.testing.assert_array_equal(moved.v, base.v)


def test_duration_and_cycles(dmp):
    assert rollout_rhythmic(dmp, duration=2.0, dt=0.01).t[-1] == pytest.approx(2.0)
    assert rollout_rhythmic(dmp, n_cycles=2).t[-1] == pytest.approx(2 * dmp.period)
    assert rollout_rhythmic(dmp, n_cycles=1, period=0.5).t[-1] == pytest.approx(0.5)
    with pytest.raises(UsageError, match="give duration or n_cycles, not both"):
        rollout_rhythmic(dmp, duration=2.0, n_cycles=2)


def test_phase_offsets_the_cycle(dmp):
    base = rollout_rhythmic(dmp, n_cycles=2, dt=dmp.period / 100)
    shifted = rollout_rhythmic(dmp, n_cycles=1, dt=dmp.period / 100, phase=TWO_PI * 0.25)
    np.testing.assert_allclose(shifted.x, base.x[25:126], atol=1e-9)


# -- convergence onto the limit cycle ---------------------------------------------------------


@pytest.mark.parametrize(
    "start",
    [
        {"x0": [0.5, 0.0]},  # at rest at the anchor
        {"x0": [0.0, 0.0]},  # at rest far away
        {"x0": [0.9, -0.4], "v0": [2.0, 3.0]},  # a perturbed, moving state
        {"v0": [-1.0, 0.5]},  # on the cycle's position with a wrong velocity
    ],
)
def test_converges_onto_the_limit_cycle(dmp, start):
    cycle = rollout_rhythmic(dmp, n_cycles=3)
    traj = rollout_rhythmic(dmp, n_cycles=3, **start)
    if "x0" in start:
        np.testing.assert_allclose(traj.x[0], start["x0"], atol=1e-15)
    np.testing.assert_allclose(traj.v[0], start.get("v0", [0.0, 0.0]), atol=1e-12)
    err = np.abs(traj.x - cycle.x).max(axis=1)
    per = int(round(dmp.period / dmp.dt))
    assert err[0] > 1e-3 or "x0" not in start or np.allclose(start["x0"], cycle.x[0], atol=1e-3)
    # the deviation decays like exp(-D u / 2): gone within one cycle, and it never grows back
    assert err[per:].max() <= 1e-10
    assert np.all(np.diff(np.maximum.accumulate(err[::-1])[::-1]) <= 1e-15)


def test_convergence_with_low_damping(wiping):
    """A softer system converges more slowly but still onto the same limit cycle."""
    dmp = learn_rhythmic(wiping, K=25.0, D=5.0)
    assert rms(rollout_rhythmic(dmp).x - wiping.y) <= 1e-6
    cycle = rollout_rhythmic(dmp, n_cycles=12)
    rest = rollout_rhythmic(dmp, n_cycles=12, x0=dmp.anchor)
    err = np.abs(rest.x - cycle.x).max(axis=1)
    per = int(round(dmp.period / dmp.dt))
    assert err[:per].max() > 0.01  # starting at rest, it is far off the cycle at first
    assert err[-per:].max() <= 1e-9


# -- batches ----------------------------------------------------------------------------------


def test_batch_equals_single_rollouts(dmp):
    anchors = np.array([[0.5, 0.0], [0.4, 0.1], [0.6, -0.1]])
    amps = np.array([1.0, 0.5, 2.0])
    x0 = np.array([[0.5, 0.0], [0.3, 0.3], [0.7, 0.0]])
    batch = rollout_rhythmic_batch(dmp, anchors=anchors, amplitudes=amps, x0=x0, n_cycles=2)
    assert batch.x.shape == (3, batch.t.shape[0], 2)
    for i in range(3):
        one = rollout_rhythmic(dmp, anchor=anchors[i], amplitude=amps[i], x0=x0[i], n_cycles=2)
        np.testing.assert_allclose(batch.x[i], one.x, atol=1e-15)
        np.testing.assert_allclose(batch.v[i], one.v, atol=1e-13)
        np.testing.assert_allclose(batch.a[i], one.a, atol=1e-10)
    same = rollout_rhythmic_batch(dmp, amplitudes=[1.0, 2.0])
    assert same.x.shape[0] == 2
    with pytest.raises(UsageError, match="different numbers of runs"):
        rollout_rhythmic_batch(dmp, anchors=anchors, amplitudes=[1.0, 2.0])


# -- storage ----------------------------------------------------------------------------------


def test_mapping_holds_plain_values_only(dmp):
    m = dmp.to_mapping()
    assert m["version"] == 1 and type(m["version"]) is int
    for key, value in m.items():
        assert type(value) in (np.ndarray, float, str, tuple, int), key
        if isinstance(value, np.ndarray):
            assert value.dtype == np.float64
        if isinstance(value, tuple):
            assert all(type(s) is str for s in value)


def test_mapping_round_trip_gives_bit_identical_rollouts(dmp, tmp_path):
    from dmpctl.storage import Library

    lib = Library(tmp_path / "lib.h5")
    lib.put("wipe", record_from_primitive(dmp, meta={"tags": ["rhythmic"]}))
    back = primitive_from_record(lib.get("wipe"), where="lib.h5: wipe")
    assert isinstance(back, RhythmicDMP)
    assert lib.summary("wipe")["n_kernels"] == 50
    for kw in ({}, {"amplitude": 1.5, "period": 2.0, "x0": [0.4, 0.1]}):
        a, b = rollout_rhythmic(dmp, **kw), rollout_rhythmic(back, **kw)
        for u, v in ((a.x, b.x), (a.v, b.v), (a.a, b.a)):
            assert np.array_equal(u, v)
    again = RhythmicDMP.from_mapping(dmp.to_mapping())
    assert np.array_equal(rollout_rhythmic(again).x, rollout_rhythmic(dmp).x)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"weights": None}, "p: rhythmic primitive is missing weights"),
        ({"version": 2}, "p: unsupported rhythmic primitive version 2"),
        ({"weights": np.zeros(5)}, "p: weights must have shape (n, n), got (5,)"),
        ({"centers": np.zeros(3)}, "p: centers must have shape (50,), got (3,)"),
        ({"anchor": np.zeros(3)}, "p: anchor must have shape (2,), got (3,)"),
        ({"amplitude": np.array([1.0, np.nan])}, "p: amplitude contains NaN or inf"),
        ({"widths": -np.ones(50)}, "p: widths must be positive, got -1.0"),
        ({"names": ("x",)}, "p: names must have 2 entries, got 1"),
        ({"period": -1.0}, "p: period must be positive and finite, got -1.0"),
        ({"K": "stiff"}, "p: K must be a number, got 'stiff'"),
    ],
)
def test_malformed_mappings_are_refused(dmp, change, message):
    m = dmp.to_mapping()
    for k, v in change.items():
        if v is None:
            del m[k]
        else:
            m[k] = v
    with pytest.raises(DataError) as e:
        RhythmicDMP.from_mapping(m, where="p")
    assert str(e.value) == message


def test_kernels_and_options_are_validated(wiping):
    with pytest.raises(UsageError, match="number of kernels must be at least 1"):
        learn_rhythmic(wiping, 0)
    with pytest.raises(UsageError, match="kernel overlap must be between 0 and 1"):
        learn_rhythmic(wiping, overlap=1.0)
    with pytest.raises(UsageError, match="unknown regression 'svd'"):
        learn_rhythmic(wiping, regression="svd")
    with pytest.raises(UsageError, match="no demonstrations to learn from"):
        learn_rhythmic([])
    k = place_von_mises(8)
    np.testing.assert_allclose(k.centers, TWO_PI * np.arange(8) / 8)
    # neighbours cross at the requested overlap, half-way between centres
    mid = np.array([np.pi / 8])
    np.testing.assert_allclose(k.activations(mid)[0, :2], [0.8, 0.8])


def test_sparse_kernel_evaluation_equals_dense():
    k = place_von_mises(60, 0.5)
    assert k._window() is not None
    rng = np.random.default_rng(0)
    w = rng.normal(size=(60, 3))
    phi = np.linspace(-7.0, 20.0, 2001)
    f, df = k.forcing_and_derivative(phi, w)
    psi = k.activations(phi)
    dense = (psi @ w) / psi.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(f, dense, atol=1e-12)
    h = 1e-6
    fd = (k.forcing(phi + h, w) - k.forcing(phi - h, w)) / (2 * h)
    np.testing.assert_allclose(df, fd, atol=1e-5 * np.abs(df).max())


def test_sparse_phase_coverage_is_warned_about():
    """100 samples at 10 Hz of a 0.85 s period fall on 17 phases only (0.1 / 0.85 = 2 / 17)."""
    from dmpctl.errors import DmpctlWarning

    t = np.arange(0, 10, 0.1)
    demo = Demo(t, np.sin(TWO_PI * t / 0.85), source="coarse.csv")
    with pytest.warns(DmpctlWarning, match=r"^coarse.csv: the samples leave a gap of 0.37 rad"):
        learn_rhythmic(demo, period=0.85)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dmp = learn_rhythmic(demo, 12, period=0.85)  # 12 kernels: spacing 0.52 rad
    assert rhythmic_reproduction_error(dmp, demo, period=0.85).rmse <= 1e-3
