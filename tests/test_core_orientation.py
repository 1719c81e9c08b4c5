"""Goal-relative orientation (dmpctl.core.cartesian.relative): the demonstrated turn rotated
and scaled onto a new start-goal rotation, against the forcing term as learned."""

import numpy as np
import pytest
from cli_helpers import run

from dmpctl.core import quaternion as Q
from dmpctl.core.cartesian import POSE_NAMES, learn_cartesian, rollout_cartesian
from dmpctl.core.cartesian.relative import turn_map
from dmpctl.core.cartesian.rollout import rollout_cartesian_batch
from dmpctl.core.demo import Demo
from dmpctl.errors import UsageError


def _demo() -> Demo:
    """Turns 200 degrees about x with a 30-degree excursion about z on the way (not a
    geodesic), while moving 0.3 m."""
    t = np.linspace(0.0, 2.0, 401)
    u = t / 2.0
    s = (10 * u**3 - 15 * u**4 + 6 * u**5)[:, None]
    rotvec = s * [np.radians(200), 0, 0] + np.sin(np.pi * s) * [0, 0, np.radians(30)]
    q = Q.make_continuous(Q.from_rotation_vector(rotvec))
    pos = s * [0.3, 0.0, 0.0]
    return Demo(t, np.hstack([pos, q]), POSE_NAMES, ("m",) * 3 + ("",) * 4)


@pytest.fixture(scope="module")
def prim():
    return learn_cartesian(_demo(), 30)


def _goal(prim, axis, degrees):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return Q.qmul(Q.from_rotation_vector(np.radians(degrees) * axis), prim.q0)


def _rotation_vectors(traj, g):
    return Q.to_rotation_vector(Q.qmul(traj.orientation, Q.qconj(g)[None]))


@pytest.mark.parametrize(("axis", "degrees"), [([1, 0, 0], 17), ([0, 1, 0], 17), ([0, 0, 1], 90)])
def test_a_nearby_goal_turns_there_without_replaying_the_demonstrated_turn(prim, axis, degrees):
    g = _goal(prim, axis, degrees)
    rel = rollout_cartesian(prim, q_goal=g, t_end=2 * prim.tau, orientation="relative")
    dist = Q.qdist(rel.orientation, g[None])
    start = dist[0]
    assert start == pytest.approx(np.radians(degrees), abs=1e-9)
    # Never farther from the goal than it started (the demo's excursion scaled to the turn).
    assert dist.max() <= start * (1 + 0.3) + 1e-12
    k = int(np.argmin(np.abs(rel.t - prim.tau)))
    assert dist[k] < 1e-6 and dist[k:].max() <= dist[k] + 1e-9
    # The forcing term as learned swings most of the demonstrated 200 degrees out and back.
    ab = rollout_cartesian(prim, q_goal=g, orientation="absolute")
    assert Q.qdist(ab.orientation, g[None]).max() > np.radians(90)


def test_relative_is_the_demonstrated_rotation_vector_mapped_by_S(prim):
    """Exactly linear: e'(t) = S e(t) with S e0 = e0' (a scaled smallest rotation)."""
    learned = rollout_cartesian(prim, dt=0.01)
    e = _rotation_vectors(learned, prim.q_goal)
    g = _goal(prim, [0.3, 1.0, -0.2], 60)
    rel = rollout_cartesian(prim, q_goal=g, dt=0.01, orientation="relative")
    e_new = _rotation_vectors(rel, g)
    S = turn_map(e[0], e_new[0])
    assert np.allclose(S @ e[0], e_new[0], atol=1e-12)
    np.testing.assert_allclose(e_new, e @ S.T, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rel.position, learned.position, rtol=0, atol=1e-12)


def test_turn_map_scales_and_rotates_including_opposite_directions():
    a = np.array([0.0, 0.0, 2.0])
    for b in ([1.0, 0.0, 0.0], [0.0, 0.0, -0.5], [0.0, 0.0, 3.0], [0.3, -0.4, 0.1]):
        S = turn_map(a, np.array(b))
        np.testing.assert_allclose(S @ a, b, atol=1e-12)
        R = S / (np.linalg.norm(b) / 2.0)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
    assert np.array_equal(turn_map(a, a), np.eye(3))


def test_the_learned_goal_rolls_out_the_same_in_both_modes(prim):
    rel = rollout_cartesian(prim, q_goal=prim.q_goal, orientation="relative")
    ab = rollout_cartesian(prim, q_goal=prim.q_goal, orientation="absolute")
    np.testing.assert_allclose(rel.orientation, ab.orientation, rtol=0, atol=1e-12)


