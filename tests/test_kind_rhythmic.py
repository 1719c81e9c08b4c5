"""The rhythmic kind behind the primitive interface: requests, batches, hand-over, storage."""

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dmpctl import kinds
from dmpctl.core.demo import Demo
from dmpctl.core.primitive import (
    BatchRequest,
    LearnSettings,
    Primitive,
    RolloutRequest,
    State,
    state_at,
)
from dmpctl.core.rhythmic import (
    KIND,
    RhythmicDMP,
    learn_rhythmic,
    rhythmic_reproduction_error,
    rollout_rhythmic,
    rollout_rhythmic_batch,
)
from dmpctl.errors import DataError, UsageError
from dmpctl.io import read_demos

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"


@pytest.fixture(scope="module")
def wiping() -> Demo:
    return read_demos(str(SAMPLES / "wiping.csv"))[0]


@pytest.fixture(scope="module")
def dmp(wiping) -> RhythmicDMP:
    return learn_rhythmic(wiping)


def same(a, b) -> None:
    """Bit-for-bit equal trajectories."""
    for u, v in ((a.t, b.t), (a.x, b.x), (a.v, b.v), (a.a, b.a)):
        assert u.shape == v.shape and np.array_equal(u, v)


def vector(mapping: dict, names) -> np.ndarray:
    return np.array([mapping[n] for n in names])


# -- the interface ----------------------------------------------------------------------------


def test_a_rhythmic_dmp_is_a_primitive(dmp):
    assert isinstance(dmp, Primitive)
    assert RhythmicDMP.kind == "rhythmic"  # a class attribute, not a field
    assert "kind" not in {f.name for f in dataclasses.fields(RhythmicDMP)}
    assert [o.name for o in RhythmicDMP.rollout_options] == [
        "cycles",
        "amplitude",
        "anchor",
        "period",
    ]
    assert dmp.names == dmp.point_names == ("x", "y") and dmp.n_dims == 2
    assert dmp.units == ("", "") and dmp.n_kernels == 50


def test_goal_is_the_anchor_and_x0_where_a_default_rollout_starts(dmp):
    assert np.array_equal(dmp.goal, dmp.anchor)
    first = rollout_rhythmic(dmp).x[0]
    assert np.array_equal(dmp.x0, first)
    assert np.array_equal(dmp.rollout(RolloutRequest()).traj.x[0], dmp.x0)


def test_duration_is_the_demonstration_not_the_period(dmp, wiping):
    assert dmp.duration == dmp.cycles * dmp.period
    assert dmp.duration == pytest.approx(wiping.duration, rel=1e-9)
    assert dmp.listing() == {"duration": dmp.cycles * dmp.period, "period": dmp.period}


def test_the_registry_holds_the_kind(dmp, wiping):
    assert kinds.get("rhythmic") is KIND
    assert KIND.primitive is RhythmicDMP and KIND.matches is None
    assert KIND.settings == {"period", "K", "overlap", "regression"}
    learned = KIND.learn([wiping], LearnSettings())
    for key, value in learned.to_mapping().items():
        assert np.array_equal(value, dmp.to_mapping()[key]), key
    soft = KIND.learn([wiping], LearnSettings(n_kernels=20, K=25.0, overlap=0.5, period=1.25))
    again = learn_rhythmic(wiping, 20, K=25.0, overlap=0.5, period=1.25)
    assert np.array_equal(soft.weights, again.weights) and soft.K == 25.0
    with pytest.raises(UsageError) as e:
        KIND.learn([wiping], LearnSettings(n_kernels="auto"))
    assert str(e.value) == (
        "automatic kernel counts (n_kernels = auto) are for discrete primitives, not rhythmic ones"
    )


