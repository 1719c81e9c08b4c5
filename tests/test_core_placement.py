"""Optimized kernel placement (issue 9) and the automatic number of kernels."""

from __future__ import annotations

import numpy as np
import pytest
from cli_helpers import SAMPLES
from core_demos import smooth_demo

import dmpctl
from dmpctl.core.basis import PLACEMENTS, place_equal_time, place_kernels, widths_from_overlap
from dmpctl.core.defaults import DEFAULT_ALPHA, DEFAULT_GATE, DEFAULT_RIDGE
from dmpctl.core.demo import Demo
from dmpctl.core.discrete import placement_problem
from dmpctl.core.discrete.fit import DEFAULT_K, fit_samples
from dmpctl.core.discrete.kernel_search import learn_auto, movement_extent
from dmpctl.core.discrete.model import DMP
from dmpctl.core.discrete.quality import pooled_rmse
from dmpctl.core.discrete.rollout import rollout
from dmpctl.core.regression import solve_weights
from dmpctl.core.validation import parse_tolerance
from dmpctl.errors import DataError, UsageError
from dmpctl.io import read_demos

ALPHA = DEFAULT_ALPHA
D_DEFAULT = 2.0 * np.sqrt(DEFAULT_K)


def stroke(name: str) -> list[Demo]:
    return read_demos(SAMPLES / "strokes" / f"{name}.csv")


def demo_sets() -> dict[str, list[Demo]]:
    """Smooth synthetic demos (2-D and 7-D), sampled strokes and the pooled arm demos."""
    return {
        "smooth-2d": [smooth_demo(2, seed=11)],
        "smooth-7d": [smooth_demo(7, seed=12)],
        "stroke-s": stroke("s_1"),
        "stroke-w": stroke("w_2"),
        "arm-pooled": read_demos(SAMPLES / "arm_reach_place.csv"),
    }


DEMOS = demo_sets()


# -- never worse than equal spacing, and better where it can be --------------------------


@pytest.mark.parametrize("n_kernels", [10, 20, 30])
@pytest.mark.parametrize("name", list(DEMOS))
def test_never_worse_than_equal_spacing(name, n_kernels):
    demos = DEMOS[name]
    equal = pooled_rmse(dmpctl.learn(demos, n_kernels), demos)
    opt = dmpctl.learn(demos, n_kernels, placement="optimized")
    assert opt.kernels.placement == "optimized"
    assert pooled_rmse(opt, demos) <= equal


def test_optimized_is_much_better_on_smooth_demos():
    """At 10 kernels much better; at 20 still better (the tail signal made the equal-time
    baseline 6 to 7.5 times better there, the optimized kernels 1.3 to 1.5 times)."""
    ratios = {}
    for name in ("smooth-2d", "smooth-7d"):
        demos = DEMOS[name]
        for n in (10, 20):
            equal = pooled_rmse(dmpctl.learn(demos, n), demos)
            optimized = pooled_rmse(dmpctl.learn(demos, n, placement="optimized"), demos)
            ratios[name, n] = optimized / equal
    assert max(r for (_, n), r in ratios.items() if n == 10) < 0.1, ratios
    assert max(r for (_, n), r in ratios.items() if n == 20) < 0.8, ratios


@pytest.mark.parametrize("formulation", ["pastor", "ijspeert"])
def test_never_worse_on_the_criterion_without_demos(formulation):
    """Called without the demos, the result is no worse on the regression criterion."""
    demo = smooth_demo(3, seed=13)
    samples = [fit_samples(demo, formulation, DEFAULT_K, D_DEFAULT, ALPHA, DEFAULT_GATE)]
    reference = dmpctl.learn(demo, 20, formulation=formulation, overlap=0.8)
    args = (samples, reference, 20, ALPHA, 0.8, DEFAULT_RIDGE)
    full = placement_problem.build_problem(*args, decimate=False)
    kernels = place_kernels(
        "optimized", 20, ALPHA, overlap=0.8, samples=samples, reference=reference
    )
    equal = place_equal_time(20, ALPHA, overlap=0.8)

    def criterion(k):
        # The problem's targets are the samples' less the Pastor signal's share (the
        # reference's); the kernels' regressors are the gate q times their shares.
        w = solve_weights(k, full.s, full.F, "ridge", DEFAULT_RIDGE, full.z)
        r = full.position_error(full.F - full.z[:, None] * (k.means(full.s) @ w))
        return float(r @ r)

    assert criterion(kernels) <= criterion(equal)
    assert not np.array_equal(kernels.centers, equal.centers)


