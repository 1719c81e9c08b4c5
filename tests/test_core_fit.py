import warnings

import numpy as np
import pytest
from core_demos import min_jerk, smooth_demo

import dmpctl
from dmpctl.core.demo import Demo
from dmpctl.core.discrete.quality import reproduction_error
from dmpctl.errors import DataError, DmpctlWarning, UsageError


@pytest.mark.parametrize("n_dims", [1, 2, 7])
@pytest.mark.parametrize("formulation", ["pastor", "ijspeert"])
def test_reproduces_demo_within_kernel_error(n_dims, formulation):
    demo = smooth_demo(n_dims, seed=n_dims)
    dmp = dmpctl.learn(demo, 50, formulation=formulation)
    q = reproduction_error(dmp, demo)
    extent = np.ptp(demo.y, axis=0).max()
    assert q.rmse < 1e-3 * extent
    assert q.final_error < 1e-3 * extent


def test_no_one_sample_time_shift():
    demo = smooth_demo(2, n_steps=200, seed=3)
    traj = dmpctl.rollout(dmpctl.learn(demo, 50))
    err_aligned = np.sqrt(np.mean((traj.x - demo.y) ** 2))
    err_shifted = np.sqrt(np.mean((traj.x[1:] - demo.y[:-1]) ** 2))
    assert err_aligned < 0.1 * err_shifted


def test_ridge_beats_locally_weighted_regression():
    demo = smooth_demo(2, seed=4)
    ridge = reproduction_error(dmpctl.learn(demo, 50, regression="ridge"), demo)
    lwr = reproduction_error(dmpctl.learn(demo, 50, regression="lwr"), demo)
    assert ridge.rmse * 5 < lwr.rmse


def test_more_kernels_fit_better():
    demo = smooth_demo(2, seed=5)
    errs = [reproduction_error(dmpctl.learn(demo, n), demo).rmse for n in (5, 15, 50)]
    assert errs[0] > errs[1] > errs[2]


@pytest.mark.parametrize("placement", ["time", "phase"])
def test_placements_store_their_kernels(placement):
    dmp = dmpctl.learn(smooth_demo(2), 20, placement=placement)
    assert dmp.kernels.placement == placement
    assert dmp.kernels.centers.shape == (20,)
    if placement == "phase":
        assert np.allclose(np.diff(dmp.kernels.centers), np.diff(dmp.kernels.centers)[0])
    else:
        u = -np.log(dmp.kernels.centers) / dmp.alpha
        assert np.allclose(np.diff(u), 1 / 19)


def test_pooled_demos_learn_the_common_shape():
    base = smooth_demo(2, seed=6)
    demos = []
    for i, scale in enumerate((0.9, 1.0, 1.1)):
        t = np.linspace(0, base.duration * scale, 800 + 100 * i)
        y = np.stack([np.interp(t / scale, base.t, base.y[:, j]) for j in range(2)], 1)
        demos.append(Demo(t, y, names=base.names))
    dmp = dmpctl.learn(demos, 50)
    assert dmp.tau == pytest.approx(base.duration)
    q = reproduction_error(dmp, base)
    assert q.rmse < 2e-3 * np.ptp(base.y, axis=0).max()


def test_non_uniform_timestamps():
    rng = np.random.default_rng(7)
    t = np.sort(np.concatenate([[0.0, 2.0], rng.uniform(0, 2, 998)]))
    y = np.stack([min_jerk(t / 2), np.sin(np.pi * t / 2)], 1)
    demo = Demo(t, y)
    q = reproduction_error(dmpctl.learn(demo, 50), demo)
    assert q.rmse < 2e-3


def test_ijspeert_warns_when_start_equals_goal_and_never_nans():
    t = np.linspace(0, 1, 200)
    y = np.stack([min_jerk(t), np.sin(np.pi * t) * 0.3], 1)  # dim 1 returns to its start
    demo = Demo(t, y, names=("a", "b"), source="loop.csv")
    with pytest.warns(
        DmpctlWarning,
        match=r"loop.csv: dimension 'b': start and goal nearly "
        r"coincide .*\(use the pastor formulation\)",
    ):
        dmp = dmpctl.learn(demo, 30, formulation="ijspeert")
    assert np.isfinite(dmp.weights).all()
    assert np.all(dmp.weights[:, 1] == 0)
    traj = dmpctl.rollout(dmp, goal=[2.0, 0.5])
    assert np.isfinite(traj.x).all()


