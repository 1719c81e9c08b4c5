"""Obstacle avoidance: the Park et al. 2008 field, the steering angle and rollouts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from coupling_helpers import Uncompiled

import dmpctl
from dmpctl.core.coupling.avoidance import avoidance, relative_lambda
from dmpctl.core.coupling.obstacles import Obstacles, clearance, min_clearance
from dmpctl.core.coupling.park import DEFAULT_BETA, DEFAULT_LAM, DynamicPotentialField
from dmpctl.core.coupling.steering import SteeringAngle
from dmpctl.core.coupling.stepper import DMPStepper, rollout_coupled
from dmpctl.errors import DataError, UsageError

# --- fixtures ----------------------------------------------------------------------------------


def _min_jerk(u):
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def _demo(d: int, n: int = 500, T: float = 1.0, straight: bool = False) -> dmpctl.Demo:
    """A reach about one unit across, at rest at both ends (curved unless ``straight``)."""
    t = np.linspace(0.0, T, n)
    s = _min_jerk(t / T)
    bump = 0.0 if straight else 0.15 * np.sin(np.pi * s)
    if d == 2:
        y = np.stack([s, 0.2 * s + bump], 1)
    else:
        y = np.stack([0.8 * s, 0.4 * s + bump, 0.3 * s**2 + 0.5 * bump], 1)
    return dmpctl.Demo(t, y)


@pytest.fixture(scope="module")
def dmp2():
    return dmpctl.learn(_demo(2), 30)


@pytest.fixture(scope="module")
def dmp3():
    return dmpctl.learn(_demo(3), 30)


@pytest.fixture(scope="module")
def straight2():
    return dmpctl.learn(_demo(2, straight=True), 30)


def rollout_avoiding(dmp, obstacles, method: str = "park", **kwargs):
    """A rollout around ``obstacles``: ``rollout_coupled`` with the method's field."""
    return rollout_coupled(dmp, couplings=[avoidance(obstacles, method)], **kwargs)


def _extent(dmp) -> float:
    return float(np.linalg.norm(np.ptp(dmpctl.rollout(dmp).x, axis=0)))


def _fd_gradient(field, x, v, t=0.0, h=1e-6):
    g = np.zeros_like(x)
    for i in range(x.shape[1]):
        e = np.zeros(x.shape[1])
        e[i] = h
        g[:, i] = (field.potential(x + e, v, t) - field.potential(x - e, v, t)) / (2 * h)
    return g


def _well_inside(field, x, v, t=0.0, margin=1e-3):
    """Runs away from the kinks: theta = pi/2 (for beta = 1) and the clip at eps."""
    obs = field.obstacles
    o = obs.positions(t)
    a = x[:, None, :] - o[None]
    r = np.linalg.norm(a, axis=-1)
    vr = v[:, None, :] - (field.tau or 0.0) * obs.velocities[None]
    c = (a * vr).sum(-1) / (r * np.linalg.norm(vr, axis=-1))
    return ((np.abs(c) > margin) & (r - obs.radii > margin)).all(axis=1)


# --- the field: gradient, sign, properties -----------------------------------------------------


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("beta", [1.0, 1.5, 2.0, 2.7, 4.0])
def test_field_is_minus_the_gradient_of_the_potential(d, beta):
    rng = np.random.default_rng(10 * d + int(10 * beta))
    obs = Obstacles(rng.normal(size=(3, d)), rng.uniform(0.0, 0.3, 3))
    field = DynamicPotentialField(obs, lam=0.7, beta=beta)
    x = rng.normal(size=(4000, d)) * 1.5
    v = rng.normal(size=(4000, d))
    keep = _well_inside(field, x, v)
    x, v = x[keep], v[keep]
    assert len(x) > 2000
    phi = field(x, v, 0.0)
    fd = -_fd_gradient(field, x, v)
    scale = np.abs(phi).max(axis=1, keepdims=True) + 1e-12
    assert (np.abs(phi) > 0).any(axis=1).mean() > 0.5  # most runs head towards some obstacle
    assert np.abs(phi - fd).max() / 1.0 < 1e-4 * max(1.0, np.abs(phi).max())
    assert (np.abs(phi - fd) / scale).max() < 1e-5