def test_importing_the_package_does_not_load_numpy():
    code = (
        "import sys, dmpctl.core.rhythmic, dmpctl.core.rhythmic.options, "
        "dmpctl.core.rhythmic.defaults; assert 'numpy' not in sys.modules"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_quality_is_the_reproduction_error(dmp, wiping):
    q = dmp.quality(wiping)
    assert q == rhythmic_reproduction_error(dmp, wiping).to_dict()
    assert set(q) == {"rmse", "max_error", "final_error"} and q["rmse"] <= 1e-6


# -- rollout requests -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "request_kw, rollout_kw",
    [
        ({}, {}),
        ({"options": {"cycles": 2.5, "amplitude": 1.5}}, {"n_cycles": 2.5, "amplitude": 1.5}),
        (
            {"options": {"amplitude": np.array([0.5, 2.0]), "anchor": np.array([0.4, 0.1])}},
            {"amplitude": [0.5, 2.0], "anchor": [0.4, 0.1]},
        ),
        ({"goal": np.array([0.4, 0.1]), "duration": 3.3}, {"anchor": [0.4, 0.1], "duration": 3.3}),
        ({"options": {"period": 2.0}, "dt": 0.007}, {"period": 2.0, "dt": 0.007}),
        ({"time_scale": 2.0, "options": {"cycles": 2}}, {"period": "2T", "n_cycles": 2}),
        (
            {"time_scale": 1.5, "options": {"period": 2.0, "cycles": 1}},
            {"period": 3.0, "n_cycles": 1},
        ),
        ({"start": np.array([0.3, 0.3])}, {"x0": [0.3, 0.3]}),
        (
            {"start": np.array([0.3, 0.3]), "v0": np.array([1.0, -2.0]), "duration": 2.0},
            {"x0": [0.3, 0.3], "v0": [1.0, -2.0], "duration": 2.0},
        ),
        ({"v0": np.array([1.0, -2.0])}, {"v0": [1.0, -2.0]}),
    ],
)
def test_a_request_rolls_out_as_rollout_rhythmic(dmp, request_kw, rollout_kw):
    if rollout_kw.get("period") == "2T":
        rollout_kw = {**rollout_kw, "period": dmp.period * 2.0}
    r = dmp.rollout(RolloutRequest(**request_kw))
    same(r.traj, rollout_rhythmic(dmp, **rollout_kw))
    assert r.path is r.traj and r.goal is None and r.orientation is None
    assert r.info["period"] == rollout_kw.get("period", dmp.period)
    anchor = rollout_kw.get("anchor", dmp.anchor)
    assert list(r.info["anchor"]) == list(dmp.names)
    assert vector(r.info["anchor"], dmp.names).tolist() == np.asarray(anchor, float).tolist()


def test_t_end_runs_on_past_the_movement(dmp):
    short = dmp.rollout(RolloutRequest(options={"cycles": 2})).traj
    long = dmp.rollout(RolloutRequest(options={"cycles": 2}, t_end=4 * dmp.period)).traj
    n = short.n_steps
    assert long.t[-1] == pytest.approx(4 * dmp.period) and long.n_steps == 2 * n - 1
    for u, v in ((short.t, long.t), (short.x, long.x), (short.v, long.v)):
        assert np.array_equal(u, v[:n])
    # it keeps oscillating on the cycle: two periods later it is where it was
    np.testing.assert_allclose(long.x[n - 1 :], long.x[:n], atol=1e-12)
    before = dmp.rollout(RolloutRequest(options={"cycles": 2}, t_end=dmp.period)).traj
    same(before, short)


@pytest.mark.parametrize(
    "request_kw, message",
    [
        ({"options": {"goal_quat": np.ones(4)}}, "goal_quat does not apply to rhythmic primitives"),
        (
            {"couplings": (object(),)},
            "coupling terms (obstacle avoidance) do not apply to rhythmic primitives",
        ),
        (
            {"goal": np.zeros(2), "options": {"anchor": np.zeros(2)}},
            "give goal or anchor, not both (a rhythmic primitive's goal is its anchor)",
        ),
        ({"duration": 2.0, "options": {"cycles": 2}}, "give duration or cycles, not both"),
        ({"options": {"cycles": -1.0}}, "cycles must be positive, got -1.0"),
        ({"options": {"period": -1}}, "period must be positive, got -1.0"),
        ({"options": {"period": "slow"}}, "period must be a number, got 'slow'"),
        ({"duration": 0.0}, "duration must be positive, got 0.0"),
        ({"time_scale": -2.0}, "time_scale must be positive, got -2.0"),
        ({"dt": -0.01}, "dt must be positive, got -0.01"),
        ({"options": {"amplitude": [1.0, 2.0, 3.0]}}, "amplitude: 1 or 2 values, got 3"),
        ({"options": {"amplitude": [1.0, -2.0]}}, "amplitude must not be negative"),
        ({"options": {"amplitude": np.ones((2, 2))}}, "amplitude: 1 or 2 values, got shape (2, 2)"),
        (
            {"state": State(np.zeros(2), np.zeros(2)), "start": np.zeros(2)},
            "give a state or a start and v0, not both",
        ),
    ],
)
def test_refused_requests_say_why(dmp, request_kw, message):
    with pytest.raises(UsageError) as e:
        dmp.rollout(RolloutRequest(**request_kw))
    assert str(e.value) == message


