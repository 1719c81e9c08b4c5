import numpy as np
import pytest
from core_demos import min_jerk, smooth_demo
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import dmpctl
from dmpctl.core.basis import place_kernels
from dmpctl.core.coupling.stepper import DMPStepper, rollout_coupled
from dmpctl.core.demo import Demo
from dmpctl.core.discrete.model import DMP
from dmpctl.core.gating import gate_signals
from dmpctl.errors import DataError, UsageError


@pytest.fixture(scope="module")
def demo7():
    return smooth_demo(7, seed=11)


@pytest.fixture(scope="module", params=["pastor", "ijspeert"])
def dmp7(request, demo7):
    return dmpctl.learn(demo7, 50, formulation=request.param)


def reference_rk45(dmp: DMP, x0, goal, duration, t):
    """Independent reference: the ODE of the review's equations, solved to 1e-12.

    With the gates of dmpctl.core.gating: the Pastor signal p and
    ``f = q (sum w psi / sum psi + sum_j c_j u^k_j) + w_p p``, the powers k_j of the gate's
    tail signals written out here; solved in pieces at u = 1, where q has a kink.
    """
    sysf = dmp.system
    powers = {"linear_tail": (24,)}.get(dmp.gate, ())

    def rhs(time, z):
        d = dmp.n_dims
        x, v = z[:d], z[d:]
        u = time / duration
        sig = gate_signals(dmp.gate, dmp.alpha, np.array([u]))
        psi = dmp.kernels.activations(sig.s)[0]
        r = (psi @ dmp.weights) / psi.sum()
        tails = () if dmp.tail_weights is None else dmp.tail_weights
        for k, c in zip(powers, tails, strict=True):
            r = r + c * min(u, 1.0) ** k
        f = sig.q[0] * r + sig.p[0] * dmp.pastor_weights
        inp = sysf.input(sig.p[0], f, x0, goal)
        tau_vdot = dmp.K * (goal - x) - dmp.D * v + (inp - dmp.K * goal)
        return np.concatenate([v / duration, tau_vdot / duration])

    z0 = np.concatenate([x0, np.zeros(dmp.n_dims)])
    out = []
    for lo, hi, ts in ((0.0, duration, t[t <= duration]), (duration, t[-1], t[t > duration])):
        if ts.size:
            sol = solve_ivp(rhs, (lo, hi), z0, t_eval=ts, rtol=1e-12, atol=1e-12, method="DOP853")
            out.append(sol.y[: dmp.n_dims].T)
        end = solve_ivp(rhs, (lo, hi), z0, rtol=1e-12, atol=1e-12, method="DOP853")
        z0 = end.y[:, -1]
    return np.concatenate(out)


def test_exact_integration_matches_fine_reference(dmp7, demo7):
    ext = np.ptp(demo7.y, axis=0).max()
    goal = dmp7.goal + 0.3
    traj = dmpctl.rollout(dmp7, goal=goal, v0=np.zeros(7), dt=0.01)
    ref = reference_rk45(dmp7, dmp7.x0, goal, dmp7.tau, traj.t)
    assert np.abs(traj.x - ref).max() < 1e-7 * ext


def test_exact_beats_rk4_at_the_same_step(demo7):
    dmp = dmpctl.learn(demo7, 50)
    coarse = 0.02
    ref = reference_rk45(dmp, dmp.x0, dmp.goal, dmp.tau, dmpctl.rollout(dmp, dt=coarse).t)
    exact = dmpctl.rollout(dmp, dt=coarse, v0=np.zeros(7)).x
    rk4 = rollout_coupled(dmp, dt=coarse, v0=np.zeros(7)).x[0]
    assert np.abs(exact - ref).max() < 0.01 * np.abs(rk4 - ref).max()


def test_reaches_learned_and_new_goals(dmp7, demo7):
    ext = np.ptp(demo7.y, axis=0)
    for shift in (0.0, 0.2, -0.5, 1.0):
        goal = dmp7.goal + shift * ext
        traj = dmpctl.rollout(dmp7, goal=goal)
        assert np.all(np.abs(traj.x[-1] - goal) <= 1e-3 * ext.max())


