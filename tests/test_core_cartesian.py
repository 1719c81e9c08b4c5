"""Quaternion maths and Cartesian DMPs (position + unit-quaternion orientation)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dmpctl.catalog import primitive_from_record, record_from_primitive
from dmpctl.core import quaternion as Q
from dmpctl.core.cartesian import (
    POSE_NAMES,
    CartesianDMP,
    cartesian_reproduction_error,
    learn_cartesian,
    orient_goal,
    rollout_cartesian,
    rollout_cartesian_batch,
)
from dmpctl.core.demo import Demo
from dmpctl.errors import DataError, UsageError
from dmpctl.io import make_quaternions_continuous, read_demos

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"
Z = np.array([0.0, 0.0, 1.0])


def axis_angle(axis, angle) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    return Q.from_rotation_vector(angle * axis / np.linalg.norm(axis))


def rotate(q, v) -> np.ndarray:
    """Rotate vector v by unit quaternion q (v' = q v q*)."""
    p = np.concatenate([[0.0], v])
    return Q.qmul(Q.qmul(q, p), Q.qconj(q))[1:]


def assert_clean(orientation, tol=1e-9):
    """Unit norm within tol, and no sign flip between consecutive samples."""
    norm = np.linalg.norm(orientation, axis=-1)
    assert np.abs(norm - 1.0).max() <= tol
    dots = np.einsum("...i,...i->...", orientation[..., 1:, :], orientation[..., :-1, :])
    assert (dots > 0).all()


def rms(a) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


@pytest.fixture(scope="module")
def pose_demo() -> Demo:
    return read_demos(str(SAMPLES / "ee_pose.csv"))[0]


@pytest.fixture(scope="module")
def cdmp(pose_demo) -> CartesianDMP:
    return learn_cartesian(pose_demo)


def min_jerk(u):
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def turning_demo(rotvec, *, duration=2.0, n=201, q_start=None, source="turn") -> Demo:
    """Moves from (0, 0, 0) to (0.3, 0.1, -0.2) while turning by rotvec (minimum jerk)."""
    t = np.linspace(0.0, duration, n)
    s = min_jerk(t / duration)[:, None]
    pos = s * [0.3, 0.1, -0.2] + 0.02 * np.sin(np.pi * s) * [0, 0, 1]
    q0 = Q.IDENTITY if q_start is None else np.asarray(q_start, dtype=float)
    q = Q.qmul(Q.from_rotation_vector(s * np.asarray(rotvec, dtype=float)), q0)
    return Demo(t, np.hstack([pos, q]), POSE_NAMES, ("m",) * 3 + ("",) * 4, source=source)


# -- quaternion maths -------------------------------------------------------------------------


def test_product_conventions():
    qx = axis_angle([1, 0, 0], np.pi / 2)
    qz = axis_angle(Z, np.pi / 2)
    # v' = q v q*: 90 degrees about z takes x to y
    np.testing.assert_allclose(rotate(qz, [1, 0, 0]), [0, 1, 0], atol=1e-15)
    # qmul(a, b) rotates by b first
    np.testing.assert_allclose(
        rotate(Q.qmul(qz, qx), [0, 1, 0]), rotate(qz, rotate(qx, [0, 1, 0])), atol=1e-15
    )
    np.testing.assert_allclose(rotate(Q.qmul(qz, qx), [0, 1, 0]), [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(Q.qmul(qz, Q.qconj(qz)), Q.IDENTITY, atol=1e-16)
    np.testing.assert_array_equal(Q.qmul(Q.IDENTITY, qx), qx)
    assert Q.qmul(np.zeros((5, 1, 4)), np.zeros((3, 4))).shape == (5, 3, 4)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 1e-3),
    st.floats(0.0, 2 * np.pi - 1e-3),
)
def test_log_and_exp_are_inverse(axis, angle):
    e = angle * np.asarray(axis) / np.linalg.norm(axis)
    q = Q.from_rotation_vector(e)
    assert abs(np.linalg.norm(q) - 1) <= 1e-15
    np.testing.assert_allclose(Q.to_rotation_vector(q), e, atol=1e-12)
    # the same rotation, either sign
    assert Q.qdist(q, -q) <= 1e-15


def test_log_near_identity_is_accurate():
    for theta in [0.0, 1e-300, 1e-15, 1e-12, 1e-8, 1e-4]:
        e = theta * np.array([0.6, -0.8, 0.0])
        q = Q.from_rotation_vector(e)
        np.testing.assert_allclose(Q.to_rotation_vector(q), e, rtol=1e-14, atol=0)
        assert Q.qdist(q, Q.IDENTITY) == pytest.approx(theta, rel=1e-12, abs=0)
    np.testing.assert_array_equal(Q.qexp(np.zeros(3)), Q.IDENTITY)
    np.testing.assert_array_equal(Q.qlog(Q.IDENTITY), np.zeros(3))


def test_log_near_180_degrees_keeps_the_winding():
    for angle in [np.pi - 1e-9, np.pi, np.pi + 1e-9, 1.2 * np.pi]:
        e = angle * np.array([0.0, 0.6, 0.8])
        q = Q.from_rotation_vector(e)
        np.testing.assert_allclose(Q.to_rotation_vector(q), e, atol=1e-12)
        # the distance is the rotation angle folded to [0, pi], accurate at pi
        assert Q.qdist(q, Q.IDENTITY) == pytest.approx(min(angle, 2 * np.pi - angle), abs=1e-12)
    # a full turn: axis undefined, a half angle of pi is returned
    np.testing.assert_array_equal(Q.qlog(-Q.IDENTITY), [np.pi, 0.0, 0.0])


def test_distance_is_accurate_for_tiny_and_near_opposite_rotations():
    q = axis_angle([1, 2, 3], 0.7)
    assert Q.qdist(q, Q.qmul(axis_angle(Z, 1e-10), q)) == pytest.approx(1e-10, rel=1e-6)
    assert Q.qdist(q, Q.qmul(axis_angle(Z, np.pi - 1e-10), q)) == pytest.approx(
        np.pi - 1e-10, abs=1e-14
    )


def test_make_continuous(pose_demo):
    qi = [pose_demo.names.index(n) for n in ("qw", "qx", "qy", "qz")]
    raw = pose_demo.y[:, qi]
    dots = np.einsum("ij,ij->i", raw[1:], raw[:-1])
    assert (dots < 0).sum() == 1  # the sample file's deliberate flip (README)
    fixed = Q.make_continuous(raw)
    assert (np.einsum("ij,ij->i", fixed[1:], fixed[:-1]) > 0).all()
    np.testing.assert_array_equal(fixed, make_quaternions_continuous(raw))
    np.testing.assert_array_equal(Q.make_continuous(raw, reference=-raw[0])[0], -raw[0])


def test_angular_velocity_and_acceleration_match_finite_differences():
    g = Q.qnormalize(np.array([0.3, -0.5, 0.2, 0.7]))

    def e_of(t):
        return np.stack([2 * np.sin(t), np.cos(3 * t), 0.5 * t**2], axis=-1) * 1.3

    t = np.linspace(0.1, 1.5, 7)
    h = 1e-5
    e, ep, em = e_of(t), e_of(t + h), e_of(t - h)
    de, dde = (ep - em) / (2 * h), (ep - 2 * e + em) / h**2
    omega, alpha = Q.angular_velocity_acceleration(e, de, dde)
    q = lambda tt: Q.qmul(Q.from_rotation_vector(e_of(tt)), g)  # noqa: E731
    dq = (q(t + h) - q(t - h)) / (2 * h)
    np.testing.assert_allclose(omega, 2 * Q.qmul(dq, Q.qconj(q(t)))[:, 1:], atol=1e-8)
    np.testing.assert_allclose(Q.angular_velocity(e, de), omega, atol=1e-14)
    np.testing.assert_allclose(Q.rotation_vector_rate(e, omega), de, atol=1e-12)

    def omega_at(tt):
        return Q.angular_velocity(e_of(tt), (e_of(tt + h) - e_of(tt - h)) / (2 * h))

    k = 1e-4
    np.testing.assert_allclose(alpha, (omega_at(t + k) - omega_at(t - k)) / (2 * k), atol=1e-5)
    # quaternion derivatives: dq/dt = 1/2 omega q
    dq2, _ = Q.quaternion_derivatives(q(t), omega, alpha)
    np.testing.assert_allclose(dq2, dq, atol=1e-8)


def test_jacobian_series_match_closed_forms_at_the_switch():
    de, dde = np.array([0.3, -0.2, 0.5]), np.array([1.0, 2.0, 3.0])
    for theta in (0.999e-2, 1.001e-2):
        e = theta * np.array([0.48, 0.6, -0.64])
        omega, alpha = Q.angular_velocity_acceleration(e, de, dde)
        # against the closed forms evaluated in long double-free way at slightly larger theta
        e2 = e * (1 + 1e-9)
        o2, a2 = Q.angular_velocity_acceleration(e2, de, dde)
        np.testing.assert_allclose(omega, o2, atol=1e-9)
        np.testing.assert_allclose(alpha, a2, atol=1e-9)


# -- learning and reproduction ----------------------------------------------------------------


def test_learned_pose_primitive(cdmp, pose_demo):
    assert cdmp.kind == "cartesian"
    assert cdmp.names == POSE_NAMES and cdmp.n_dims == 7
    assert cdmp.tau == pytest.approx(3.6) and cdmp.dt == pytest.approx(0.01)
    np.testing.assert_allclose(cdmp.x0, [0.40, -0.20, 0.45], atol=1e-6)
    np.testing.assert_allclose(cdmp.goal, [0.55, 0.20, 0.25], atol=1e-6)
    # the demo turns 200 degrees about the vertical (README): learned as 200, not -160
    turn = Q.to_rotation_vector(Q.qmul(cdmp.q_goal, Q.qconj(cdmp.q0)))
    np.testing.assert_allclose(turn, np.radians(200) * Z, atol=1e-5)
    assert cdmp.units == ("m", "m", "m", "", "", "", "")


def test_reproduces_the_sample_pose_demo(cdmp, pose_demo):
    """Stated bounds: position RMSE <= 0.1 mm, angle RMSE <= 1 mrad (measured 5.7 um, 0.04 mrad).

    The demo is stored with w >= 0, so it flips sign once: learning makes it continuous.
    """
    q = cartesian_reproduction_error(cdmp, pose_demo)
    assert q.position_rmse <= 1e-4
    assert q.angle_rmse <= 1e-3
    assert q.position_final_error <= 1e-5 and q.angle_final_error <= 1e-4
    assert q.to_dict()["rmse"] == q.position_rmse
    traj = rollout_cartesian(cdmp)
    assert traj.n_steps == pose_demo.n_steps
    assert_clean(traj.orientation)
    assert Q.qdist(traj.orientation[-1], cdmp.q_goal) <= 1e-4
    assert Q.qdist(traj.orientation[0], cdmp.q0) <= 1e-15


@pytest.mark.parametrize("name", ["ee_pose_ros2.mcap", "ee_pose_foxglove.mcap"])
def test_mcap_pose_files_learn_the_same_primitive(cdmp, name):
    demo = read_demos(str(SAMPLES / name))[0]
    assert demo.meta["kind"] == "pose"
    other = learn_cartesian(demo)
    np.testing.assert_array_equal(other.dmp.weights, cdmp.dmp.weights)
    np.testing.assert_array_equal(other.q0, cdmp.q0)
    np.testing.assert_array_equal(other.q_goal, cdmp.q_goal)
    a, b = rollout_cartesian(cdmp), rollout_cartesian(other)
    np.testing.assert_array_equal(a.orientation, b.orientation)
    np.testing.assert_array_equal(a.position, b.position)


def test_a_demo_without_pose_columns_is_refused():
    demo = Demo(np.linspace(0, 1, 20), np.zeros((20, 3)), ("x", "y", "z"), source="xyz.csv")
    with pytest.raises(DataError) as e:
        learn_cartesian(demo)
    assert str(e.value) == (
        "xyz.csv: a Cartesian demonstration needs the dimensions x y z qw qx qy qz "
        "(missing qw qx qy qz; got x y z)"
    )


def test_a_zero_quaternion_is_refused():
    demo = turning_demo([0, 0, 1.0])
    y = demo.y.copy()
    y[5, 3:] = 0.0
    with pytest.raises(DataError, match="^bad.csv: orientation has zero norm$"):
        learn_cartesian(Demo(demo.t, y, POSE_NAMES, source="bad.csv"))


def test_a_full_turn_is_refused():
    demo = turning_demo(np.radians(359.0) * Z, source="spin.csv")
    with pytest.raises(DataError, match="^spin.csv: the orientation turns 359.0 degrees away"):
        learn_cartesian(demo)


def test_columns_may_come_in_any_order():
    demo = turning_demo([0.2, 0.5, -0.3])
    order = [3, 0, 6, 1, 4, 2, 5]
    shuffled = Demo(demo.t, demo.y[:, order], tuple(POSE_NAMES[i] for i in order))
    a, b = learn_cartesian(demo), learn_cartesian(shuffled)
    np.testing.assert_array_equal(a.dmp.weights, b.dmp.weights)


# -- generalization ---------------------------------------------------------------------------


def test_goal_change(cdmp):
    goal = cdmp.goal + [0.1, -0.05, 0.08]
    q_goal = Q.qmul(axis_angle([1, 1, 0], 0.6), cdmp.q_goal)
    traj = rollout_cartesian(cdmp, goal=goal, q_goal=q_goal)
    assert_clean(traj.orientation)
    assert np.linalg.norm(traj.position[-1] - goal) <= 1e-5
    assert Q.qdist(traj.orientation[-1], q_goal) <= 1e-4  # requirement: below 1e-3 rad
    np.testing.assert_allclose(traj.position[0], cdmp.x0, atol=1e-15)
    assert Q.qdist(traj.orientation[0], cdmp.q0) <= 1e-15
    # at rest at the end
    assert (
        np.abs(traj.velocity[-1]).max() <= 1e-3 and np.abs(traj.angular_velocity[-1]).max() <= 1e-3
    )
    # a new start too
    q0 = axis_angle([0, 1, 0], 0.3)
    traj = rollout_cartesian(cdmp, x0=[0, 0, 0], q0=q0, goal=goal, q_goal=q_goal)
    assert_clean(traj.orientation)
    assert Q.qdist(traj.orientation[0], q0) <= 1e-15
    assert Q.qdist(traj.orientation[-1], q_goal) <= 1e-4


def test_duration_change_keeps_position_and_orientation_in_step(cdmp):
    """Same path in space and orientation, stretched in time: tau 2x with dt 2x."""
    base = rollout_cartesian(cdmp)
    slow = rollout_cartesian(cdmp, duration=2 * cdmp.tau, dt=2 * cdmp.dt)
    assert slow.n_steps == base.n_steps
    np.testing.assert_allclose(slow.t, 2 * base.t, rtol=1e-14)
    np.testing.assert_allclose(slow.position, base.position, atol=1e-12)
    np.testing.assert_allclose(slow.orientation, base.orientation, atol=1e-12)
    np.testing.assert_allclose(slow.velocity, base.velocity / 2, atol=1e-11)
    np.testing.assert_allclose(slow.angular_velocity, base.angular_velocity / 2, atol=1e-11)
    np.testing.assert_allclose(slow.angular_acceleration, base.angular_acceleration / 4, atol=1e-9)
    # and a faster one, on its own grid, at the same phase points
    fast = rollout_cartesian(cdmp, duration=cdmp.tau / 3, dt=cdmp.dt / 3)
    np.testing.assert_allclose(fast.position, base.position, atol=1e-12)
    np.testing.assert_allclose(fast.orientation, base.orientation, atol=1e-12)


@pytest.mark.parametrize("angle_deg", [179.9, 180.0, 180.1])
@pytest.mark.parametrize("axis", [[0, 0, 1], [0.3, 0.0, 1.0], [1, 1, 0], [1, 0, 0]])
@pytest.mark.parametrize("winding", ["learned", "shortest"])
def test_goal_rotations_near_180_degrees(cdmp, angle_deg, axis, winding):
    q_goal = Q.qmul(axis_angle(axis, np.radians(angle_deg)), cdmp.q0)
    for q in (q_goal, -q_goal):  # either sign of the goal: the same rotation
        traj = rollout_cartesian(cdmp, q_goal=q, winding=winding)
        assert np.isfinite(traj.orientation).all() and np.isfinite(traj.angular_acceleration).all()
        assert_clean(traj.orientation)
        assert Q.qdist(traj.orientation[-1], q_goal) <= 1e-3  # requirement
        assert Q.qdist(traj.orientation[-1], q_goal) <= 1e-4  # measured: <= 4e-5


def test_goals_near_180_degrees_from_a_small_learned_rotation():
    dmp = learn_cartesian(turning_demo([0.0, 0.3, 0.1]))
    for angle in (np.pi - 1e-6, np.pi, np.pi + 1e-6):
        for axis in ([0, 1, 0], [1, 0, 0], [0.2, -0.7, 0.4]):
            q_goal = axis_angle(axis, angle)
            traj = rollout_cartesian(dmp, q_goal=q_goal)
            assert_clean(traj.orientation)
            assert Q.qdist(traj.orientation[-1], q_goal) <= 1e-4
            # the short way: never more than 180 degrees (+ the learned detour) from the start
            assert Q.qdist(traj.orientation, Q.IDENTITY).max() <= np.pi + 1e-9


def test_winding(cdmp):
    """The 200 degree demo: a goal 10 degrees further turns 210 degrees the learned way."""
    q_goal = Q.qmul(axis_angle(Z, np.radians(210)), cdmp.q0)

    def turned(traj):
        rel = Q.qmul(traj.orientation, Q.qconj(traj.orientation[0]))
        # unwrap the turn about z along the path
        return np.unwrap(2 * np.arctan2(rel[:, 3], rel[:, 0]))[-1]

    learned = rollout_cartesian(cdmp, q_goal=q_goal)
    assert np.degrees(turned(learned)) == pytest.approx(210.0, abs=0.01)
    shortest = rollout_cartesian(cdmp, q_goal=q_goal, winding="shortest")
    assert np.degrees(turned(shortest)) == pytest.approx(-150.0, abs=0.01)
    # a goal equal to the start stays put instead of making a full turn
    home = rollout_cartesian(cdmp, q_goal=cdmp.q0)
    assert abs(np.degrees(turned(home))) <= 0.01
    assert Q.qdist(home.orientation[-1], cdmp.q0) <= 1e-4
    with pytest.raises(UsageError, match="unknown winding 'left'"):
        rollout_cartesian(cdmp, q_goal=q_goal, winding="left")
    sign = orient_goal(cdmp, cdmp.q0[None], -cdmp.q_goal[None], "learned")
    np.testing.assert_array_equal(sign[0], cdmp.q_goal)


def test_identity_orientation_stays_identity():
    demo = turning_demo([0.0, 0.0, 0.0])
    dmp = learn_cartesian(demo)
    np.testing.assert_array_equal(dmp.dmp.weights[:, 3:], 0.0)
    traj = rollout_cartesian(dmp)
    np.testing.assert_array_equal(
        traj.orientation, np.broadcast_to(Q.IDENTITY, traj.orientation.shape)
    )
    np.testing.assert_array_equal(traj.angular_velocity, 0.0)
    assert rms(traj.position - demo.y[:, :3]) <= 1e-5
    # a start rotated by 1e-9 rad is brought to the goal
    q0 = axis_angle([1, 2, 3], 1e-9)
    traj = rollout_cartesian(dmp, q0=q0)
    assert_clean(traj.orientation)
    assert Q.qdist(traj.orientation[-1], Q.IDENTITY) <= 1e-13


@pytest.mark.parametrize("angle", [1e-9, 1e-6, 1e-3])
def test_near_identity_rotations_are_reproduced(angle):
    rotvec = angle * np.array([0.36, 0.48, 0.8])
    q_start = axis_angle([1, 0, 0], 0.4)
    demo = turning_demo(rotvec, q_start=q_start)
    dmp = learn_cartesian(demo)
    q = cartesian_reproduction_error(dmp, demo)
    assert q.angle_rmse <= 1e-3 * angle  # relative accuracy, no loss near the identity
    traj = rollout_cartesian(dmp)
    assert_clean(traj.orientation)
    turn = Q.to_rotation_vector(Q.qmul(traj.orientation[-1], Q.qconj(traj.orientation[0])))
    np.testing.assert_allclose(turn, rotvec, rtol=1e-3, atol=0)


def test_velocities_are_consistent_with_the_path(cdmp):
    traj = rollout_cartesian(cdmp, dt=cdmp.tau / 3600)
    t, q = traj.t, traj.orientation
    dq = np.gradient(q, t, axis=0)
    omega_fd = 2 * Q.qmul(dq, Q.qconj(q))[:, 1:]
    np.testing.assert_allclose(traj.angular_velocity[2:-2], omega_fd[2:-2], atol=1e-4)
    alpha_fd = np.gradient(traj.angular_velocity, t, axis=0)
    np.testing.assert_allclose(traj.angular_acceleration[2:-2], alpha_fd[2:-2], atol=2e-3)
    vel_fd = np.gradient(traj.position, t, axis=0)
    np.testing.assert_allclose(traj.velocity[2:-2], vel_fd[2:-2], atol=1e-5)


def test_to_trajectory(cdmp):
    pose = rollout_cartesian(cdmp)
    traj = pose.to_trajectory()
    assert traj.names == POSE_NAMES
    assert traj.x.shape == (pose.n_steps, 7) and traj.v.shape == traj.a.shape == traj.x.shape
    np.testing.assert_array_equal(traj.x[:, :3], pose.position)
    np.testing.assert_array_equal(traj.x[:, 3:], pose.orientation)
    dq = np.gradient(pose.orientation, pose.t, axis=0)
    np.testing.assert_allclose(traj.v[2:-2, 3:], dq[2:-2], atol=2e-3)


def test_batch_equals_single_rollouts(cdmp):
    goals = cdmp.goal + np.array([[0, 0, 0], [0.1, 0, 0], [0, -0.1, 0.05]])
    q_goals = np.stack([Q.qmul(axis_angle(a, 0.4), cdmp.q_goal) for a in ([1, 0, 0], Z, [1, 1, 1])])
    batch = rollout_cartesian_batch(cdmp, goals=goals, q_goals=q_goals)
    assert batch.n_runs == 3 and batch.orientation.shape == (3, batch.t.shape[0], 4)
    assert_clean(batch.orientation)
    for i in range(3):
        one = rollout_cartesian(cdmp, goal=goals[i], q_goal=q_goals[i])
        run = batch.run(i)
        np.testing.assert_allclose(run.position, one.position, atol=1e-13)
        np.testing.assert_allclose(run.orientation, one.orientation, atol=1e-13)
        np.testing.assert_allclose(run.angular_velocity, one.angular_velocity, atol=1e-11)
    with pytest.raises(UsageError):
        rollout_cartesian_batch(cdmp, goals=goals, q_goals=q_goals[:2])


def test_bad_rollout_arguments(cdmp):
    with pytest.raises(UsageError, match="goal orientation has zero norm"):
        rollout_cartesian(cdmp, q_goal=[0, 0, 0, 0])
    with pytest.raises(UsageError, match=r"start orientation must have shape \(4,\)"):
        rollout_cartesian(cdmp, q0=[1, 0, 0])
    with pytest.raises(DataError, match="goal must have 3 values"):
        rollout_cartesian(cdmp, goal=[1, 2])


# -- storage ----------------------------------------------------------------------------------


def test_mapping_round_trip_gives_bit_identical_rollouts(cdmp, tmp_path):
    from dmpctl.storage import Library

    m = cdmp.to_mapping()
    assert (
        m["version"] == 3
        and m["gate"] == "linear_tail"
        and m["names"] == POSE_NAMES
        and m["weights"].shape == (50, 6)
        and m["tail_weights"].shape == (1, 6)
    )
    for key, value in m.items():
        assert type(value) in (np.ndarray, float, str, tuple, int), key
    lib = Library(tmp_path / "lib.h5")
    lib.put("pose", record_from_primitive(cdmp, meta={}))
    back = primitive_from_record(lib.get("pose"), where="lib.h5: pose")
    assert isinstance(back, CartesianDMP)
    summary = lib.summary("pose")
    assert summary["n_dims"] == 7 and summary["n_kernels"] == 50
    assert summary["duration"] == pytest.approx(3.6)
    kw = {"goal": [0.5, 0.1, 0.3], "q_goal": axis_angle([1, 0, 0], 2.0), "duration": 2.0}
    for args in ({}, kw):
        a, b = rollout_cartesian(cdmp, **args), rollout_cartesian(back, **args)
        for field in ("position", "orientation", "velocity", "angular_velocity"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field


@pytest.mark.parametrize(
    "change, message",
    [
        ({"q0": None}, "p: cartesian primitive is missing q0"),
        ({"version": 7}, "p: unsupported cartesian primitive version 7"),
        ({"weights": np.zeros((50, 3))}, "p: weights must have shape (n, 6), got (50, 3)"),
        ({"q_goal": np.zeros(3)}, "p: q_goal must have shape (4,), got (3,)"),
        ({"q0": np.array([2.0, 0, 0, 0])}, "p: q0 must be a unit quaternion"),
        ({"omega0": np.array([0, np.inf, 0])}, "p: omega0 contains NaN or inf"),
        ({"names": ("a",) * 7}, "p: names must be x y z qw qx qy qz, got a a a a a a a"),
        ({"tau": 0.0}, "p: tau must be positive and finite, got 0.0"),
        ({"formulation": "bogus"}, "p: unknown formulation 'bogus' (known: ijspeert, pastor)"),
    ],
)
def test_malformed_mappings_are_refused(cdmp, change, message):
    m = cdmp.to_mapping()
    for k, v in change.items():
        if v is None:
            del m[k]
        else:
            m[k] = v
    with pytest.raises(DataError) as e:
        CartesianDMP.from_mapping(m, where="p")
    assert str(e.value) == message


def test_position_view(cdmp):
    from dmpctl.core.discrete.rollout import rollout

    pos = cdmp.position
    assert pos.names == ("x", "y", "z") and pos.n_dims == 3
    np.testing.assert_allclose(rollout(pos).x, rollout_cartesian(cdmp).position, atol=1e-12)


def test_ijspeert_formulation(pose_demo):
    dmp = learn_cartesian(pose_demo, formulation="ijspeert")
    q = cartesian_reproduction_error(dmp, pose_demo)
    assert q.angle_rmse <= 1e-3 and q.position_rmse <= 1e-4


def test_fused_pose_states_match_the_quaternion_functions():
    from dmpctl.core.cartesian.coordinates import pose_states

    rng = np.random.default_rng(4)
    e = rng.normal(size=(400, 3)) * np.geomspace(1e-12, 5.0, 400)[:, None]
    de, dde = rng.normal(size=(2, 400, 3))
    g = Q.qnormalize(rng.normal(size=4))
    q, omega, alpha = pose_states(e, de, dde, g)
    np.testing.assert_allclose(q, Q.qmul(Q.from_rotation_vector(e), g), atol=1e-15)
    o2, a2 = Q.angular_velocity_acceleration(e, de, dde)
    np.testing.assert_allclose(omega, o2, atol=1e-14)
    np.testing.assert_allclose(alpha, a2, atol=1e-13)