def test_gradient_of_a_moving_obstacle_uses_the_relative_velocity():
    rng = np.random.default_rng(3)
    obs = Obstacles(rng.normal(size=(2, 3)), [0.1, 0.0], rng.normal(size=(2, 3)))
    field = DynamicPotentialField(obs, lam=0.5, beta=2.5, tau=1.7)
    x, v = rng.normal(size=(500, 3)), rng.normal(size=(500, 3))
    keep = _well_inside(field, x, v, t=0.4)
    phi = field(x[keep], v[keep], 0.4)
    fd = -_fd_gradient(field, x[keep], v[keep], t=0.4)
    assert (np.abs(phi - fd) / (np.abs(phi).max(axis=1, keepdims=True) + 1e-12)).max() < 1e-5
    # Galilean: the moving scene at t equals a static one at the obstacles' positions then,
    # seen with the velocity relative to the obstacles'.
    for j in range(2):
        single = Obstacles(obs.centers[j], obs.radii[j], obs.velocities[j])
        static = DynamicPotentialField(Obstacles(single.positions(0.4), obs.radii[j]), 0.5, 2.5)
        moving = DynamicPotentialField(single, 0.5, 2.5, tau=1.7)
        vrel = v - 1.7 * obs.velocities[j]
        np.testing.assert_allclose(moving(x, v, 0.4), static(x, vrel, 0.0), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("d", [2, 3])
def test_field_pushes_away_and_turns_towards_the_side_already_taken(d):
    rng = np.random.default_rng(d)
    o = rng.normal(size=d)
    field = DynamicPotentialField(Obstacles(o, 0.2), lam=1.0, beta=2.0)
    x = o + rng.normal(size=(3000, d))
    v = rng.normal(size=(3000, d))
    phi = field(x, v, 0.0)
    a = x - o
    active = (a * v).sum(1) < 0
    assert active.sum() > 1000
    # Away from the obstacle.
    assert ((phi * a).sum(1)[active] > 0).all()
    # Its part normal to a is along the part of v normal to a (it turns the motion around
    # the obstacle on the side it already heads for, never across it).
    ah = a / np.linalg.norm(a, axis=1, keepdims=True)
    v_perp = v - (v * ah).sum(1, keepdims=True) * ah
    phi_perp = phi - (phi * ah).sum(1, keepdims=True) * ah
    assert ((phi_perp * v_perp).sum(1)[active] >= 0).all()
    # And the potential falls along phi: a small step along phi lowers U.
    sel = active & (np.linalg.norm(a, axis=1) > 0.3)
    step = np.zeros_like(phi)
    step[sel] = 1e-7 * phi[sel] / np.linalg.norm(phi[sel], axis=1, keepdims=True)
    assert (field.potential(x[sel] + step[sel], v[sel]) < field.potential(x[sel], v[sel])).all()


def test_review_properties_distance_speed_angle():
    field = DynamicPotentialField(Obstacles([0.0, 0.0, 0.0], 0.1), lam=1.0, beta=2.0)
    rng = np.random.default_rng(5)
    for _ in range(50):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        # A velocity heading towards the obstacle at a random angle in (pi/2, pi].
        w = rng.normal(size=3)
        w -= (w @ u) * u
        w /= np.linalg.norm(w)
        theta = rng.uniform(0.55 * np.pi, np.pi)
        v = np.cos(theta) * u + np.sin(theta) * w
        dist = np.linspace(0.15, 3.0, 40)
        x = dist[:, None] * u
        vv = np.tile(v, (40, 1))
        mag = np.linalg.norm(field(x, vv, 0.0), axis=1)
        U = field.potential(x, vv)
        # Magnitude decreases with the distance.
        assert (np.diff(mag) < 0).all() and (np.diff(U) < 0).all()
        # Grows with speed (linearly: U and phi are homogeneous of degree 1 in v).
        np.testing.assert_allclose(field(x, 3.0 * vv, 0.0), 3.0 * field(x, vv, 0.0), rtol=1e-12)
        # Zero at zero speed.
        assert np.array_equal(field(x, 0.0 * vv, 0.0), np.zeros_like(x))
        # Zero moving away (theta <= pi/2), including exactly pi/2.
        away = np.cos(np.pi - theta) * u + np.sin(np.pi - theta) * w
        assert np.array_equal(field(x, np.tile(away, (40, 1)), 0.0), np.zeros_like(x))
    # Exactly pi/2, exactly representable.
    x = np.array([[1.0, 0.0, 0.0]])
    assert np.array_equal(field(x, np.array([[0.0, 2.0, 0.0]]), 0.0), np.zeros((1, 3)))
    # The potential grows as theta goes from pi/2 to pi (heading more directly at it).
    thetas = np.linspace(0.51 * np.pi, np.pi, 30)
    vs = np.stack([np.cos(thetas), np.sin(thetas), 0 * thetas], 1)
    U = field.potential(np.tile([[1.0, 0.0, 0.0]], (30, 1)), vs)
    assert (np.diff(U) > 0).all()


def test_singular_points_are_finite():
    obs = Obstacles([[0.0, 0.0], [1.0, 1.0]], [0.0, 0.5])
    for beta in (1.0, 1.3, 2.0, 2.5, 7.0):
        field = DynamicPotentialField(obs, lam=2.0, beta=beta)
        cases = [
            ([0.0, 0.0], [-1.0, 0.0]),  # at a point obstacle's center (away from the other)
            ([1.0, 1.0], [-1.0, 0.3]),  # at a sphere's center
            ([1.0, 1.5], [0.0, -1.0]),  # on the surface, heading in
            ([1.0, 1.2], [0.0, -1.0]),  # inside the sphere
            ([1e-300, 0.0], [-1.0, 0.0]),  # next to a point obstacle's center
            ([1.0, 0.0], [0.0, 1.0]),  # theta = pi/2 exactly for the first obstacle
            ([1.0, 0.0], [-1e-300, 1.0]),  # a hair past pi/2: (-cos)^(beta-1), no NaN
            ([0.3, -0.2], [0.0, 0.0]),  # v = 0
            ([0.3, -0.2], [1e100, -1e100]),  # huge speed (its square still finite)
        ]
        x = np.array([c[0] for c in cases])
        v = np.array([c[1] for c in cases])
        phi = field(x, v, 0.0)
        assert np.isfinite(phi).all(), beta
        assert np.isfinite(field.potential(x, v)).all()
        assert np.array_equal(phi[7], [0.0, 0.0])  # v = 0
        # At the first obstacle's center its own term is 0; the second one is heading away.
        assert np.array_equal(phi[0], [0.0, 0.0])
        # On the surface and inside it pushes outwards (towards +y from the sphere's center).
        assert phi[2, 1] > 0 and phi[3, 1] > 0
    # Random states everywhere, inside obstacles too: never NaN or inf.
    rng = np.random.default_rng(0)
    field = DynamicPotentialField(obs, lam=1.0, beta=2.3)
    x = rng.uniform(-1, 2, (20000, 2))
    v = rng.normal(size=(20000, 2)) * rng.choice([0.0, 1e-12, 1.0, 1e6], (20000, 1))
    assert np.isfinite(field(x, v, 0.0)).all()


def test_several_obstacles_sum_their_fields():
    rng = np.random.default_rng(2)
    c, r = rng.normal(size=(4, 3)), rng.uniform(0, 0.2, 4)
    x, v = rng.normal(size=(100, 3)), rng.normal(size=(100, 3))
    both = DynamicPotentialField(Obstacles(c, r), 0.8, 3.0)(x, v, 0.0)
    parts = sum(DynamicPotentialField(Obstacles(c[j], r[j]), 0.8, 3.0)(x, v, 0.0) for j in range(4))
    np.testing.assert_allclose(both, parts, rtol=1e-12, atol=1e-12)


def test_field_is_scale_similar_with_lambda_times_s_squared(dmp2):
    """Scaling lengths by s and lambda by s^2 scales the field by s, like the DMP's terms."""
    rng = np.random.default_rng(4)
    x, v = rng.normal(size=(50, 2)), rng.normal(size=(50, 2))
    obs = Obstacles([[0.2, 0.1]], [0.05])
    s = 0.01
    a = DynamicPotentialField(obs, 0.7, 2.0)(x, v, 0.0)
    b = DynamicPotentialField(Obstacles(obs.centers * s, obs.radii * s), 0.7 * s * s, 2.0)(
        x * s, v * s, 0.0
    )
    np.testing.assert_allclose(b, a * s, rtol=1e-10)


# --- rollouts ----------------------------------------------------------------------------------


def _passing_point(dmp, frac=0.5):
    ref = dmpctl.rollout(dmp)
    k = int(round(frac * (ref.n_steps - 1)))
    return ref, ref.x[k], ref.v[k]


@pytest.mark.parametrize("fixture", ["dmp2", "dmp3"])
@pytest.mark.parametrize("radius", [0.0, 0.1])
def test_demo_through_an_obstacle_avoids_it_and_reaches_the_goal(fixture, radius, request):
    dmp = request.getfixturevalue(fixture)
    ext = _extent(dmp)
    ref, center, _ = _passing_point(dmp)
    obs = Obstacles(center, radius * ext)
    # The unperturbed rollout goes through the obstacle.
    assert min_clearance(ref.x, obs, ref.t) <= 1e-12
    tr = rollout_avoiding(dmp, obs, t_end=2 * dmp.tau)
    assert DEFAULT_LAM == 1.0 and DEFAULT_BETA == 1.5  # the values these bounds are for
    # Stated: the clearance stays above 3% of the extent, and the goal is reached within
    # 1e-3 of the extent at t_end = 2 T.
    assert min_clearance(tr.x, obs, tr.t)[0] > 0.03 * ext
    assert np.linalg.norm(tr.x[0, -1] - dmp.goal) < 1e-3 * ext
    assert np.isfinite(tr.a).all()


def test_steering_angle_also_avoids(dmp2, dmp3):
    for dmp in (dmp2, dmp3):
        ext = _extent(dmp)
        ref, center, _ = _passing_point(dmp)
        obs = Obstacles(center)
        tr = rollout_avoiding(dmp, obs, "steering", t_end=2 * dmp.tau)
        assert min_clearance(tr.x, obs, tr.t)[0] > 0.03 * ext
        assert np.linalg.norm(tr.x[0, -1] - dmp.goal) < 1e-3 * ext


def test_obstacles_behind_the_motion_change_nothing(straight2, dmp3):
    # Spring-damper primitives (no forcing term) move monotonically from start to goal, so the
    # motion never heads back towards what lies behind it. (A learned primitive may turn back
    # by a hair near its goal, which then does see obstacles behind it, faintly.)
    for learned in (straight2, dmp3):
        dmp = learned.with_basis_weights(np.zeros_like(learned.basis_weights))
        ref = dmpctl.rollout(dmp, v0=np.zeros(dmp.n_dims), t_end=2 * dmp.tau)
        back = dmp.x0 - 0.5 * (dmp.goal - dmp.x0)  # behind the start, the motion moves away
        far_behind = dmp.x0 - 3.0 * (dmp.goal - dmp.x0)
        side = dmp.x0 - 0.2 * (dmp.goal - dmp.x0) + 0.3 * np.eye(dmp.n_dims)[1]
        obs = Obstacles([back, far_behind, side], [0.05, 0.3, 0.1])
        field = DynamicPotentialField(obs)
        # The motion never heads towards them: the field is exactly zero along the path.
        assert not field(ref.x, ref.v * dmp.tau, 0.0).any()
        kw = {"v0": np.zeros(dmp.n_dims), "t_end": 2 * dmp.tau}
        plain = rollout_coupled(dmp, **kw)
        coupled = rollout_coupled(dmp, couplings=[field], **kw)
        for a, b in ((plain.x, coupled.x), (plain.v, coupled.v), (plain.a, coupled.a)):
            assert np.array_equal(a, b)
        fast = rollout_avoiding(dmp, obs, **kw)  # the compiled path
        assert np.array_equal(fast.x, plain.x)
        vectorized = rollout_coupled(dmp, couplings=[Uncompiled(field)], **kw)
        for a, b in ((plain.x, vectorized.x), (plain.v, vectorized.v), (plain.a, vectorized.a)):
            assert np.array_equal(a, b)


def test_passes_on_the_side_opposite_the_obstacle(straight2):
    """Obstacle slightly left vs slightly right of a straight path: mirror-image detours."""
    dmp = straight2
    ref, center, vel = _passing_point(dmp)
    u = vel / np.linalg.norm(vel)
    left = np.array([-u[1], u[0]])
    ext = _extent(dmp)
    side = {}
    for sign in (+1.0, -1.0):
        obs = Obstacles(center + sign * 0.02 * ext * left, 0.05 * ext)
        tr = rollout_avoiding(dmp, obs, t_end=2 * dmp.tau)
        off = (tr.x[0] - dmp.x0) @ left  # signed distance from the straight line
        side[sign] = off
        extreme = off[np.argmax(np.abs(off))]
        # It goes round on the other side, with clearance.
        assert np.sign(extreme) == -sign
        assert abs(extreme) > 0.05 * ext
        assert min_clearance(tr.x, obs, tr.t)[0] > 0.01 * ext
    # The two detours mirror each other across the line (up to rounding).
    np.testing.assert_allclose(side[1.0], -side[-1.0], atol=1e-9 * ext)


def test_exactly_head_on_is_an_unstable_equilibrium():
    """Documented limitation: a straight motion aimed exactly at a point obstacle's center."""
    t = np.linspace(0.0, 1.0, 500)
    dmp = dmpctl.learn(dmpctl.Demo(t, np.stack([_min_jerk(t), 0.0 * t], 1)), 30)
    _, center, _ = _passing_point(dmp)
    on_line = Obstacles(center)
    stuck = rollout_avoiding(dmp, on_line, t_end=3 * dmp.tau)
    assert not stuck.x[0, :, 1].any()  # nothing pushes sideways
    assert min_clearance(stuck.x, on_line, stuck.t)[0] > 0.01  # it brakes in front ...
    assert np.linalg.norm(stuck.x[0, -1] - dmp.goal) > 0.1  # ... and stays there
    through = rollout_avoiding(dmp, on_line, "steering", t_end=3 * dmp.tau)
    assert not through.x[0, :, 1].any()  # the steering angle is 0 on the line
    # A hair off the line, both go round and reach the goal.
    nudged = Obstacles(center + [0.0, 1e-9])
    for method in ("park", "steering"):
        tr = rollout_avoiding(dmp, nudged, method, t_end=3 * dmp.tau)
        assert min_clearance(tr.x, nudged, tr.t)[0] > 0.05
        assert np.linalg.norm(tr.x[0, -1] - dmp.goal) < 1e-3


def test_both_sides_in_any_direction_of_motion():
    """theta comes from the dot product: motion in -x, and in 3-D, behaves the same."""
    t = np.linspace(0, 1, 400)
    s = _min_jerk(t)
    for y in (np.stack([1 - s, 0 * s], 1), np.stack([-s, -s, 0.5 * s], 1)):
        dmp = dmpctl.learn(dmpctl.Demo(t, y), 20)
        ref, center, vel = _passing_point(dmp)
        u = vel / np.linalg.norm(vel)
        nrm = np.zeros_like(u)
        nrm[np.argmin(np.abs(u))] = 1.0
        nrm -= (nrm @ u) * u
        nrm /= np.linalg.norm(nrm)
        for sign in (1.0, -1.0):
            obs = Obstacles(center + sign * 0.02 * nrm)
            tr = rollout_avoiding(dmp, obs)
            off = (tr.x[0] - center) @ nrm
            assert np.sign(off[np.argmax(np.abs(off))]) == -sign
            assert min_clearance(tr.x, obs, tr.t)[0] > 0.02


def test_moving_obstacle_crossing_the_path(dmp2):
    ext = _extent(dmp2)
    ref, center, vel = _passing_point(dmp2)
    t_cross = 0.5 * dmp2.tau
    u = vel / np.linalg.norm(vel)
    w = np.array([-u[1], u[0]]) * 0.5 * ext / dmp2.tau  # crosses the path at t_cross
    obs = Obstacles(center - w * t_cross, 0.02 * ext, w)
    assert min_clearance(ref.x, obs, ref.t) < 1e-3 * ext  # would be hit
    tr = rollout_avoiding(dmp2, obs, t_end=2 * dmp2.tau)
    assert min_clearance(tr.x, obs, tr.t)[0] > 0.02 * ext
    assert np.linalg.norm(tr.x[0, -1] - dmp2.goal) < 1e-3 * ext
    # Moving obstacles need tau; the stepper binds the rollout's duration, unbound there is none.
    with pytest.raises(UsageError, match="moving obstacles need tau"):
        DynamicPotentialField(obs)(tr.x[0, :1], tr.v[0, :1] * dmp2.tau, 0.0)
    # avoidance's default lambda is relative to the movement's size, as on the command line
    field = DynamicPotentialField(obs, lam=relative_lambda(dmp2), tau=dmp2.tau)
    bound = rollout_coupled(dmp2, couplings=[field], t_end=2 * dmp2.tau)
    assert np.array_equal(bound.x, tr.x)


def test_several_obstacles_along_the_path(dmp3):
    ext = _extent(dmp3)
    ref = dmpctl.rollout(dmp3)
    idx = [125, 225, 325]  # 25%, 45%, 65% of the duration
    obs = Obstacles(ref.x[idx], [0.03 * ext, 0.0, 0.05 * ext])
    tr = rollout_avoiding(dmp3, obs, t_end=2 * dmp3.tau)
    per = [min_clearance(tr.x, Obstacles(obs.centers[j], obs.radii[j]), tr.t)[0] for j in range(3)]
    assert min(per) > 0.02 * ext
    assert min_clearance(tr.x, obs, tr.t)[0] == pytest.approx(min(per))
    # The last obstacle (65% of the way) deflects the path late: at 2 T the spring is
    # still settling (1.1e-3 of the extent; 2.5e-5 at 3 T).
    assert np.linalg.norm(tr.x[0, -1] - dmp3.goal) < 2e-3 * ext


@pytest.mark.parametrize("method", ["park", "steering"])
@pytest.mark.parametrize("moving", [False, True])
def test_batch_across_runs_equals_single_runs(dmp3, method, moving):
    ext = _extent(dmp3)
    _, center, _ = _passing_point(dmp3)
    vel = [[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]] if moving else None
    obs = Obstacles([center, center + 0.1], [0.05, 0.0], vel)
    rng = np.random.default_rng(1)
    goals = dmp3.goal + rng.uniform(-0.2, 0.2, (6, 3)) * ext
    starts = dmp3.x0 + rng.uniform(-0.05, 0.05, (6, 3))
    batch = rollout_avoiding(dmp3, obs, method, x0=starts, goals=goals)
    term = Uncompiled(avoidance(obs, method))
    for i in range(6):
        # The vectorized path: a run's bits do not depend on the other runs of the batch.
        generic = rollout_coupled(dmp3, x0=starts[i], goals=goals[i], couplings=[term])
        for a, b in ((batch.x, generic.x), (batch.v, generic.v), (batch.a, generic.a)):
            assert np.array_equal(a[i], b[0])
        # The compiled path for one run gives the same bits.
        single = rollout_avoiding(dmp3, obs, method, x0=starts[i], goals=goals[i])
        assert np.array_equal(batch.x[i], single.x[0])
        assert np.array_equal(batch.a[i], single.a[0])


def test_compiled_path_matches_the_numpy_one(dmp2, dmp3):
    for dmp in (dmp2, dmp3):
        _, center, _ = _passing_point(dmp)
        obs = Obstacles([center, center + 0.05], [0.02, 0.1])
        for method in ("park", "steering"):
            fast = rollout_avoiding(dmp, obs, method, duration=1.3, dt=0.004, t_end=2.0)
            term = Uncompiled(avoidance(obs, method))
            slow = rollout_coupled(dmp, duration=1.3, dt=0.004, t_end=2.0, couplings=[term])
            assert fast.t.shape == slow.t.shape and np.array_equal(fast.t, slow.t)
            for a, b in ((fast.x, slow.x), (fast.v, slow.v), (fast.a, slow.a)):
                assert np.array_equal(a, b)


def test_rollout_coupled_matches_the_stepper(dmp3):
    """The fixed-goal loop of rollout_coupled against DMPStepper.step, with a coupling."""
    _, center, _ = _passing_point(dmp3)
    field = DynamicPotentialField(Obstacles(center, 0.05))
    tr = rollout_coupled(dmp3, couplings=[field])
    st = DMPStepper(dmp3, couplings=[field])
    xs = [st.x[0].copy()]
    for _ in range(tr.t.shape[0] - 1):
        st.step(tr.t[1] - tr.t[0])
        xs.append(st.x[0].copy())
    # The stepper's stage phases are RK4 predictions of exp(-alpha u), the loop's are exact:
    # both are fourth order, and they agree far below the integration error (measured
    # against an 8 times finer step).
    fine = rollout_coupled(dmp3, couplings=[field], dt=dmp3.dt / 8).x[0, ::8]
    err = np.abs(tr.x[0] - fine).max()
    assert err < 1e-4
    assert np.abs(np.array(xs) - tr.x[0]).max() < 0.01 * err


# --- steering angle ----------------------------------------------------------------------------


def _rodrigues(axis, angle):
    k = axis / np.linalg.norm(axis)
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * Kx + (1 - math.cos(angle)) * Kx @ Kx


def test_steering_angle_matches_its_definition():
    rng = np.random.default_rng(8)
    o = rng.normal(size=(2, 3))
    term = SteeringAngle(Obstacles(o), gamma=1000.0, beta=20 / np.pi)
    x, v = rng.normal(size=(200, 3)), rng.normal(size=(200, 3))
    phi = term(x, v, 0.0)
    ref = np.zeros_like(phi)
    for i in range(200):
        for j in range(2):
            b = o[j] - x[i]
            ang = math.acos(b @ v[i] / (np.linalg.norm(b) * np.linalg.norm(v[i])))
            R = _rodrigues(np.cross(b, v[i]), np.pi / 2)
            ref[i] += 1000.0 * (R @ v[i]) * ang * math.exp(-20 / np.pi * ang)
    np.testing.assert_allclose(phi, ref, rtol=1e-7, atol=1e-9)


def test_steering_angle_2d_is_the_planar_3d_one():
    rng = np.random.default_rng(9)
    o = rng.normal(size=(3, 2))
    x, v = rng.normal(size=(300, 2)), rng.normal(size=(300, 2))
    p2 = SteeringAngle(Obstacles(o))(x, v, 0.0)
    pad = np.zeros((300, 1))
    p3 = SteeringAngle(Obstacles(np.hstack([o, np.zeros((3, 1))])))(
        np.hstack([x, pad]), np.hstack([v, pad]), 0.0
    )
    np.testing.assert_allclose(p2, p3[:, :2], rtol=1e-12, atol=1e-12)
    assert np.array_equal(p3[:, 2], np.zeros(300))
    # R v is perpendicular to v and points away from the obstacle.
    one = SteeringAngle(Obstacles(o[0]), gamma=1.0, beta=1.0)
    phi = one(x, v, 0.0)
    assert np.abs((phi * v).sum(1)).max() < 1e-12
    assert ((phi * (o[0] - x)).sum(1) <= 1e-15).all()


def test_steering_angle_singular_points_are_finite():
    term = SteeringAngle(Obstacles([[1.0, 0.0, 0.0]]))
    x = np.zeros((4, 3))
    x[3] = [1.0, 0.0, 0.0]  # at the obstacle
    v = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-2.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    phi = term(x, v, 0.0)
    assert np.array_equal(phi, np.zeros((4, 3)))  # v = 0, parallel, antiparallel, at center
    term2 = SteeringAngle(Obstacles([[1.0, 0.0]]))
    phi2 = term2(np.zeros((3, 2)), np.array([[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0]]), 0.0)
    assert np.array_equal(phi2, np.zeros((3, 2)))
    with pytest.raises(UsageError, match="works in 2-D and 3-D, the obstacles have 4"):
        SteeringAngle(Obstacles(np.zeros((1, 4))))


# --- validation, parsing, clearance ------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"centers": np.zeros((0, 2))}, "no obstacles: centers has shape (0, n_dims)"),
        ({"centers": np.zeros((2, 2, 2))}, "must have shape (n_obstacles, n_dims), got (2, 2, 2)"),
        ({"centers": [[0.0, np.nan]]}, "obstacle centers contain NaN or inf (first at obstacle 0)"),
        ({"centers": np.zeros((2, 2)), "radii": [1.0]}, "obstacle radii must have shape (2,)"),
        (
            {"centers": np.zeros((2, 2)), "radii": [1.0, -0.5]},
            "obstacle radius must be >= 0, got -0.5 (obstacle 1)",
        ),
        (
            {"centers": np.zeros((2, 2)), "radii": [1.0, np.inf]},
            "obstacle radii contain NaN or inf (first at obstacle 1)",
        ),
        (
            {"centers": np.zeros((2, 2)), "velocities": np.zeros((2, 3))},
            "obstacle velocities must have shape (2, 2), got (2, 3)",
        ),
    ],
)
def test_obstacles_validation(kwargs, message):
    with pytest.raises(DataError) as info:
        Obstacles(**kwargs)
    assert message in str(info.value)


