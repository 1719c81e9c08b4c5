"""The Cartesian kind through the primitive interface (dmpctl.core.primitive)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dmpctl.core import quaternion as Q
from dmpctl.core.cartesian import (
    KIND,
    POSE_NAMES,
    CartesianDMP,
    learn_cartesian,
    rollout_cartesian,
    rollout_cartesian_batch,
)
from dmpctl.core.primitive import (
    BatchRequest,
    LearnSettings,
    Primitive,
    RolloutRequest,
    State,
)
from dmpctl.errors import DataError, UsageError
from dmpctl.io import read_demos

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"


@pytest.fixture(scope="module")
def pose_demo():
    return read_demos(str(SAMPLES / "ee_pose.csv"))[0]


@pytest.fixture(scope="module")
def prim(pose_demo) -> CartesianDMP:
    return learn_cartesian(pose_demo)


def turned(prim, rotvec) -> np.ndarray:
    return Q.qmul(Q.from_rotation_vector(rotvec), prim.q_goal)


def test_is_a_primitive(prim):
    assert isinstance(prim, Primitive)
    assert CartesianDMP.kind == "cartesian" and prim.kind == "cartesian"
    assert [o.name for o in prim.rollout_options] == ["start_quat", "goal_quat", "orientation"]
    assert [o.type for o in prim.rollout_options] == ["quaternion", "quaternion", "choice"]
    assert prim.rollout_options[2].choices == ("relative", "absolute")
    assert prim.names == POSE_NAMES and prim.n_dims == 7
    assert prim.point_names == ("x", "y", "z")
    assert prim.x0.shape == prim.goal.shape == (3,)
    assert prim.duration == prim.tau == pytest.approx(3.6)
    assert prim.listing() == {"duration": prim.tau}


def test_rollout_by_request_equals_rollout_cartesian(prim):
    goal_q = 2.0 * turned(prim, [0.3, 0.0, 0.2])  # normalized by the request
    request = RolloutRequest(
        start=prim.x0 + 0.01,
        goal=prim.goal + [0.1, 0.0, -0.05],
        v0=np.array([0.01, 0.0, 0.0]),
        duration=2.5,
        dt=0.02,
        options={"goal_quat": goal_q, "start_quat": prim.q0},
    )
    r = prim.rollout(request)
    pose = rollout_cartesian(
        prim,
        x0=request.start,
        goal=request.goal,
        v0=request.v0,
        q0=prim.q0 / np.linalg.norm(prim.q0),
        q_goal=goal_q / np.linalg.norm(goal_q),
        duration=2.5,
        dt=0.02,
    )
    full = pose.to_trajectory()
    for field in ("t", "x", "v", "a"):
        assert np.array_equal(getattr(r.traj, field), getattr(full, field)), field
    assert r.traj.names == POSE_NAMES and r.path.names == ("x", "y", "z")
    assert np.array_equal(r.path.x, pose.position) and np.array_equal(r.path.v, pose.velocity)
    assert np.array_equal(r.orientation, pose.orientation)
    assert np.array_equal(r.goal, request.goal)
    target = goal_q / np.linalg.norm(goal_q)
    assert r.info["final_angle_error"] == float(Q.qdist(pose.orientation[-1], target))
    assert r.info["final_angle_error"] < 1e-4
    assert r.info["peak_angular_vel"] == np.linalg.norm(pose.angular_velocity, axis=1).max()
    assert r.info["peak_angular_acc"] == np.linalg.norm(pose.angular_acceleration, axis=1).max()


def test_learned_rollout_and_time_scale(prim):
    r = prim.rollout(RolloutRequest())
    pose = rollout_cartesian(prim, duration=prim.tau)
    assert np.array_equal(r.traj.x, pose.to_trajectory().x)
    assert np.array_equal(r.goal, prim.goal)
    slow = prim.rollout(RolloutRequest(time_scale=2.0))
    assert np.array_equal(slow.traj.x, prim.rollout(RolloutRequest(duration=2 * prim.tau)).traj.x)
    assert slow.traj.t[-1] == pytest.approx(2 * prim.tau)


def test_batch_run_equals_the_single_rollout(prim):
    # Not bit for bit: the batch superposes responses where a single rollout combines its
    # input first (dmpctl.core.discrete.rollout), and always derives the rotation-vector
    # start from the orientations. Measured: 7e-16 in x, 1e-15 in v, 7e-15 in a.
    goals = prim.goal + np.array([[0.0, 0, 0], [0.1, 0, 0], [0, -0.1, 0.05]])
    goal_q = turned(prim, [0.3, 0.0, 0.2])
    for options in ({}, {"goal_quat": goal_q}):
        b = prim.rollout_batch(BatchRequest(goals=goals, duration=3.0, options=options))
        assert b.n_runs == 3 and b.traj.x.shape == (3, b.traj.t.shape[0], 7)
        assert b.path.x.shape == (3, b.traj.t.shape[0], 3) and b.path.names == ("x", "y", "z")
        assert b.orientation.shape == (3, b.traj.t.shape[0], 4)
        np.testing.assert_array_equal(b.goals, goals)
        for k in range(3):
            r = prim.rollout(RolloutRequest(goal=goals[k], duration=3.0, options=options))
            np.testing.assert_array_equal(b.traj.t, r.traj.t)
            np.testing.assert_allclose(b.traj.x[k], r.traj.x, rtol=0, atol=1e-14)
            np.testing.assert_allclose(b.traj.v[k], r.traj.v, rtol=0, atol=1e-14)
            np.testing.assert_allclose(b.traj.a[k], r.traj.a, rtol=0, atol=1e-13)
            np.testing.assert_allclose(b.orientation[k], r.orientation, rtol=0, atol=1e-14)
            for key, value in r.info.items():
                assert b.info[key].shape == (3,)
                assert b.info[key][k] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_batch_by_request_equals_rollout_cartesian_batch(prim):
    starts = prim.x0 + np.array([[0.0, 0, 0], [0.02, 0, 0]])
    goal_q = turned(prim, [0.0, 0.4, 0.0])
    b = prim.rollout_batch(BatchRequest(starts=starts, options={"goal_quat": goal_q}))
    pose = rollout_cartesian_batch(prim, x0=starts, q_goals=goal_q, duration=prim.tau)
    assert np.array_equal(b.traj.x, pose.to_trajectory().x)
    np.testing.assert_array_equal(b.goals, np.stack([prim.goal, prim.goal]))


@pytest.mark.parametrize("k", [0, 40, 180, -1])
def test_a_handover_state_reproduces_the_rollout_at_that_sample(prim, k):
    # Position and velocity columns come back exactly; the quaternion through
    # e0 = 2 log(q g*) and omega = 2 vec(dq/dt q*) to rounding (measured: 2.2e-16).
    goal, goal_q = prim.goal + [0.1, 0, 0], turned(prim, [0.3, 0.0, 0.2])
    r = prim.rollout(RolloutRequest(goal=goal, options={"goal_quat": goal_q}))
    state = prim.handover(r.traj, k)
    assert isinstance(state, State) and state.x.shape == state.v.shape == (7,)
    np.testing.assert_array_equal(state.x, r.traj.x[k])
    nxt = prim.rollout(RolloutRequest(state=state, goal=goal, duration=2.0))
    np.testing.assert_array_equal(nxt.traj.x[0, :3], r.traj.x[k, :3])
    np.testing.assert_array_equal(nxt.traj.v[0, :3], r.traj.v[k, :3])
    np.testing.assert_allclose(nxt.orientation[0], r.orientation[k], rtol=0, atol=1e-15)
    np.testing.assert_allclose(nxt.traj.v[0, 3:], r.traj.v[k, 3:], rtol=0, atol=1e-15)


def test_the_state_excludes_start_v0_and_start_quat(prim):
    state = prim.handover(prim.rollout(RolloutRequest()).traj, 10)
    for extra in ({"start": prim.x0}, {"v0": np.zeros(3)}, {"options": {"start_quat": prim.q0}}):
        with pytest.raises(UsageError, match="a start state excludes start, v0 and start_quat"):
            prim.rollout(RolloutRequest(state=state, **extra))


def test_the_grid_of_a_task(prim):
    r = prim.rollout(RolloutRequest(dt=0.01))
    on_grid = prim.rollout(RolloutRequest(dt=0.5, t_end=99.0, grid=r.traj.t))
    np.testing.assert_array_equal(on_grid.traj.t, r.traj.t)
    np.testing.assert_allclose(on_grid.traj.x, r.traj.x, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"goal_quat": [0.0, 0, 0, 0]}, "goal_quat: the zero quaternion is not a rotation"),
        ({"start_quat": np.zeros(4)}, "start_quat: the zero quaternion is not a rotation"),
        ({"goal_quat": [1.0, 0, 0]}, r"goal_quat: expected 4 values \(w, x, y, z\), got 3"),
        ({"goal_quat": [1.0, np.nan, 0, 0]}, "goal_quat contains NaN or inf"),
        ({"cycles": 2.0}, "cycles does not apply to cartesian primitives"),
    ],
)
def test_bad_options_are_refused(prim, options, message):
    with pytest.raises(UsageError, match=f"^{message}$"):
        prim.rollout(RolloutRequest(options=options))
    with pytest.raises(UsageError, match=f"^{message}$"):
        prim.rollout_batch(BatchRequest(options=options))


def test_coupling_terms_are_refused(prim):
    message = "^coupling terms \\(obstacle avoidance\\) do not apply to cartesian primitives$"
    with pytest.raises(UsageError, match=message):
        prim.rollout(RolloutRequest(couplings=(object(),)))
    with pytest.raises(UsageError, match=message):
        prim.rollout_batch(BatchRequest(couplings=(object(),)))


def test_a_bad_time_scale_is_refused(prim):
    with pytest.raises(DataError, match="^time_scale must be positive, got -1.0$"):
        prim.rollout(RolloutRequest(time_scale=-1.0))


def test_quality_has_the_keys_of_a_record(prim, pose_demo):
    q = prim.quality(pose_demo)
    assert list(q) == ["rmse", "max_error", "final_error", "angle_rmse", "angle_max_error"]
    assert q["rmse"] <= 1e-4 and q["angle_rmse"] <= 1e-3


@pytest.mark.parametrize(
    "change, message",
    [
        ({"K": "abc"}, "p: K must be a number, got 'abc'"),
        ({"version": 99}, "p: unsupported cartesian primitive version 99"),
        ({"weights": np.zeros(50)}, "p: weights must have shape (n, 6), got (50,)"),
        ({"centers": np.zeros(49)}, "p: centers must have shape (50,), got (49,)"),
        ({"x0": np.zeros(7)}, "p: x0 must have shape (3,), got (7,)"),
        ({"omega0": np.zeros((1, 3))}, "p: omega0 must have shape (3,), got (1, 3)"),
        ({"units": ("m",) * 3}, "p: units must have 7 entries, got 3"),
        ({"weights": np.full((50, 6), np.nan)}, "p: weights contains NaN or inf"),
        ({"dt": -0.01}, "p: dt must be positive and finite, got -0.01"),
    ],
)
def test_from_mapping_refuses_bad_records(prim, change, message):
    m = {**prim.to_mapping(), **change}
    with pytest.raises(DataError) as e:
        CartesianDMP.from_mapping(m, where="p")
    assert str(e.value) == message


def test_from_mapping_round_trip(prim):
    back = CartesianDMP.from_mapping(prim.to_mapping())
    assert isinstance(back, CartesianDMP)
    a, b = prim.to_mapping(), back.to_mapping()
    assert list(a) == list(b)
    for key, value in a.items():
        assert np.array_equal(value, b[key]) if isinstance(value, np.ndarray) else value == b[key]


def test_the_kind(pose_demo):
    assert KIND.name == "cartesian" and KIND.primitive is CartesianDMP
    assert KIND.matches([pose_demo])
    wrong = replace(pose_demo, names=("x", "y", "z", "qw", "qx", "qy", "elbow"))
    assert not KIND.matches([pose_demo, wrong])
    assert KIND.settings == {"formulation", "placement", "regression", "K", "alpha", "overlap"}
    learned = KIND.learn([pose_demo], LearnSettings())
    assert np.array_equal(learned.dmp.weights, learn_cartesian(pose_demo).dmp.weights)
    assert learned.dmp.K == 400.0  # the Cartesian default, not the discrete one
    stiff = KIND.learn([pose_demo], LearnSettings(n_kernels=20, K=900.0, overlap=0.6))
    ref = learn_cartesian(pose_demo, 20, K=900.0, overlap=0.6)
    assert np.array_equal(stiff.dmp.weights, ref.dmp.weights) and stiff.n_kernels == 20
    with pytest.raises(UsageError, match=r"^automatic kernel counts \(n_kernels = auto\) are"):
        KIND.learn([pose_demo], LearnSettings(n_kernels="auto"))