def test_pastor_handles_start_equal_goal():
    t = np.linspace(0, 1, 200)
    y = np.stack([min_jerk(t), np.sin(np.pi * t) * 0.3], 1)
    demo = Demo(t, y)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dmp = dmpctl.learn(demo, 30)
    q = reproduction_error(dmp, demo)
    assert q.rmse < 2e-3


@pytest.mark.parametrize(
    ("t", "y", "message"),
    [
        (np.zeros((5, 2)), np.zeros(5), r"t must have shape \(n_steps,\), got \(5, 2\)"),
        (np.arange(4.0), np.zeros(4), "demonstration has 4 samples; at least 5 are needed"),
        (np.arange(5.0), np.zeros((4, 2)), r"y must have shape \(n_steps, n_dims\) = \(5, d\)"),
        (
            np.arange(5.0),
            [0, 1, np.nan, 3, 4],
            r"y contains NaN or inf \(first at sample 2, "
            r"dimension 'y0'\)",
        ),
        ([0, 1, 2, np.inf, 4], np.zeros(5), r"t contains NaN or inf \(first at sample 3\)"),
        ([0, 1, 1, 2, 3], np.zeros(5), r"repeated timestamp at sample 2 \(t = 1.0 after 1.0\)"),
        ([0, 1, 3, 2, 4], np.zeros(5), r"decreasing timestamp at sample 3 \(t = 2.0 after 3.0\)"),
    ],
)
def test_demo_validation_messages(t, y, message):
    with pytest.raises(DataError, match=message):
        Demo(t, y)


def test_demo_errors_name_the_source():
    with pytest.raises(DataError, match=r"^arm.csv: demonstration has 3 samples"):
        Demo([0, 1, 2], [0, 1, 2], source="arm.csv")


def test_mismatched_demos_are_refused():
    a = smooth_demo(2)
    b = Demo(a.t, a.y, names=("x", "z"), source="b.csv")
    with pytest.raises(DataError, match=r"b.csv: dimensions \['x', 'z'\] differ from"):
        dmpctl.learn([a, b])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"formulation": "schaal"}, "unknown formulation 'schaal' \\(known: ijspeert, pastor\\)"),
        ({"regression": "gp"}, "unknown regression 'gp' \\(known: ridge, lwr\\)"),
        ({"placement": "random"}, "unknown kernel placement 'random'"),
        ({"n_kernels": 0}, "number of kernels must be at least 1, got 0"),
        ({"K": -1.0}, "K must be positive, got -1.0"),
    ],
)
def test_bad_learn_options(kwargs, message):
    with pytest.raises(UsageError, match=message):
        dmpctl.learn(smooth_demo(1), **kwargs)


def test_kernels_narrower_than_the_sample_spacing_do_not_oscillate():
    # 40 samples, 50 kernels: without densified regression points the kernels
    # between samples are unconstrained and the forcing term rings between them.
    t = np.linspace(0, 0.8, 40)
    y = np.stack([min_jerk(t / 0.8), 0.3 * np.sin(np.pi * t / 0.8) ** 2], 1)
    demo = Demo(t, y)
    peak = 9.3  # the demo's own peak acceleration, per s^2
    dmp = dmpctl.learn(demo, 50)
    fine = dmpctl.rollout(dmp, dt=1e-4, v0=np.zeros(2))
    # The sin^2 demo ends at rest with its peak acceleration, which a forcing term that
    # vanishes at T cannot keep: the rollout's acceleration falls to 0 over the last
    # samples, overshooting by about a quarter there (11.8), and nowhere else.
    assert np.abs(fine.a).max() < 1.3 * peak
    assert np.abs(fine.a[fine.t < 0.75]).max() < 1.1 * peak
    assert reproduction_error(dmp, demo).rmse < 2e-3
    # Phase placement crowds the kernels early and fits the end poorly, but stays bounded
    # (it reached ~1000 per s^2 before the regression points were densified).
    dmp = dmpctl.learn(demo, 50, placement="phase")
    fine = dmpctl.rollout(dmp, dt=1e-4, v0=np.zeros(2))
    assert np.abs(fine.a).max() < 5 * peak