def test_obstacles_are_frozen_and_read_only():
    obs = Obstacles([1.0, 2.0], 0.5, [0.1, 0.0])
    assert obs.n_obstacles == 1 and obs.n_dims == 2 and obs.moving
    np.testing.assert_allclose(obs.positions(2.0), [[1.2, 2.0]])
    with pytest.raises(ValueError):
        obs.centers[0, 0] = 3.0
    with pytest.raises(AttributeError):
        obs.radii = np.zeros(1)
    both = Obstacles.stack([obs, Obstacles([[0.0, 0.0]])])
    assert both.n_obstacles == 2 and both.radii.tolist() == [0.5, 0.0]


@pytest.mark.parametrize(
    ("make", "error", "message"),
    [
        (lambda o: DynamicPotentialField(o, lam=0.0), UsageError, "lam must be positive, got 0.0"),
        (
            lambda o: DynamicPotentialField(o, beta=0.5),
            UsageError,
            "beta must be >= 1, got 0.5 (below 1 the field is unbounded at theta = pi/2)",
        ),
        (lambda o: DynamicPotentialField(o, tau=-1), UsageError, "tau must be positive, got -1.0"),
        (lambda o: SteeringAngle(o, gamma="x"), UsageError, "gamma must be a number, got 'x'"),
        (lambda o: avoidance(o, "magnet"), UsageError, "unknown avoidance method 'magnet'"),
        (lambda o: avoidance(o, "park", gamma=3.0), UsageError, "gamma is a parameter of the"),
        (lambda o: avoidance(o, "steering", lam=3.0), UsageError, "lam is a parameter of the park"),
        (
            lambda o: DynamicPotentialField(o)(np.zeros((1, 3)), np.zeros((1, 3)), 0.0),
            UsageError,
            "obstacles have 2 dimensions, the motion has 3",
        ),
    ],
)
def test_term_arguments(make, error, message):
    with pytest.raises(error) as info:
        make(Obstacles([[0.0, 0.0]]))
    assert message in str(info.value)