def test_ijspeert_never_worse():
    demos = [smooth_demo(2, seed=14)]
    for n in (10, 25):
        equal = pooled_rmse(dmpctl.learn(demos, n, formulation="ijspeert"), demos)
        opt = dmpctl.learn(demos, n, formulation="ijspeert", placement="optimized")
        assert pooled_rmse(opt, demos) <= equal


def test_never_worse_with_locally_weighted_regression():
    """learn checks the result with the weights of the regression it was asked for."""
    demo = smooth_demo(2, seed=22)

    def rmse(placement, n):
        return pooled_rmse(dmpctl.learn(demo, n, placement=placement, regression="lwr"), demo)

    for n in (10, 20):
        assert rmse("optimized", n) <= rmse("time", n)


def test_learn_with_lwr_never_worse():
    demo = smooth_demo(2, seed=23)
    equal = pooled_rmse(dmpctl.learn(demo, 20, regression="lwr"), demo)
    opt = dmpctl.learn(demo, 20, regression="lwr", placement="optimized")
    assert pooled_rmse(opt, demo) <= equal


def test_short_demo_many_kernels():
    """More kernels than the samples can constrain: learn densifies, and it still holds."""
    base = smooth_demo(2, seed=24)
    short = Demo(base.t[::50], base.y[::50])
    assert short.n_steps == 20
    for n in (5, 10, 30):
        equal = pooled_rmse(dmpctl.learn(short, n), short)
        assert pooled_rmse(dmpctl.learn(short, n, placement="optimized"), short) <= equal


def test_falls_back_to_equal_spacing_for_two_kernels():
    demo = smooth_demo(2, seed=15)
    opt = dmpctl.learn(demo, 2, placement="optimized")
    equal = dmpctl.learn(demo, 2)
    assert np.array_equal(opt.kernels.centers, equal.kernels.centers)
    assert np.array_equal(opt.weights, equal.weights)


# -- the kernels stay well formed ----------------------------------------------------------


@pytest.mark.parametrize("name", ["smooth-7d", "stroke-s"])
def test_kernels_respect_the_bounds(name):
    demos = DEMOS[name]
    n = 30
    k = dmpctl.learn(demos, n, placement="optimized").kernels
    u = -np.log(k.centers) / ALPHA
    assert u[0] == 0.0 and u[-1] == pytest.approx(1.0, abs=1e-12)
    gaps = np.diff(u)
    assert (gaps > 0).all()
    assert gaps.max() / gaps.min() <= np.exp(2 * placement_problem.GAP_BOUND) * (1 + 1e-9)
    # width factor relative to the overlap-derived width of the same centers
    b = -0.5 * np.log(k.widths / widths_from_overlap(k.centers, 0.8))
    assert b.min() >= -placement_problem.NARROW_BOUND - 1e-9
    assert b.max() <= placement_problem.WIDE_BOUND + 1e-9
    # no kernel narrower (in time) than 1.5 of the longest sample interval
    spread = 1.0 / (ALPHA * k.centers * np.sqrt(2.0 * k.widths))
    step = max(np.diff(d.t).max() / d.duration for d in demos)
    assert spread.min() >= placement_problem.MIN_SPREAD_SAMPLES * step * (1 - 1e-9)


def test_optimized_needs_the_demonstrations():
    with pytest.raises(UsageError, match="optimized kernel placement needs the demonstrations"):
        place_kernels("optimized", 10, ALPHA)
    assert "optimized" in PLACEMENTS
    with pytest.raises(UsageError) as e:
        place_kernels("optimised", 10, ALPHA)
    assert str(e.value) == "unknown kernel placement 'optimised' (known: optimized, phase, time)"


# -- determinism and reloading -------------------------------------------------------------


def test_deterministic_bit_for_bit():
    demos = DEMOS["smooth-7d"]
    a = dmpctl.learn(demos, 25, placement="optimized")
    dmpctl.learn(DEMOS["stroke-s"], 12, placement="optimized")  # other work in between
    b = dmpctl.learn(demos, 25, placement="optimized")
    for x, y in (
        (a.kernels.centers, b.kernels.centers),
        (a.kernels.widths, b.kernels.widths),
        (a.weights, b.weights),
    ):
        assert x.tobytes() == y.tobytes()