def test_a_stretched_request_is_slower(dmp):
    base = dmp.rollout(RolloutRequest(options={"cycles": 2}))
    slow = dmp.rollout(RolloutRequest(options={"cycles": 2}).stretched(2.0))
    assert slow.info["period"] == 2 * base.info["period"]
    np.testing.assert_allclose(slow.traj.t[-1], 2 * base.traj.t[-1])
    np.testing.assert_allclose(np.abs(slow.traj.v).max(), np.abs(base.traj.v).max() / 2)


# -- batches ----------------------------------------------------------------------------------


RUNS_STARTS = np.array([[0.5, 0.0], [0.3, 0.3], [0.7, 0.0], [0.45, -0.1]])
RUNS_GOALS = np.array([[0.5, 0.0], [0.4, 0.1], [0.6, -0.1], [0.2, 0.2]])


@pytest.mark.parametrize(
    "amplitude", [None, 1.5, np.array([0.5, 2.0]), np.array([[1.0], [0.5], [2.0], [0.0]])]
)
def test_batch_runs_equal_single_rollouts_bit_for_bit(dmp, amplitude):
    opts = {"cycles": 2} if amplitude is None else {"cycles": 2, "amplitude": amplitude}
    batch = dmp.rollout_batch(BatchRequest(starts=RUNS_STARTS, goals=RUNS_GOALS, options=opts))
    assert batch.n_runs == 4 and batch.goals is None and batch.path is batch.traj
    per_run = amplitude is not None and np.ndim(amplitude) == 2
    for k in range(4):
        one_opts = {**opts, "amplitude": amplitude[k, 0]} if per_run else opts
        req = RolloutRequest(start=RUNS_STARTS[k], goal=RUNS_GOALS[k], options=one_opts)
        one = dmp.rollout(req)
        same(batch.traj.run(k), one.traj)


def test_a_run_does_not_depend_on_its_batch(dmp):
    full = dmp.rollout_batch(BatchRequest(starts=RUNS_STARTS, goals=RUNS_GOALS, time_scale=1.3))
    part = dmp.rollout_batch(
        BatchRequest(starts=RUNS_STARTS[2:3], goals=RUNS_GOALS[2:3], time_scale=1.3)
    )
    same(part.traj.run(0), full.traj.run(2))


def test_batch_requests_match_rollout_rhythmic_batch(dmp):
    amps = np.array([[1.0, 1.0], [0.5, 0.5], [2.0, 2.0], [1.0, 0.0]])
    b = dmp.rollout_batch(
        BatchRequest(starts=RUNS_STARTS, goals=RUNS_GOALS, options={"amplitude": amps}, dt=0.02)
    )
    ref = rollout_rhythmic_batch(dmp, anchors=RUNS_GOALS, amplitudes=amps, x0=RUNS_STARTS, dt=0.02)
    same(b.traj, ref)


def test_refused_batches_say_why(dmp):
    with pytest.raises(UsageError) as e:
        dmp.rollout_batch(BatchRequest(starts=RUNS_STARTS, goals=RUNS_GOALS[:2]))
    assert str(e.value) == "starts, goals and amplitude have different numbers of runs: [2, 4]"
    with pytest.raises(UsageError) as e:
        dmp.rollout_batch(BatchRequest(goals=RUNS_GOALS, options={"anchor": np.zeros(2)}))
    assert str(e.value) == (
        "give goals or anchor, not both (a rhythmic primitive's goal is its anchor)"
    )
    with pytest.raises(UsageError) as e:  # one factor per run is a column, (n_runs, 1)
        dmp.rollout_batch(BatchRequest(goals=RUNS_GOALS, options={"amplitude": np.ones(4)}))
    assert str(e.value) == "amplitude: 1 or 2 values, got 4"
    with pytest.raises(UsageError) as e:
        dmp.rollout_batch(BatchRequest(couplings=(object(),)))
    assert str(e.value) == "coupling terms (obstacle avoidance) do not apply to rhythmic primitives"


# -- hand-over --------------------------------------------------------------------------------

HANDED = State(np.array([0.3, 0.2]), np.array([0.5, -0.4]))


def test_handover_is_the_state_at_a_sample(dmp):
    traj = dmp.rollout(RolloutRequest()).traj
    s = dmp.handover(traj, 17)
    assert np.array_equal(s.x, state_at(traj, 17).x) and np.array_equal(s.v, traj.v[17])