def test_temporal_scaling_stretches_in_time(demo7):
    dmp = dmpctl.learn(demo7, 50)
    a = dmpctl.rollout(dmp, dt=0.01)
    b = dmpctl.rollout(dmp, duration=2 * dmp.tau, dt=0.02)
    np.testing.assert_allclose(b.t, 2 * a.t)
    np.testing.assert_allclose(b.x, a.x, atol=1e-12)
    np.testing.assert_allclose(b.v, a.v / 2, atol=1e-10)
    np.testing.assert_allclose(b.a, a.a / 4, atol=1e-8)


def test_pastor_neither_mirrors_nor_blows_up_when_start_and_goal_nearly_coincide():
    t = np.linspace(0, 1, 500)
    bump = np.sin(np.pi * t) ** 2
    y = np.stack([min_jerk(t), 0.2 * bump + 1e-6 * t], 1)  # dim 1: goal 1e-6 from start
    demo = Demo(t, y)
    pastor = dmpctl.learn(demo, 40)
    # Move the goal of dim 1 to the other side of the start.
    goal = np.array([1.0, -0.05])
    traj = dmpctl.rollout(pastor, goal=goal)
    assert np.abs(traj.x[-1] - goal).max() < 1e-3
    assert traj.x[:, 1].max() > 0.1  # the bump keeps its sign: no mirroring
    assert np.abs(traj.x[:, 1]).max() < 0.5  # and it does not blow up


def test_batch_equals_loop_of_single_rollouts(dmp7):
    rng = np.random.default_rng(1)
    goals = dmp7.goal + rng.normal(0, 0.3, (20, 7))
    starts = dmp7.x0 + rng.normal(0, 0.1, (20, 7))
    batch = dmpctl.rollout_batch(dmp7, x0=starts, goals=goals)
    for i in (0, 7, 19):
        one = dmpctl.rollout(dmp7, x0=starts[i], goal=goals[i])
        np.testing.assert_allclose(batch.x[i], one.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.a[i], one.a, rtol=0, atol=1e-9)


def test_mapping_round_trip_gives_bit_identical_rollout(dmp7):
    again = DMP.from_mapping(dmp7.to_mapping())
    a = dmpctl.rollout(dmp7, goal=dmp7.goal + 0.1)
    b = dmpctl.rollout(again, goal=dmp7.goal + 0.1)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.a, b.a)


def test_mapping_refuses_malformed_primitives(dmp7):
    m = dmp7.to_mapping()
    del m["weights"]
    with pytest.raises(DataError, match="lib.h5:reach: discrete primitive is missing weights"):
        DMP.from_mapping(m, where="lib.h5:reach")
    m = dmp7.to_mapping()
    m["goal"] = np.zeros(3)
    with pytest.raises(DataError, match=r"goal must have shape \(7,\), got \(3,\)"):
        DMP.from_mapping(m)


@settings(max_examples=40, deadline=None)
@given(
    weights=st.lists(st.floats(-200, 200), min_size=20, max_size=20),
    x0=st.floats(-5, 5),
    goal=st.floats(-5, 5),
    formulation=st.sampled_from(["pastor", "ijspeert"]),
)
def test_converges_to_goal_for_bounded_weights(weights, x0, goal, formulation):
    kernels = place_kernels("time", 20, 15.0)
    dmp = DMP(
        weights=np.array(weights)[:, None],
        kernels=kernels,
        formulation=formulation,
        K=156.25,
        D=25.0,
        alpha=15.0,
        x0=np.array([x0]),
        goal=np.array([goal]),
        v0=np.zeros(1),
        tau=1.0,
        dt=0.01,
        names=("q",),
        units=("",),
    )
    traj = dmpctl.rollout(dmp, t_end=3.0)
    assert np.isfinite(traj.x).all()
    assert abs(traj.x[-1, 0] - goal) < 1e-6 * (1 + abs(goal - x0)) * (1 + max(map(abs, weights)))


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"duration": 0}, DataError, "duration must be positive, got 0.0"),
        ({"dt": -1}, DataError, "dt must be positive, got -1.0"),
        ({"dt": 5.0}, UsageError, r"dt \(5 s\) is longer than the duration \(2 s\)"),
        ({"goal": [1, 2]}, DataError, r"goal must have 7 values, got shape \(2,\)"),
        ({"x0": [np.nan] * 7}, DataError, "start contains NaN or inf"),
    ],
)
def test_bad_rollout_arguments(demo7, kwargs, error, message):
    dmp = dmpctl.learn(demo7, 10)
    with pytest.raises(error, match=message):
        dmpctl.rollout(dmp, **kwargs)