def test_reloaded_primitive_rolls_out_bit_identically(tmp_path):
    from dmpctl.catalog import primitive_from_record, record_from_primitive
    from dmpctl.storage import Library

    demo = DEMOS["smooth-2d"][0]
    dmp = dmpctl.learn(demo, 20, placement="optimized")
    assert not np.array_equal(dmp.kernels.centers, place_equal_time(20, ALPHA).centers)
    again = DMP.from_mapping(dmp.to_mapping())
    lib = Library(tmp_path / "lib.h5")
    lib.put_many({"opt": record_from_primitive(dmp, meta={})})
    stored = primitive_from_record(lib.get("opt"), where="opt")
    goal = demo.y[-1] + 0.3
    ref = rollout(dmp, goal=goal)
    for other in (again, stored):
        assert other.kernels.placement == "optimized"
        assert other.kernels.centers.tobytes() == dmp.kernels.centers.tobytes()
        assert other.kernels.widths.tobytes() == dmp.kernels.widths.tobytes()
        traj = rollout(other, goal=goal)
        assert traj.x.tobytes() == ref.x.tobytes()
        assert traj.v.tobytes() == ref.v.tobytes()


# -- generalization: no overfitting ----------------------------------------------------------

#: Optimized kernels may generalize at most this much worse than equally spaced ones.
GENERALIZATION_FACTOR = 1.5


@pytest.mark.parametrize("formulation", ["pastor", "ijspeert"])
def test_new_goal_from_a_noisy_demo_as_good_as_equal_spacing(formulation):
    """Learn from a noisy recording, roll out to a moved goal, compare with the clean movement.

    The reference is the clean demonstration learned with 100 equally spaced kernels and
    rolled out to the same new goal: narrow kernels fitted to the noise would show here.
    """
    clean = smooth_demo(3, n_steps=600, seed=16)
    rng = np.random.default_rng(17)
    extent = movement_extent(clean)
    noisy = Demo(clean.t, clean.y + rng.normal(0.0, 5e-5 * extent, clean.y.shape))
    reference = dmpctl.learn(clean, 100, formulation=formulation)
    goal = clean.y[-1] + 0.2 * np.ptp(clean.y, axis=0) * np.array([1.0, -1.0, 1.0])
    # The clean start at rest: only the forcing terms differ.
    start = {"x0": clean.y[0], "goal": goal, "v0": np.zeros(3)}
    target = rollout(reference, **start).x
    errors = {}
    for n in (20, 40):
        for placement in ("time", "optimized"):
            dmp = dmpctl.learn(noisy, n, formulation=formulation, placement=placement)
            x = rollout(dmp, **start).x
            errors[n, placement] = float(np.sqrt(np.mean((x - target) ** 2)))
        assert errors[n, "optimized"] <= GENERALIZATION_FACTOR * errors[n, "time"], errors


def test_held_out_stroke_as_good_as_equal_spacing():
    """Learn one stroke, roll out to another recording's start, goal and duration."""
    for letter in ("s", "w", "loop"):
        train = stroke(f"{letter}_1")
        test = stroke(f"{letter}_2")
        for n in (15, 30):
            err = {}
            for placement in ("time", "optimized"):
                dmp = dmpctl.learn(train, n, placement=placement)
                err[placement] = pooled_rmse(dmp, test)
            assert err["optimized"] <= GENERALIZATION_FACTOR * err["time"], (letter, n, err)


# -- learn_auto ------------------------------------------------------------------------------


def test_learn_auto_returns_the_smallest_satisfying_number():
    demo = smooth_demo(2, seed=18)
    tol = 2e-4 * movement_extent(demo)
    dmp = learn_auto(demo, tol)
    n = dmp.n_kernels
    assert pooled_rmse(dmp, demo) <= tol
    assert n > 1
    assert pooled_rmse(dmpctl.learn(demo, n - 1), demo) > tol
    # the same learned primitive as learn with that number of kernels
    assert dmp.weights.tobytes() == dmpctl.learn(demo, n).weights.tobytes()


def test_learn_auto_relative_tolerance_and_placement():
    demos = stroke("s_1")
    extent = movement_extent(demos)
    value, relative = parse_tolerance("0.1%")
    dmp = learn_auto(demos, value, relative=relative, placement="optimized")
    n = dmp.n_kernels
    assert relative and value == pytest.approx(0.001)
    assert pooled_rmse(dmp, demos) <= 0.001 * extent
    assert pooled_rmse(dmpctl.learn(demos, n - 1, placement="optimized"), demos) > 0.001 * extent
    # the same tolerance in absolute terms gives the same number of kernels
    assert learn_auto(demos, 0.001 * extent, placement="optimized").n_kernels == n
    # and optimized placement needs fewer kernels than equal spacing
    assert learn_auto(demos, 0.001, relative=True).n_kernels > n


