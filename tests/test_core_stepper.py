"""The RK4 stepper: one scheme, compiled or in numpy, and how terms get their tau."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from coupling_helpers import Uncompiled

import dmpctl
from dmpctl.core.coupling import bind
from dmpctl.core.coupling.avoidance import avoidance
from dmpctl.core.coupling.obstacles import Obstacles
from dmpctl.core.coupling.park import DynamicPotentialField
from dmpctl.core.coupling.steering import SteeringAngle
from dmpctl.core.coupling.stepper import DMPStepper, rk4_step, rollout_coupled
from dmpctl.errors import UsageError


def _reach(d: int) -> dmpctl.DMP:
    t = np.linspace(0.0, 1.0, 400)
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    bump = 0.15 * np.sin(np.pi * s)
    cols = [s, 0.2 * s + bump, 0.3 * s**2 + 0.5 * bump][:d]
    return dmpctl.learn(dmpctl.Demo(t, np.stack(cols, 1)), 25)


@pytest.fixture(scope="module", params=[1, 2, 3])
def reach(request):
    return _reach(request.param)


def _scene(dmp, moving: bool = False) -> Obstacles:
    ref = dmpctl.rollout(dmp)
    rng = np.random.default_rng(dmp.n_dims)
    c = ref.x[[120, 200, 280]] + rng.normal(0.0, 0.02, (3, dmp.n_dims))
    w = rng.normal(0.0, 0.1, (3, dmp.n_dims)) if moving else None
    return Obstacles(c, [0.02, 0.0, 0.05], w)


def test_rk4_step_is_fourth_order_on_components_of_any_kind():
    """y0' = y1, y1' = -y0 (a rotation), as floats and as arrays: the same bits."""

    def f(u, y):
        return [y[1], -y[0]]

    errors = []
    for n in (10, 20):
        h = 1.0 / n
        floats, arrays = [1.0, 0.0], [np.ones(2), np.zeros(2)]
        for k in range(n):
            floats = rk4_step(f, floats, f(k * h, floats), (k + 0.5) * h, (k + 1) * h, h)
            arrays = rk4_step(f, arrays, f(k * h, arrays), (k + 0.5) * h, (k + 1) * h, h)
        assert np.array_equal(arrays[0], [floats[0]] * 2)
        errors.append(abs(floats[0] - math.cos(1.0)))
    assert 14 < errors[0] / errors[1] < 18  # 2^4 = 16


def test_a_runs_field_does_not_depend_on_the_batch():
    """The kernels loop over runs: a state's phi is the same alone and among 300."""
    rng = np.random.default_rng(0)
    for d in (2, 3):
        obs = Obstacles(rng.normal(size=(4, d)), rng.uniform(0.0, 0.3, 4))
        x = rng.normal(size=(300, d))
        v = rng.normal(size=(300, d)) * rng.choice([0.0, 1.0], (300, 1), p=[0.1, 0.9])
        x[:5] = obs.centers[0]  # at a center, where that obstacle's field is 0
        for term in (
            DynamicPotentialField(obs),
            DynamicPotentialField(obs, beta=2.7),
            DynamicPotentialField(obs, beta=1.0),
            SteeringAngle(obs),
        ):
            batch = term(x, v, 0.0)
            assert batch.shape == (300, d) and np.isfinite(batch).all()
            assert batch[5:].any()
            alone = dataclasses.replace(term, obstacles=Obstacles(obs.centers[:1]))
            assert not alone(x[:5], v[:5], 0.0).any()
            for i in (5, 77, 299):
                assert np.array_equal(term(x[i : i + 1], v[i : i + 1], 0.0)[0], batch[i])


def test_compiled_terms_refuse_other_dimensions_and_untimed_moving_obstacles():
    moving = Obstacles([[0.0, 0.0]], [0.1], [[0.5, 0.0]])
    for term in (DynamicPotentialField(moving), SteeringAngle(moving)):
        with pytest.raises(UsageError, match="moving obstacles need tau"):
            term.compiled(2)
        assert 1.5 in term.bind(1.5).compiled(2).params  # its tau
    static = DynamicPotentialField(Obstacles([[0.0, 0.0]]))
    with pytest.raises(UsageError, match="obstacles have 2 dimensions, the motion has 3"):
        static.compiled(3)
    with pytest.raises(UsageError, match="obstacles have 2 dimensions, the motion has 3"):
        static(np.zeros((1, 3)), np.ones((1, 3)), 0.0)