def test_a_handed_over_state_shifts_the_cycle_to_begin_there(dmp):
    """Stated bound: 1e-12 off the cycle after 5 cycles (measured: exactly 0, the start's
    deviation decays by exp(-D pi) = 1.6e-34 a cycle)."""
    r = dmp.rollout(RolloutRequest(state=HANDED, options={"cycles": 6}))
    assert np.array_equal(r.traj.x[0], HANDED.x) and np.array_equal(r.traj.v[0], HANDED.v)
    anchor = vector(r.info["anchor"], dmp.names)
    np.testing.assert_allclose(anchor, HANDED.x - (dmp.x0 - dmp.anchor), rtol=0, atol=1e-15)
    cycle = rollout_rhythmic(dmp, n_cycles=6, anchor=anchor)
    np.testing.assert_allclose(cycle.x[0], HANDED.x, rtol=0, atol=1e-15)  # it begins there
    per = int(round(dmp.period / dmp.dt))
    assert np.abs(r.traj.x - cycle.x)[5 * per :].max() <= 1e-12
    assert np.abs(r.traj.v - cycle.v)[5 * per :].max() <= 1e-12


@pytest.mark.parametrize("how", ["option", "goal"])
def test_a_handed_over_state_with_an_anchor_converges_onto_its_cycle(dmp, how):
    anchor = np.array([0.6, 0.1])
    kw = {"options": {"cycles": 6, "anchor": anchor}}
    if how == "goal":
        kw = {"goal": anchor, "options": {"cycles": 6}}
    r = dmp.rollout(RolloutRequest(state=HANDED, **kw))
    assert np.array_equal(r.traj.x[0], HANDED.x) and np.array_equal(r.traj.v[0], HANDED.v)
    assert vector(r.info["anchor"], dmp.names).tolist() == anchor.tolist()
    cycle = rollout_rhythmic(dmp, n_cycles=6, anchor=anchor)
    per = int(round(dmp.period / dmp.dt))
    assert np.abs(r.traj.x - cycle.x)[:per].max() > 0.1  # it starts far off the cycle
    assert np.abs(r.traj.x - cycle.x)[5 * per :].max() <= 1e-12


def test_handover_with_a_soft_system_still_starts_exactly(wiping):
    soft = learn_rhythmic(wiping, K=25.0, D=5.0)
    r = soft.rollout(RolloutRequest(state=HANDED, time_scale=0.7))
    assert np.array_equal(r.traj.x[0], HANDED.x) and np.array_equal(r.traj.v[0], HANDED.v)


# -- storage ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change, message",
    [
        ({"K": "abc"}, "p: K must be a number, got 'abc'"),
        ({"version": 99}, "p: unsupported rhythmic primitive version 99"),
        ({"weights": np.zeros(5)}, "p: weights must have shape (n, n), got (5,)"),
        ({"widths": np.zeros((50, 1))}, "p: widths must have shape (50,), got (50, 1)"),
        ({"anchor": np.zeros(3)}, "p: anchor must have shape (2,), got (3,)"),
        ({"weights": np.full((50, 2), np.nan)}, "p: weights contains NaN or inf"),
        ({"centers": "abc"}, "p: centers must be numbers"),
        ({"units": ("m", "m", "m")}, "p: units must have 2 entries, got 3"),
        ({"regression": "svd"}, "p: unknown regression 'svd' (known: ridge, lwr)"),
    ],
)
def test_malformed_mappings_give_one_data_error(dmp, change, message):
    m = {**dmp.to_mapping(), **change}
    with pytest.raises(DataError) as e:
        RhythmicDMP.from_mapping(m, where="p")
    assert str(e.value) == message


def test_mapping_round_trip(dmp):
    m = dmp.to_mapping()
    assert list(m) == [
        "version", "weights", "centers", "widths", "K", "D", "period", "anchor", "amplitude",
        "cycles", "dt", "names", "units", "regression",
    ]  # fmt: skip
    back = RhythmicDMP.from_mapping(m)
    assert type(back) is RhythmicDMP
    for key, value in back.to_mapping().items():
        assert np.array_equal(value, m[key]), key
    same(back.rollout(RolloutRequest()).traj, dmp.rollout(RolloutRequest()).traj)
    old = {k: v for k, v in m.items() if k not in ("version", "regression")}
    assert RhythmicDMP.from_mapping(old).regression == "ridge"