def test_min_clearance_brute_force_and_moving():
    rng = np.random.default_rng(6)
    x = rng.normal(size=(4, 50, 3))
    t = np.linspace(0, 1, 50)
    obs = Obstacles(rng.normal(size=(3, 3)), [0.0, 0.2, 5.0], rng.normal(size=(3, 3)))
    pos = obs.centers[None] + obs.velocities[None] * t[:, None, None]  # (n, k, d)
    dist = np.linalg.norm(x[:, :, None, :] - pos[None], axis=-1) - obs.radii
    np.testing.assert_allclose(min_clearance(x, obs, t), dist.min(axis=(1, 2)), rtol=1e-12)
    np.testing.assert_allclose(clearance(x, obs, t), dist.min(axis=2), rtol=1e-12)
    assert (min_clearance(x, obs, t) < 0).all()  # inside the big one: negative
    assert min_clearance(x[0], obs, t).shape == ()
    with pytest.raises(UsageError, match="t must have shape"):
        min_clearance(x, obs, t[:-1])
    with pytest.raises(UsageError, match="obstacles have 3 dimensions, the motion has 2"):
        min_clearance(x[..., :2], obs, t)


def test_relative_lambda_scales_with_the_movement_size_squared():
    from core_demos import smooth_demo

    from dmpctl.core.coupling.avoidance import relative_lambda
    from dmpctl.core.coupling.park import DEFAULT_LAM
    from dmpctl.core.demo import Demo

    demo = smooth_demo(2, seed=3)
    small = dmpctl.learn(Demo(demo.t, demo.y * 0.01), 20)
    big = dmpctl.learn(Demo(demo.t, demo.y), 20)
    assert relative_lambda(big) == pytest.approx(1e4 * relative_lambda(small), rel=1e-6)
    assert relative_lambda(big, 2.0) == pytest.approx(2 * relative_lambda(big) / DEFAULT_LAM)