@pytest.mark.parametrize("method", ["park", "steering"])
def test_the_compiled_rollout_equals_the_numpy_path(reach, method):
    if method == "steering" and reach.n_dims == 1:
        pytest.skip("the steering angle needs 2-D or 3-D")
    obs = _scene(reach)
    term = avoidance(obs, method)
    kw = {"x0": reach.x0 + 0.01, "v0": np.zeros(reach.n_dims), "t_end": 1.7, "duration": 1.2}
    fast = rollout_coupled(reach, couplings=[term], **kw)
    slow = rollout_coupled(reach, couplings=[Uncompiled(term)], **kw)
    assert np.array_equal(fast.t, slow.t)
    for a, b in ((fast.x, slow.x), (fast.v, slow.v), (fast.a, slow.a)):
        assert a.shape == b.shape and a.flags.c_contiguous
        assert np.array_equal(a, b)
    assert (rollout_coupled(reach, **kw).x != fast.x).any()  # the field did act


def test_several_terms_compiled_equal_the_numpy_path(reach):
    obs = _scene(reach)
    terms = [avoidance(obs, "park", lam=0.5)]
    if reach.n_dims > 1:
        terms.append(avoidance(obs, "steering", gamma=300.0))
    for couplings in ([], terms):
        fast = rollout_coupled(reach, couplings=couplings)
        zero = [lambda x, v, t: np.zeros_like(x)]  # adds exact zeros, vectorized
        slow = rollout_coupled(reach, couplings=[Uncompiled(t) for t in couplings] or zero)
        for a, b in ((fast.x, slow.x), (fast.v, slow.v), (fast.a, slow.a)):
            assert np.array_equal(a, b)


def test_the_stepper_binds_the_rollouts_duration_to_the_terms():
    dmp = _reach(2)
    obs = _scene(dmp, moving=True)
    x, v = np.zeros((1, 2)), np.ones((1, 2))
    with pytest.raises(UsageError, match="moving obstacles need tau"):
        DynamicPotentialField(obs)(x, v, 0.0)
    for method in ("park", "steering"):
        unbound = avoidance(obs, method)
        assert unbound.tau is None and bind([unbound], 1.3)[0].tau == 1.3
        given = dataclasses.replace(unbound, tau=1.3)
        a = rollout_coupled(dmp, duration=1.3, couplings=[unbound])
        b = rollout_coupled(dmp, duration=1.3, couplings=[given])
        assert np.array_equal(a.x, b.x) and np.array_equal(a.a, b.a)
        # The stepper's tau wins over one given before the timing was known.
        c = rollout_coupled(dmp, duration=1.3, couplings=[dataclasses.replace(unbound, tau=9.0)])
        assert np.array_equal(a.x, c.x)
        st = DMPStepper(dmp, duration=1.3, couplings=[unbound])
        assert st.couplings[0].tau == 1.3


def test_plain_callables_are_used_as_they_are():
    dmp = _reach(3)
    seen = []

    def push(x, v, t):
        seen.append(t)
        return np.full_like(x, 5.0)

    assert bind([push], 2.0) == (push,)
    tr = rollout_coupled(dmp, couplings=[push])
    assert len(seen) == 4 * (tr.t.shape[0] - 1) + 1  # four stages a step, the first reused
    assert seen[1] == pytest.approx(0.5 * tr.t[1])  # the stage times, seconds


def test_a_given_grid_is_the_grid_of_dt_and_t_end():
    dmp = _reach(2)
    obs = _scene(dmp)
    couplings = [avoidance(obs, "park")]
    ref = rollout_coupled(dmp, couplings=couplings, dt=0.004, t_end=1.5)
    for runs in (1, 3):
        goals = np.tile(dmp.goal, (runs, 1))
        on = rollout_coupled(dmp, goals=goals, couplings=couplings, grid=ref.t)
        assert np.array_equal(on.t, ref.t) and np.array_equal(on.x[-1], ref.x[0])
    with pytest.raises(UsageError, match="grid must be uniformly spaced times from 0"):
        rollout_coupled(dmp, couplings=couplings, grid=ref.t + 0.1)