def test_stepper_without_coupling_matches_exact(dmp7):
    exact = dmpctl.rollout(dmp7, goal=dmp7.goal + 0.2)
    step = rollout_coupled(dmp7, goals=dmp7.goal + 0.2).run(0)
    assert np.abs(step.x - exact.x).max() < 1e-7


def test_goal_filter_moves_smoothly_to_a_new_goal(demo7):
    dmp = dmpctl.learn(demo7, 30)
    st_ = DMPStepper(dmp, goal_alpha=10.0)
    new_goal = dmp.goal + 0.5
    xs, accs = [], []
    for k in range(int(2.5 * dmp.tau / 0.002)):
        if k == 200:
            st_.set_goal(new_goal)
        st_.step(0.002)
        xs.append(st_.x[0].copy())
        accs.append(st_.acceleration()[0])
    accs = np.array(accs)
    assert np.abs(xs[-1] - new_goal).max() < 1e-3
    # No jump at the goal switch: the acceleration changes by a small step.
    assert (
        np.abs(np.diff(accs, axis=0))[195:205].max() < 5 * np.abs(np.diff(accs, axis=0))[:190].max()
    )


def test_phase_stopping_waits_for_a_held_back_robot(demo7):
    dmp = dmpctl.learn(demo7, 30)
    free = DMPStepper(dmp, phase_stop=1e4)
    held = DMPStepper(dmp, phase_stop=1e4)
    for _ in range(200):
        free.step(0.002, x_actual=free.x)
        held.step(0.002, x_actual=dmp.x0[None])  # the robot does not move
    assert free.s[0] == pytest.approx(np.exp(-dmp.alpha * 0.4 / dmp.tau), rel=1e-6)
    # The held robot's phase has gone less than half the free one's way (as s > 5 s_free
    # did at alpha = 15).
    assert np.log(held.s[0]) > 0.5 * np.log(free.s[0])


def test_perturbation_is_recovered(demo7):
    dmp = dmpctl.learn(demo7, 30)
    st_ = DMPStepper(dmp)
    for k in range(int(3 * dmp.tau / 0.002)):
        if k == 300:
            st_.perturb(dx=np.full(7, 0.2))
        st_.step(0.002)
    assert np.abs(st_.x[0] - dmp.goal).max() < 1e-4


def test_coupling_term_is_added(demo7):
    dmp = dmpctl.learn(demo7, 30)

    def push(x, v, t):
        return np.full_like(x, 50.0)

    base = rollout_coupled(dmp).x[0]
    pushed = rollout_coupled(dmp, couplings=[push]).x[0]
    # A constant term c shifts the equilibrium by c / K.
    assert np.allclose(pushed[-1] - base[-1], 50.0 / dmp.K, atol=2e-3)


def test_long_rollouts_integrated_directly_match_the_shared_responses(demo7, monkeypatch):
    from dmpctl.core.discrete import responses as kr

    dmp = dmpctl.learn(demo7, 30)
    goal = dmp.goal + 0.3
    cached = dmpctl.rollout(dmp, goal=goal)
    monkeypatch.setattr(kr, "CACHE_BYTES", 1000)  # nothing fits: the direct path
    assert not kr.fits(dmp.n_kernels, cached.n_steps, 1)
    direct = dmpctl.rollout(dmp, goal=goal)
    np.testing.assert_allclose(direct.x, cached.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(direct.a, cached.a, rtol=0, atol=1e-9)
    batch = dmpctl.rollout_batch(dmp, goals=np.stack([goal, dmp.goal]))
    np.testing.assert_allclose(batch.x[0], cached.x, rtol=0, atol=1e-12)


def test_repeated_rollouts_are_bit_identical(demo7):
    from dmpctl.core.discrete import responses as kr

    dmp = dmpctl.learn(demo7, 30)
    kr.clear_cache()
    first = dmpctl.rollout(dmp, goal=dmp.goal + 0.1)  # computes the shared responses
    second = dmpctl.rollout(dmp, goal=dmp.goal + 0.1)  # reuses them
    assert np.array_equal(first.x, second.x) and np.array_equal(first.a, second.a)
