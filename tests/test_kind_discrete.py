"""The discrete kind through the primitive interface (issue 13)."""

from __future__ import annotations

import numpy as np
import pytest
from core_demos import smooth_demo
from test_architecture import find_cycle, import_graph

import dmpctl
from dmpctl import kinds
from dmpctl.core.coupling.stepper import rollout_coupled
from dmpctl.core.discrete.kernel_search import learn_auto
from dmpctl.core.discrete.model import DMP
from dmpctl.core.discrete.quality import reproduction_error
from dmpctl.core.discrete.rollout import rollout, rollout_batch
from dmpctl.core.primitive import BatchRequest, LearnSettings, Primitive, RolloutRequest, State
from dmpctl.core.timegrid import time_grid
from dmpctl.errors import DataError, UsageError


@pytest.fixture(scope="module")
def demo():
    return smooth_demo(3, seed=31)


@pytest.fixture(scope="module")
def dmp(demo):
    return dmpctl.learn(demo, 30)


def same(a, b) -> bool:
    """Bit for bit: positions, velocities, accelerations and times."""
    return all(
        np.asarray(x).tobytes() == np.asarray(y).tobytes()
        for x, y in ((a.t, b.t), (a.x, b.x), (a.v, b.v), (a.a, b.a))
    )


def test_implements_the_primitive_interface(dmp):
    assert isinstance(dmp, Primitive)
    assert DMP.kind == dmp.kind == "discrete" and DMP.rollout_options == ()
    assert dmp.names == dmp.point_names == ("q0", "q1", "q2")
    assert dmp.duration == dmp.tau and dmp.listing() == {"duration": dmp.tau}
    assert kinds.get("discrete").primitive is DMP


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"x0": [0.1, 0.2, 0.3], "goal": [1.0, -1.0, 0.5], "duration": 1.3, "dt": 0.004},
        {"goal": [1.0, -1.0, 0.5], "v0": [0.5, 0.0, -0.5], "t_end": 3.0},
    ],
)
def test_rollout_request_is_the_exact_rollout(dmp, kwargs):
    ref = rollout(dmp, **kwargs)
    fields = {"x0": "start", "goal": "goal", "v0": "v0", "duration": "duration", "dt": "dt"}
    fields["t_end"] = "t_end"
    r = dmp.rollout(RolloutRequest(**{fields[k]: v for k, v in kwargs.items()}))
    assert same(r.traj, ref)
    assert r.path is r.traj and r.orientation is None and dict(r.info) == {}
    goal = kwargs.get("goal", dmp.goal)
    assert np.array_equal(r.goal, goal)


def test_batch_run_is_its_own_rollout(dmp):
    """Run k of a batch does not depend on the batch: the one-run batch gives its bits.

    (The single rollout sums the same responses in another order: equal to 1e-12.)
    """
    rng = np.random.default_rng(3)
    starts = dmp.x0 + rng.normal(0, 0.1, (6, 3))
    goals = dmp.goal + rng.normal(0, 0.3, (6, 3))
    b = dmp.rollout_batch(BatchRequest(starts=starts, goals=goals, duration=1.7))
    assert same(b.traj, rollout_batch(dmp, x0=starts, goals=goals, duration=1.7))
    assert b.path is b.traj and np.array_equal(b.goals, goals) and b.n_runs == 6
    for k in (0, 4):
        alone = dmp.rollout_batch(BatchRequest(starts=starts[k], goals=goals[k], duration=1.7))
        assert same(alone.traj.run(0), b.traj.run(k))
        one = dmp.rollout(RolloutRequest(start=starts[k], goal=goals[k], duration=1.7))
        np.testing.assert_allclose(b.traj.x[k], one.traj.x, rtol=0, atol=1e-12)


def test_batch_goals_are_the_goals_used(dmp):
    b = dmp.rollout_batch(BatchRequest(starts=np.zeros((4, 3))))
    assert b.goals.shape == (4, 3) and (b.goals == dmp.goal).all()


def test_time_scale_is_a_longer_duration(dmp):
    slow = dmp.rollout(RolloutRequest(time_scale=2.0, goal=dmp.goal + 0.1))
    assert same(
        slow.traj, dmp.rollout(RolloutRequest(duration=2 * dmp.tau, goal=dmp.goal + 0.1)).traj
    )
    b = dmp.rollout_batch(BatchRequest(time_scale=2.0))
    assert same(b.traj, rollout_batch(dmp, duration=2 * dmp.tau))
    with pytest.raises(DataError, match="time_scale must be positive"):
        dmp.rollout(RolloutRequest(time_scale=0.0))


def test_handover_state_starts_the_next_rollout(dmp):
    first = dmp.rollout(RolloutRequest(goal=dmp.goal + 0.2)).traj
    k = first.n_steps // 2
    state = dmp.handover(first, k)
    assert state.x.tobytes() == first.x[k].tobytes() and state.v.tobytes() == first.v[k].tobytes()
    nxt = dmp.rollout(RolloutRequest(state=state)).traj
    assert nxt.x[0].tobytes() == state.x.tobytes()
    np.testing.assert_allclose(nxt.v[0], state.v, rtol=1e-15, atol=0)
    assert same(nxt, rollout(dmp, x0=state.x, v0=state.v))