def test_batches_with_a_turn_per_run_equal_single_rollouts(prim):
    goals = np.stack([_goal(prim, [0, 1, 0], 20), _goal(prim, [1, 0, 0], 150)])
    batch = rollout_cartesian_batch(prim, q_goals=goals, orientation="relative")
    for i, g in enumerate(goals):
        one = rollout_cartesian(prim, q_goal=g, orientation="relative")
        np.testing.assert_allclose(batch.orientation[i], one.orientation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.angular_velocity[i], one.angular_velocity, atol=1e-9)


def test_the_default_is_relative_and_ijspeert_refuses_it(prim):
    g = _goal(prim, [0, 1, 0], 17)
    default = rollout_cartesian(prim, q_goal=g)
    rel = rollout_cartesian(prim, q_goal=g, orientation="relative")
    assert np.array_equal(default.orientation, rel.orientation)
    ij = learn_cartesian(_demo(), 30, formulation="ijspeert")
    with pytest.raises(UsageError, match="orientation relative needs the pastor formulation"):
        rollout_cartesian(ij, q_goal=g, orientation="relative")
    plain = rollout_cartesian(ij, q_goal=g)
    assert np.array_equal(
        plain.orientation, rollout_cartesian(ij, q_goal=g, orientation="absolute").orientation
    )
    with pytest.raises(
        UsageError, match=r"unknown orientation 'sideways' \(known: relative, absolute\)"
    ):
        rollout_cartesian(prim, q_goal=g, orientation="sideways")


def test_the_command_line_offers_the_choice(tmp_path):
    lib = tmp_path / "lib.h5"
    demo = _demo()
    csv = tmp_path / "turn.csv"
    np.savetxt(
        csv,
        np.hstack([demo.t[:, None], demo.y]),
        delimiter=",",
        header="t," + ",".join(POSE_NAMES),
        comments="",
    )
    r = run("learn", "--library", lib, csv, "--name", "turn", "--kernels", "30")
    assert r.exit_code == 0, r.stderr
    g = _goal(learn_cartesian(demo, 30), [0, 1, 0], 17)
    quat = ",".join(f"{v:.12f}" for v in g)
    r = run("rollout", "--library", lib, "turn", "--goal-quat", quat, "--orientation", "sideways")
    assert r.exit_code == 2 and "'sideways' is not one of 'relative', 'absolute'" in r.stderr
    out = {}
    for mode in ("relative", "absolute"):
        r = run(
            "rollout",
            "--library",
            lib,
            "turn",
            "--goal-quat",
            quat,
            "--orientation",
            mode,
            "--json",
        )
        assert r.exit_code == 0, r.stderr
        out[mode] = r.stdout
    assert out["relative"] != out["absolute"]


def test_task_steps_take_the_orientation_mode(tmp_path):
    from cli_helpers import REPO

    from dmpctl.errors import DataError
    from dmpctl.storage import Library
    from dmpctl.tasks.model import task_from_record, task_to_record
    from dmpctl.tasks.sequence import compose
    from dmpctl.tasks.store import load_primitives
    from dmpctl.tasks.taskfile import parse_task

    lib = Library(REPO / "library" / "primitives.h5")
    step = '[[step]]\nprimitive = "ee_pose"\ngoal_quat = [0.0, 0.0, 0.0, 1.0]\n'
    out = {}
    for mode in ("relative", "absolute"):
        task = parse_task(step + f'orientation = "{mode}"\n', "t.toml")
        assert dict(task.steps[0].options)["orientation"] == mode
        pose = ("x", "y", "z", "qw", "qx", "qy", "qz")
        resolved = task.resolved(pose, pose[:3])
        record = task_to_record(resolved, pose, meta={}, point_names=pose[:3])
        assert task_from_record(record, "t")[0].steps[0].options == resolved.steps[0].options
        out[mode] = compose(task, load_primitives(lib, task)).trajectory.x
    assert not np.allclose(out["relative"], out["absolute"])
    with pytest.raises(DataError, match=r"^t.toml: step 1: orientation must be a string, got 3$"):
        parse_task(step + "orientation = 3\n", "t.toml")
    task = parse_task(step + 'orientation = "sideways"\n', "t.toml")
    message = r"^t.toml: step 1: unknown orientation 'sideways' \(known: relative, absolute\)$"
    with pytest.raises(DataError, match=message):
        compose(task, load_primitives(lib, task))
