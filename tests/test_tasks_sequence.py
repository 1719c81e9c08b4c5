"""Sequencing: hand-over state to state, continuity at the boundaries, blending, timing."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dmpctl.core.demo import Demo
from dmpctl.core.discrete.fit import learn
from dmpctl.core.discrete.rollout import rollout
from dmpctl.errors import DataError
from dmpctl.tasks.blend import correction
from dmpctl.tasks.model import GoalSpec, Step, Task
from dmpctl.tasks.sequence import compose


def minjerk_demo(a, b, T, names=("x", "y"), rate=100, curve=0.0):
    t = np.arange(round(T * rate) + 1) / rate
    s = t / T
    m = 10 * s**3 - 15 * s**4 + 6 * s**5
    y = np.asarray(a) + (np.asarray(b) - np.asarray(a)) * m[:, None]
    y[:, -1] += curve * np.sin(np.pi * s)  # a bow, so that the shape matters
    return Demo(t, y, names=names)


@pytest.fixture(scope="module")
def prims():
    return {
        "right": learn(minjerk_demo([0, 0], [1, 0.5], 1.0, curve=0.2), 30),
        "up": learn(minjerk_demo([1, 0.5], [0.8, 1.5], 0.8, curve=-0.1), 30),
        "back": learn(minjerk_demo([0.8, 1.5], [0, 0], 1.2), 30),
        "xyz": learn(minjerk_demo([0, 0, 0], [1, 1, 1], 1.0, names=("x", "y", "z")), 20),
    }


TASK = Task(steps=(Step("right"), Step("up"), Step("back")), source="t.toml")
#: A fine grid, so that finite differences resolve the rollouts (whose accelerations
#: ring in their first ~0.1 s): a jump of J in x (or v) shows as J / (2 dt) below.
FINE = replace(TASK, dt=0.001)


def fd_consistency(t, x, v):
    """Largest |dx/dt - v| with central differences (O(dt^2) for a smooth x)."""
    d = (x[2:] - x[:-2]) / (t[2:, None] - t[:-2, None])
    return np.abs(d - v[1:-1])


def test_the_hand_over_correction_and_its_derivatives():
    da, dj = np.array([1.0, 0.0, -2.0]), np.array([0.0, 50.0, 10.0])
    B, Bj, n = 0.2, np.array([0.2, 0.05, 0.1]), 4001
    c = correction(da, dj, B, Bj, n)
    t = np.linspace(0, B, n)
    # c and c' vanish at both ends, c'' starts at -da; everything vanishes at B
    np.testing.assert_allclose(c[:, 0], [[0, 0, 0], [0, 0, 0], -da], atol=1e-12)
    np.testing.assert_allclose(c[:, -1], 0.0, atol=1e-12)
    # the jerk at the start is -dj, and 0 at the end (c'' differentiated numerically)
    jerk0 = (-3 * c[2, 0] + 4 * c[2, 1] - c[2, 2]) / (2 * (t[1] - t[0]))
    np.testing.assert_allclose(jerk0, -dj, rtol=1e-3, atol=1e-3)
    jerk_end = (3 * c[2, -1] - 4 * c[2, -2] + c[2, -3]) / (2 * (t[1] - t[0]))
    assert np.abs(jerk_end).max() < 1e-5 * np.abs(np.diff(c[2], axis=0) / (t[1] - t[0])).max()
    # c' and c'' are the derivatives of c
    np.testing.assert_allclose(np.gradient(c[0], t, axis=0)[1:-1], c[1, 1:-1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(c[1], t, axis=0)[1:-1], c[2, 1:-1], atol=1e-4)
    # the acceleration added: -da at the start, at most 0.72 |da| the other way, and for a
    # jerk jump 0.0405 |dj| Bj
    a_only = correction(np.array([1.0]), np.array([0.0]), B, np.array([B]), n)[2, :, 0]
    assert a_only.min() == -1.0 and 0.71 < a_only.max() < 0.72
    j_only = correction(np.array([0.0]), np.array([1.0]), B, np.array([0.1]), n)[2, :, 0]
    assert 0.04 * 0.1 < np.abs(j_only).max() < 0.0405 * 0.1


def test_each_step_starts_where_the_previous_ended(prims):
    assert compose(TASK, prims).dt == pytest.approx(0.01)  # the primitives' dt
    c = compose(FINE, prims)
    tr = c.trajectory
    assert tr.names == ("x", "y")
    # no hold, no blend: the total is the sum of the learned durations
    assert tr.t[-1] == pytest.approx(1.0 + 0.8 + 1.2)
    h = c.dt
    assert h == pytest.approx(0.001)
    for b, s in zip(c.boundaries, c.steps[1:], strict=True):
        assert b.jump_pos == 0.0  # the new rollout starts exactly at the old position
        assert b.jump_vel < 1e-12  # ... and velocity
        i = int(round(b.t / h))
        prev = c.steps[b.after - 1]
        assert np.array_equal(s.start, tr.x[i])
        assert prev.t_end == s.t_start == b.t
    # every step reaches its (learned) goal
    for s, name in zip(c.steps, ("right", "up", "back"), strict=True):
        assert np.array_equal(s.goal, prims[name].goal)
        assert s.final_error < 2e-3
    # the sampled trajectory is continuous: x and v are consistent everywhere
    assert fd_consistency(tr.t, tr.x, tr.v).max() < 5e-3  # a jump J in x: J / (2 dt)
    # without blending the acceleration jumps (the new system's own acceleration), and
    # the derivative of v straddling the hand-over shows half of it: the central difference
    # is the mean of a over [t - h, t + h], a linear on each side (the first step's a
    # extrapolated to the hand-over from its last two samples, where it changes fast)
    for b in c.boundaries:
        assert b.jump_acc > 1
        i = int(round(b.t / h))
        seen = fd_consistency(tr.t[i - 2 : i + 2], tr.v[i - 2 : i + 2], tr.a[i - 2 : i + 2])
        a = tr.a
        left = 2 * a[i - 1] - a[i - 2]  # the first step's a at the hand-over
        want = np.abs((a[i - 1] + left + a[i] + a[i + 1]) / 4 - a[i])
        assert seen.max() == pytest.approx(want.max(), rel=0.05)
        assert np.abs(a[i] - left).max() == pytest.approx(b.jump_acc, rel=0.1)


def test_blending_makes_velocity_and_acceleration_continuous(prims):
    plain = compose(FINE, prims)
    c = compose(replace(FINE, blend=0.2), prims)
    tr = c.trajectory
    assert tr.t[-1] == pytest.approx(3.0 - 2 * 0.2)
    assert c.blend == pytest.approx(0.2)
    for b in c.boundaries:
        assert b.blend == c.blend
        assert b.jump_pos == 0 and b.jump_vel == 0 and b.jump_acc == 0
    # the written v and a are the derivatives of the written x, across the windows too:
    # no jump in x, v or a anywhere (what remains is the rollouts' own h^2 error)
    assert fd_consistency(tr.t, tr.x, tr.v).max() < 5e-3  # a jump J in x: J / (2 dt)
    acc_err = fd_consistency(tr.t, tr.v, tr.a).max()
    plain_err = fd_consistency(plain.trajectory.t, plain.trajectory.v, plain.trajectory.a).max()
    assert plain_err > 1.5  # the unblended acceleration jumps, seen as above
    assert acc_err < 0.1 * plain_err
    assert acc_err < 0.02 * np.abs(tr.a).max()


def test_holds_waits_and_timing(prims):
    task = Task(
        steps=(
            Step("right", wait=0.3, hold=0.5),
            Step("up", duration=1.6, wait=0.2),
            Step("back", tau=0.5, hold=0.25),
        )
    )
    c = compose(task, prims)
    tr = c.trajectory
    assert tr.t[-1] == pytest.approx(0.3 + 1.0 + 0.5 + 0.2 + 1.6 + 0.6 + 0.25)
    i0 = int(round(0.3 / c.dt))
    assert np.all(tr.x[:i0] == tr.x[0]) and np.all(tr.v[: i0 + 1] == 0)
    assert c.steps[0].t_start == pytest.approx(0.3)
    assert c.steps[1].t_start == pytest.approx(2.0)
    assert c.steps[1].duration == 1.6 and c.steps[2].duration == pytest.approx(0.6)
    # at rest after a hold: the next step starts (almost) at rest
    assert np.abs(tr.v[int(round(2.0 / c.dt))]).max() < 1e-2


def test_goals_absolute_partial_and_relative(prims):
    task = Task(
        steps=(
            Step("right", goal=GoalSpec("absolute", named=(("y", 0.7),))),
            Step("up", goal=GoalSpec("relative", (0.5, float("nan")))),
            Step("back", goal=GoalSpec("absolute", (0.1, 0.2)), hold=0.5),
        ),
        start=GoalSpec("absolute", named=(("x", -0.2),)),
    ).resolved(("x", "y"))
    c = compose(task, prims)
    a, b, last = c.steps
    assert c.trajectory.x[0].tolist() == [-0.2, prims["right"].x0[1]]
    assert a.goal.tolist() == [prims["right"].goal[0], 0.7]
    assert np.array_equal(b.goal, b.start + [0.5, 0.0])
    assert last.goal.tolist() == [0.1, 0.2]
    assert np.abs(c.trajectory.x[-1] - [0.1, 0.2]).max() < 1e-3


def test_single_step_is_the_plain_rollout(prims):
    c = compose(Task(steps=(Step("right"),), blend=0.5), prims)
    r = rollout(prims["right"], v0=np.zeros(2))
    assert c.boundaries == () and c.blend == 0
    np.testing.assert_allclose(c.trajectory.x, r.x, rtol=0, atol=1e-12)


def test_dimension_mismatch_is_refused(prims):
    task = Task(steps=(Step("right"), Step("xyz")), source="t.toml")
    with pytest.raises(DataError) as info:
        compose(task, prims)
    assert str(info.value) == (
        "t.toml: step 2: primitive 'xyz' has dimensions x, y, z, but step 1 ('right') has "
        "x, y: consecutive steps must share dimension names"
    )


def test_wrong_goal_length(prims):
    task = Task(steps=(Step("right", goal=GoalSpec("absolute", (1.0, 2.0, 3.0))),), source="t")
    with pytest.raises(DataError) as info:
        compose(task, prims)
    assert str(info.value) == "t: step 1: goal has 3 values, but the dimensions are 2 (x, y)"


def test_blend_longer_than_a_step_is_refused(prims):
    with pytest.raises(DataError) as info:
        compose(replace(TASK, blend=0.45), prims)
    assert str(info.value) == (
        "t.toml: blend 0.45 s does not fit step 2 ('up'): its duration plus hold is 0.8 s, and a "
        "step must last at least as long as the blends into and out of it"
    )


def test_dt_longer_than_a_step(prims):
    with pytest.raises(DataError, match=r"step 2: dt \(0\.9 s\) is longer than the duration"):
        compose(replace(TASK, dt=0.9), prims)


def test_coupled_steps_go_through_the_stepper(prims):
    """A step with obstacles is integrated with its coupling terms (here: a zero term)."""
    task = Task(steps=(Step("xyz", obstacles=((5.0, 5.0, 5.0, 0.1),)), Step("xyz")))
    calls = []

    def factory(step, names, where):
        calls.append((step.primitive, names, where))
        return [lambda x, v, t: np.zeros_like(x)]

    c = compose(task, prims, couplings=factory)
    assert calls == [("xyz", ("x", "y", "z"), "step 1: ")]
    exact = compose(Task(steps=(Step("xyz"), Step("xyz"))), prims)
    assert np.abs(c.trajectory.x - exact.trajectory.x).max() < 1e-4  # RK4 vs exact


def test_obstacles_have_a_center_of_the_primitives_dimensions(prims):
    task = Task(steps=(Step("right", obstacles=((0.5, 0.5, 0.0, 0.1),)),), source="t.toml")
    with pytest.raises(DataError) as info:
        compose(task, prims)
    assert str(info.value) == (
        "t.toml: step 1: obstacles[0] has 4 numbers, but primitive 'right' has 2 dimensions "
        "(x, y): give [x, y, r]"
    )


@pytest.mark.parametrize("method", ["park", "steering"])
def test_a_step_avoids_its_obstacles_and_still_hands_over(prims, method):
    """The straight xyz move passes through (0.5, 0.5, 0.5): with the obstacle it goes round."""
    ball = (0.5, 0.52, 0.5, 0.08)
    free = compose(Task(steps=(Step("xyz", hold=0.5), Step("xyz"))), prims)
    task = Task(steps=(Step("xyz", hold=0.5, obstacles=(ball,), avoidance=method), Step("xyz")))
    c = compose(task, prims)
    first = c.steps[0]
    assert first.min_clearance is not None and first.min_clearance > 0
    assert c.steps[1].min_clearance is None
    x = free.trajectory.x[: int(round(first.t_end / free.dt))]
    assert (np.sqrt(((x - ball[:3]) ** 2).sum(axis=1)) - ball[3]).min() < 0  # free: hits it
    assert first.final_error < 0.02  # the goal is still reached
    b = c.boundaries[0]
    assert b.jump_pos == 0 and b.jump_vel < 1e-12
    s = c.summary()
    assert s["steps"][0]["min_clearance"] == first.min_clearance


def test_summary_is_json_ready(prims):
    import json

    s = compose(replace(TASK, blend=0.1), prims).summary("three")
    text = json.dumps(s)
    assert json.loads(text)["task"] == "three"
    assert [b["after_step"] for b in s["boundaries"]] == [1, 2]
    assert set(s["max_jump"]) == {"position", "velocity", "acceleration"}
    assert [st["primitive"] for st in s["steps"]] == ["right", "up", "back"]
    assert s["n_steps"] == len(compose(replace(TASK, blend=0.1), prims).trajectory.t)


def test_the_task_grid_steps_by_dt_exactly():
    # a controller at 100 Hz gets 100 Hz: sample k at k dt, the end within half a step
    from dmpctl.storage import Library
    from dmpctl.tasks.store import load_primitives
    from dmpctl.tasks.taskfile import read_task_file

    root = Path(__file__).resolve().parents[1]
    lib = Library(root / "library" / "primitives.h5")
    task = read_task_file(str(root / "examples" / "pour_new_cup.toml"))
    prims = load_primitives(lib, task)
    traj = compose(task, prims).trajectory
    dt = min(p.dt for p in prims.values()) if task.dt is None else task.dt
    np.testing.assert_array_equal(traj.t, np.arange(traj.n_steps) * dt)
    fixed = compose(replace(task, dt=0.01), prims).trajectory
    np.testing.assert_array_equal(fixed.t, np.arange(fixed.n_steps) * 0.01)