def test_rollout_request_errors(dmp):
    state = State(dmp.x0, np.zeros(3))
    with pytest.raises(UsageError, match="a rollout from a state takes no start or v0"):
        dmp.rollout(RolloutRequest(state=state, start=dmp.x0))
    with pytest.raises(UsageError, match="cycles does not apply to discrete primitives"):
        dmp.rollout(RolloutRequest(options={"cycles": 2.0}))
    with pytest.raises(UsageError, match="cycles does not apply to discrete primitives"):
        dmp.rollout_batch(BatchRequest(options={"cycles": 2.0}))


def test_grid_is_sampled_exactly(dmp):
    t = time_grid(dmp.tau, 0.01, 2 * dmp.tau)
    on_grid = dmp.rollout(RolloutRequest(grid=t)).traj
    assert same(on_grid, rollout(dmp, dt=0.01, t_end=2 * dmp.tau))
    uneven = np.arange(0.0, 1.0, 0.01) ** 1.1
    with pytest.raises(UsageError, match="grid must be uniformly spaced times from 0"):
        dmp.rollout(RolloutRequest(grid=uneven))


def test_couplings_roll_out_with_the_stepper(dmp):
    def push(x, v, t):
        return np.full_like(x, 50.0)

    r = dmp.rollout(RolloutRequest(goal=dmp.goal + 0.1, couplings=(push,))).traj
    ref = rollout_coupled(dmp, goals=dmp.goal + 0.1, couplings=(push,)).run(0)
    assert same(r, ref)
    goals = dmp.goal + np.linspace(0.0, 0.2, 3)[:, None]
    b = dmp.rollout_batch(BatchRequest(goals=goals, couplings=(push,)))
    assert same(b.traj, rollout_coupled(dmp, goals=goals, couplings=(push,)))


def test_quality_is_the_reproduction_error(dmp, demo):
    assert dmp.quality(demo) == reproduction_error(dmp, demo).to_dict()
    assert set(dmp.quality(demo)) == {"rmse", "max_error", "final_error"}


# -- learning through the registry -------------------------------------------------------


def test_kind_learns_as_learn_does(demo):
    kind = kinds.get("discrete")
    assert kind.name == "discrete" and kind.matches is None
    assert kind.settings == {
        "tolerance", "formulation", "placement", "regression", "K", "alpha", "overlap"
    }  # fmt: skip
    settings = LearnSettings(n_kernels=20, placement="optimized", regression="lwr")
    a = kind.learn([demo], settings)
    b = dmpctl.learn(demo, 20, placement="optimized", regression="lwr")
    assert a.to_mapping().keys() == b.to_mapping().keys()
    assert all(np.array_equal(a.to_mapping()[k], b.to_mapping()[k]) for k in a.to_mapping())
    auto = kind.learn([demo], LearnSettings(n_kernels="auto", tolerance=1e-3))
    assert auto.weights.tobytes() == learn_auto(demo, 1e-3).weights.tobytes()


def test_auto_kernels_need_a_tolerance(demo):
    with pytest.raises(UsageError) as e:
        kinds.get("discrete").learn([demo], LearnSettings(n_kernels="auto"))
    assert str(e.value) == "n_kernels = auto needs a tolerance"


# -- stored mappings -----------------------------------------------------------------------


def _broken(dmp, **changes):
    m = dmp.to_mapping()
    m.update(changes)
    return m


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"K": "abc"}, "K must be a number, got 'abc'"),
        ({"version": 99}, "unsupported discrete primitive version 99"),
        ({"formulation": "x"}, "unknown formulation 'x' (known: pastor, ijspeert)"),
        ({"goal": np.zeros(2)}, "goal must have shape (3,), got (2,)"),
        ({"weights": np.full((30, 3), np.nan)}, "weights contains NaN or inf"),
        ({"regression": "svm"}, "unknown regression 'svm' (known: ridge, lwr)"),
        ({"placement": 3}, "placement must be a string, got 3"),
        ({"tau": -1.0}, "tau must be positive and finite, got -1.0"),
    ],
)
def test_from_mapping_refuses_a_broken_record(dmp, changes, message):
    with pytest.raises(DataError) as e:
        DMP.from_mapping(_broken(dmp, **changes), where="lib.h5:reach")
    assert str(e.value) == f"lib.h5:reach: {message}"


def test_mapping_round_trip_is_exact(dmp):
    again = DMP.from_mapping(dmp.to_mapping())
    m, n = dmp.to_mapping(), again.to_mapping()
    assert list(m) == list(n)
    for k in m:
        assert np.asarray(m[k]).tobytes() == np.asarray(n[k]).tobytes(), k


# -- no import cycle among the discrete kind's modules ---------------------------------------

OWN = (
    "dmpctl.core.discrete",
    "dmpctl.core.basis",
    "dmpctl.core.canonical",
    "dmpctl.core.quality",
    "dmpctl.core.batch",
    "dmpctl.core.regression",
    "dmpctl.core.timegrid",
)


def test_no_import_cycle_among_the_discrete_modules():
    graph = import_graph()
    own = {m for m in graph if m.startswith(OWN)}
    assert "dmpctl.core.discrete.placement_opt" in own
    assert find_cycle({m: graph[m] & own for m in own}) is None
    # basis, regression and the rollout below the fit: none of them imports it.
    assert not graph["dmpctl.core.basis"] & own
    assert graph["dmpctl.core.regression"] & own == {"dmpctl.core.basis"}
    assert "dmpctl.core.discrete.model" not in graph["dmpctl.core.discrete.rollout"]