def test_learn_auto_passes_learn_options():
    demo = smooth_demo(2, seed=19)
    dmp = learn_auto(demo, 1e-3, relative=True, formulation="ijspeert", alpha=10.0)
    assert dmp.formulation == "ijspeert" and dmp.alpha == 10.0


def test_learn_auto_small_tolerance_is_a_data_error():
    demo = smooth_demo(2, seed=20)
    with pytest.raises(DataError) as e:
        learn_auto(demo, 1e-9, relative=True, max_kernels=12)
    msg = str(e.value)
    assert msg.startswith(
        "no number of kernels up to 12 reproduces the demonstrations within an RMSE of "
        "1e-07% of the extent ("
    )
    assert "was with 12 kernels (raise the tolerance or the maximum number of kernels)" in msg
    with pytest.raises(DataError, match=r"within an RMSE of 1e-12: the best, "):
        learn_auto(demo, 1e-12, max_kernels=5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"tolerance": 0.0}, "tolerance must be positive and finite, got 0.0"),
        ({"tolerance": float("nan")}, "tolerance must be positive and finite, got nan"),
        ({"tolerance": "1%"}, "tolerance must be a number, got '1%'"),
        ({"tolerance": 1e-3, "max_kernels": 0}, "max_kernels must be at least 1, got 0"),
        ({"tolerance": 1e-3, "max_kernels": 2.5}, "max_kernels must be an integer, got 2.5"),
        ({"tolerance": 1e-3, "n_kernels": 5}, "learn_auto chooses n_kernels itself"),
    ],
)
def test_learn_auto_usage_errors(kwargs, message):
    with pytest.raises(UsageError) as e:
        learn_auto(smooth_demo(2, seed=21), **kwargs)
    assert str(e.value).startswith(message)


def test_pooled_rmse_is_the_reported_rmse():
    from dmpctl.core.discrete.quality import reproduction_error

    demos = read_demos(SAMPLES / "arm_reach_place.csv")
    dmp = dmpctl.learn(demos, 15)
    assert pooled_rmse(dmp, demos[0]) == reproduction_error(dmp, demos[0]).rmse
    n = np.array([d.n_steps for d in demos])
    rmse = np.array([reproduction_error(dmp, d).rmse for d in demos])
    assert pooled_rmse(dmp, demos) == pytest.approx(np.sqrt(np.sum(n * rmse**2) / n.sum()))
    extents = [np.linalg.norm(np.ptp(d.y, axis=0)) for d in demos]
    assert movement_extent(demos) == pytest.approx(np.mean(extents))


# -- parse_tolerance -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("2%", (0.02, True)),
        ("0.001", (0.001, False)),
        (" 0.5 % ", (0.005, True)),
        ("1e-3", (0.001, False)),
        ("100%", (1.0, True)),
        (0.25, (0.25, False)),
    ],
)
def test_parse_tolerance(text, expected):
    value, relative = parse_tolerance(text)
    assert relative is expected[1]
    assert value == pytest.approx(expected[0], rel=1e-15)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "tolerance is empty: give a number (0.001) or a percentage of the extent (2%)"),
        ("  ", "tolerance is empty: give a number (0.001) or a percentage of the extent (2%)"),
        ("abc", "tolerance 'abc' is not a number or a percentage (e.g. 0.001 or 2%)"),
        ("%", "tolerance '%' is not a number or a percentage (e.g. 0.001 or 2%)"),
        ("2%%", "tolerance '2%%' is not a number or a percentage (e.g. 0.001 or 2%)"),
        ("1,5", "tolerance '1,5' is not a number or a percentage (e.g. 0.001 or 2%)"),
        ("inf", "tolerance 'inf' must be finite"),
        ("nan%", "tolerance 'nan%' must be finite"),
        ("0", "tolerance '0' must be positive"),
        ("-1e-3", "tolerance '-1e-3' must be positive"),
        ("-2%", "tolerance '-2%' must be positive"),
        ("150%", "tolerance '150%' must be at most 100%"),
        (True, "tolerance True is not a number or a percentage (e.g. 0.001 or 2%)"),
    ],
)
def test_parse_tolerance_errors(text, message):
    with pytest.raises(UsageError) as e:
        parse_tolerance(text)
    assert str(e.value) == message
