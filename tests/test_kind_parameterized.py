"""The parameterized kind (issue 21): per-demonstration DMPs and the regression from the query."""

from __future__ import annotations

import dataclasses
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from dmpctl import kinds
from dmpctl.core.demo import Demo
from dmpctl.core.parameterized import ParameterizedDMP
from dmpctl.core.primitive import BatchRequest, Primitive, RolloutRequest
from dmpctl.errors import DataError, DmpctlWarning, UsageError
from dmpctl.io import read_demos
from dmpctl.learn_parameterized import (
    QuerySpec,
    fit_gaussian_process,
    fit_parameterized,
    read_query_file,
)
from dmpctl.learning import LearnOptions, fit

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"
SHELF = sorted((SAMPLES / "shelf").glob("reach_*.csv"))
OPTS = LearnOptions(n_kernels=30)


def _generator():
    """sample_data/generate.py as a module (no __pycache__ written into sample_data/)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("shelf_generate", SAMPLES / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    before, sys.dont_write_bytecode = sys.dont_write_bytecode, True
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.dont_write_bytecode = before
    return mod


generate = _generator()


@pytest.fixture(scope="module")
def shelf() -> list[Demo]:
    return [read_demos(str(p))[0] for p in SHELF]


@pytest.fixture(scope="module")
def reach(shelf) -> ParameterizedDMP:
    return fit_parameterized(shelf, OPTS, QuerySpec(dims=("z",)))


def on_demo_time(traj, demo: Demo) -> np.ndarray:
    f = demo.t / demo.t[-1]
    frac = traj.t / traj.t[-1]
    return np.column_stack([np.interp(f, frac, traj.x[:, k]) for k in range(demo.n_dims)])


def test_the_sample_reaches_change_shape_with_the_shelf(shelf):
    # the arc over the edge rises more than the shelf: the higher the shelf, the more clearance
    clearance = [d.y[:, 2].max() - d.y[-1, 2] for d in shelf]
    assert len(shelf) == 8
    assert [d.n_steps for d in shelf] == [144, 158, 171, 185, 196, 211, 223, 242]  # README
    assert np.all(np.diff(clearance) > 0.005)
    assert [round(float(d.y[-1, 2]), 2) for d in shelf] == [
        round(h + 0.03, 2) for h in generate.SHELF_HEIGHTS
    ]


def test_it_is_a_primitive_of_the_registry(reach):
    assert isinstance(reach, Primitive)
    assert kinds.get("parameterized").primitive is ParameterizedDMP
    assert reach.names == ("x", "y", "z") and reach.query_names == ("z",)
    assert reach.n_kernels == 30 and len(reach.demos) == 8


def test_numpy_posterior_equals_sklearn_predict(reach):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    from dmpctl.core.parameterized.regression import JITTER

    post = reach._posterior
    m = reach.model
    kernel = ConstantKernel(m.constant, "fixed") * RBF(m.length_scales, "fixed") + WhiteKernel(
        m.noise, "fixed"
    )
    gpr = GaussianProcessRegressor(kernel, alpha=JITTER, optimizer=None, normalize_y=False)
    gpr.fit(post.data.u, post.data.residual)
    u = np.linspace(-2.5, 2.5, 41)[:, None]
    want_mean, want_std = gpr.predict(u, return_std=True)
    mean, std = post.residual_mean(u)
    scale = np.abs(want_mean).max()
    assert np.abs(mean - want_mean).max() <= 1e-9 * scale
    assert np.abs(std - np.atleast_2d(want_std.T)[0]).max() <= 1e-9


def test_the_fitted_hyperparameters_are_sklearns(shelf):
    rng = np.random.default_rng(0)
    u = np.linspace(-1.5, 1.5, 7)[:, None]
    y = np.column_stack([np.sin(2 * u[:, 0]), np.cos(u[:, 0])]) + rng.normal(0, 0.01, (7, 2))
    model, gpr = fit_gaussian_process(u, y)
    assert gpr.kernel_.k1.k1.constant_value == pytest.approx(model.constant, rel=1e-5)
    assert gpr.kernel_.k2.noise_level == pytest.approx(model.noise, rel=1e-5)
    ls = np.atleast_1d(gpr.kernel_.k1.k2.length_scale)
    np.testing.assert_allclose(ls, model.length_scales, rtol=1e-5)
    assert model.constant == float(f"{model.constant:.6g}")  # stored to 6 digits
    assert model.noise < 0.01  # a smooth function, not noise


@pytest.mark.parametrize("method", ["gp", "lwr"])
def test_left_out_reach_is_reproduced_and_ends_at_its_goal(shelf, method):
    held = 4  # an inner shelf
    train = [d for i, d in enumerate(shelf) if i != held]
    prim = fit_parameterized(train, OPTS, QuerySpec(dims=("z",), method=method))
    demo = shelf[held]
    r = prim.rollout(RolloutRequest(start=demo.y[0], goal=demo.y[-1]))
    extent = float(np.ptp(np.vstack([d.y for d in shelf]), axis=0).max())
    rmse = float(np.sqrt(np.mean((on_demo_time(r.traj, demo) - demo.y) ** 2)))
    assert rmse < 0.004  # the pooled primitive: 11 mm, the nearest demo's: 10 mm (bench)
    assert np.abs(r.traj.x[-1] - demo.y[-1]).max() <= 1e-3 * extent
    assert abs(r.traj.t[-1] - demo.t[-1]) < 0.05  # the duration is predicted too
    assert r.info["outside_range"] is False
    assert r.info["nearest_demo_distance"] == pytest.approx(0.08)


def test_rollouts_between_the_shelves_stay_between_the_demonstrations(reach, shelf):
    ys = np.stack([on_demo_time_grid(d, 200) for d in shelf])
    extent = float(np.ptp(np.vstack([d.y for d in shelf]), axis=0).max())
    zs = np.linspace(0.19, 0.73, 12)
    b = reach.rollout_batch(BatchRequest(goals=np.column_stack([np.full(12, 0.64), 0 * zs, zs])))
    for k in range(12):
        T = b.info["movement_duration"][k]
        x = np.column_stack(
            [np.interp(np.linspace(0, 1, 200), b.traj.t / T, b.traj.x[k, :, d]) for d in range(3)]
        )
        excess = np.maximum(np.maximum(x - ys.max(axis=0), ys.min(axis=0) - x), 0).max()
        assert excess <= 0.05 * extent
    assert np.all(np.diff(b.info["movement_duration"]) > 0)  # higher shelves take longer


def on_demo_time_grid(d: Demo, n: int) -> np.ndarray:
    f = np.linspace(0, 1, n)
    return np.column_stack([np.interp(f, d.t / d.t[-1], d.y[:, k]) for k in range(d.n_dims)])


def test_batch_runs_are_the_single_rollouts_on_one_grid(reach):
    goals = np.array([[0.64, 0.02, 0.25], [0.64, 0.02, 0.6]])
    b = reach.rollout_batch(BatchRequest(goals=goals))
    for k in range(2):
        one = reach.rollout(RolloutRequest(goal=goals[k], grid=b.traj.t))
        assert np.array_equal(one.traj.x, b.traj.x[k])
        assert one.info["predicted_std"] == b.info["predicted_std"][k]
    # the short run rests at its goal until the long one ends
    assert np.abs(b.traj.x[0, -1] - goals[0]).max() < 1e-5
    assert b.traj.t[-1] == pytest.approx(b.info["movement_duration"][1], abs=reach.dt)


def test_a_query_outside_the_range_warns_and_has_a_larger_std(reach):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inside = reach.rollout(RolloutRequest(goal=np.array([0.64, 0.02, 0.5])))
    with pytest.warns(DmpctlWarning, match="outside the demonstrated range of z"):
        outside = reach.rollout(RolloutRequest(goal=np.array([0.64, 0.02, 0.95])))
    assert outside.info["outside_range"] is True
    assert outside.info["predicted_std"] > 2 * inside.info["predicted_std"]
    assert outside.info["nearest_demo_distance"] == pytest.approx(0.95 - 0.74)


def test_a_query_option_sets_the_goal_it_stands_for(reach):
    r = reach.rollout(RolloutRequest(options={"query": np.array([0.4])}))
    assert r.goal[2] == 0.4 and r.info["query"] == {"z": 0.4}
    with pytest.raises(UsageError, match="give goal or query, not both"):
        reach.rollout(RolloutRequest(goal=r.goal, options={"query": np.array([0.4])}))


def test_mapping_round_trips_bit_for_bit(reach):
    m = reach.to_mapping()
    back = ParameterizedDMP.from_mapping(m, where="lib: reach")
    m2 = back.to_mapping()
    assert m.keys() == m2.keys()
    for k in m:
        assert np.array_equal(np.asarray(m[k]), np.asarray(m2[k])), k
    g = np.array([0.64, 0.02, 0.33])
    a = reach.rollout(RolloutRequest(goal=g)).traj.x
    assert np.array_equal(a, back.rollout(RolloutRequest(goal=g)).traj.x)


def test_a_bad_mapping_is_one_data_error(reach):
    m = reach.to_mapping()
    del m["gp_noise"]
    with pytest.raises(
        DataError, match=r"^lib: reach: parameterized primitive is missing gp_noise"
    ):
        ParameterizedDMP.from_mapping(m, where="lib: reach")
    m = reach.to_mapping()
    m["dmp_tau"] = m["dmp_tau"][:3]
    with pytest.raises(DataError, match=r"dmp_tau must have shape \(8,\), got \(3,\)"):
        ParameterizedDMP.from_mapping(m, where="lib: reach")


def test_optimized_placement_is_refused(shelf):
    with pytest.raises(DataError, match="kernels or gains than the first"):
        fit_parameterized(
            shelf[:3], dataclasses.replace(OPTS, placement="optimized"), QuerySpec(dims=("z",))
        )


def test_a_query_that_does_not_vary_is_refused(shelf):
    with pytest.raises(DataError, match="query dimension x does not vary"):
        fit_parameterized(shelf, OPTS, QuerySpec(dims=("x",)))


def test_query_file_written_by_pandas(tmp_path, shelf):
    pd = pytest.importorskip("pandas")
    path = tmp_path / "params.csv"
    pd.DataFrame({"shelf": generate.SHELF_HEIGHTS}).to_csv(path, index=False)
    prim = fit_parameterized(shelf, OPTS, QuerySpec(file=str(path)))
    assert prim.query_names == ("shelf",) and prim.source == "parameters"
    r = prim.rollout(RolloutRequest(options={"query": np.array([0.35])}))
    # no goal given: the predicted one, 3 cm above the shelf as every demonstration's
    assert abs(r.goal[2] - 0.38) < 0.002
    assert np.abs(r.traj.x[-1] - r.goal).max() < 1e-4
    (tmp_path / "short.csv").write_text("shelf\n0.1\nx\n")
    with pytest.raises(DataError, match=r"short.csv: line 3: not a number"):
        read_query_file(str(tmp_path / "short.csv"), 2)
    (tmp_path / "two.csv").write_text("shelf\n0.1\n0.2\n")
    with pytest.raises(DataError, match="2 queries for 8 demonstrations"):
        fit_parameterized(shelf, OPTS, QuerySpec(file=str(tmp_path / "two.csv")))


def test_learning_a_parameterized_kind_through_the_registry_is_refused(shelf):
    from dmpctl.learning import fit

    with pytest.raises(UsageError, match="parameterized primitives are learned with"):
        fit(shelf, dataclasses.replace(OPTS, kind="parameterized"))


def test_other_kinds_are_refused(shelf):
    with pytest.raises(UsageError, match="made of discrete DMPs, not rhythmic ones"):
        fit_parameterized(shelf, dataclasses.replace(OPTS, kind="rhythmic"), QuerySpec())


def test_each_demonstration_keeps_its_own_gated_fields(shelf, reach):
    """Gated (version-2) DMPs: the Pastor weights grow with the shelf's height and are
    stacked, stored and read back per demonstration, not taken from the first."""
    own = [fit([d], dataclasses.replace(OPTS, kind="discrete")) for d in shelf]
    wp = np.array([d.pastor_weights for d in reach.demos])
    assert reach.gated and {d.gate for d in reach.demos} == {own[0].gate} != {"phase"}
    assert np.array_equal(wp, np.array([d.pastor_weights for d in own]))
    assert np.ptp(wp[:, 2]) > 0.5  # z: 0.08 to 0.67 over the shelves
    m = reach.to_mapping()
    assert m["version"] == 2 and m["dmp_pastor_weights"].shape == (8, 3)
    assert m["dmp_dt"].shape == (8,)
    back = ParameterizedDMP.from_mapping(m)
    for a, b in zip(reach.demos, back.demos, strict=True):
        assert np.array_equal(a.pastor_weights, b.pastor_weights) and a.tau == b.tau


def test_the_predicted_dmp_has_the_regressed_pastor_weights(shelf, reach):
    """At a demonstration's own query the predicted DMP is near that demonstration's DMP,
    Pastor weights included (the regression's noise keeps it from being exact)."""
    wp = np.array([d.pastor_weights for d in reach.demos])
    for i, q in enumerate(reach.queries):
        p = reach.predict(q)
        assert np.abs(p.pastor_weights[0] - wp[i]).max() < 0.02 * np.ptp(wp[:, 2])
        assert np.array_equal(reach.dmp(p).pastor_weights, p.pastor_weights[0])


@pytest.mark.parametrize(
    ("field", "value"),
    [("gate", "linear"), ("alpha", 3.0), ("regression", "lwr"), ("units", ("m", "m", "mm"))],
)
def test_demonstrations_with_other_shared_fields_are_refused(reach, field, value):
    demos = list(reach.demos)
    other = {"tail_weights": None} if field == "gate" else {}  # linear has no tail signal
    demos[3] = dataclasses.replace(demos[3], **{field: value}, **other)
    with pytest.raises(DataError, match=rf"demonstration 4 .* than the first \({field} differs\)"):
        dataclasses.replace(reach, demos=tuple(demos))


def test_a_gated_and_an_ungated_demonstration_are_refused(reach):
    demos = list(reach.demos)
    demos[1] = dataclasses.replace(demos[1], gate="phase", pastor_weights=None, tail_weights=None)
    with pytest.raises(DataError, match=r"demonstration 2 .* \(gate differs\)"):
        dataclasses.replace(reach, demos=tuple(demos))


def test_a_version_1_mapping_is_refused(reach):
    m = {**reach.to_mapping(), "version": 1}
    with pytest.raises(
        DataError, match="^lib: reach: unsupported parameterized primitive version 1"
    ):
        ParameterizedDMP.from_mapping(m, where="lib: reach")


def test_the_rollout_step_is_the_median_sample_interval(reach):
    demos = tuple(
        dataclasses.replace(d, dt=0.01 * (1 + (i % 3))) for i, d in enumerate(reach.demos)
    )
    prim = dataclasses.replace(reach, demos=demos)
    assert prim.dt == 0.02 and prim.dmp(prim.predict(prim.query)).dt == 0.02
    back = ParameterizedDMP.from_mapping(prim.to_mapping())
    assert [d.dt for d in back.demos] == [d.dt for d in demos]
