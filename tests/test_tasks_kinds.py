"""Tasks of every primitive kind, through the primitive interface (issue 13, item 2).

On the shipped library: the strokes (discrete, x, y), ``wiping`` (rhythmic, x, y),
``ee_pose`` (a pose, x y z qw qx qy qz) and ``noisy_reach`` (discrete, x, y, z).
"""

import json
import math
import shutil

import numpy as np
import pytest
from cli_helpers import REPO, run

from dmpctl.core.primitive import RolloutRequest, State
from dmpctl.errors import DataError
from dmpctl.storage import Library
from dmpctl.tasks.model import GoalSpec, task_from_record, task_to_record
from dmpctl.tasks.sequence import compose
from dmpctl.tasks.store import load_primitives
from dmpctl.tasks.taskfile import parse_task

SHIPPED = REPO / "library" / "primitives.h5"
POSE = ("x", "y", "z", "qw", "qx", "qy", "qz")

WIPE = """\
[task]
blend = {blend}

[[step]]                # approach: a discrete stroke to the table
primitive = "s_1"
goal = [0.6, 0.05]
duration = 1.5
wait = 0.3
hold = 0.3

[[step]]                # wipe: three smaller figure-eights where the approach ended
primitive = "wiping"
cycles = 3
amplitude = 0.8
{anchor}

[[step]]                # retreat
primitive = "o_1"
goal = [0.0, 0.0]
hold = 0.3
"""

PICK = """\
[task]
blend = {blend}

[[step]]
primitive = "ee_pose"
hold = 0.2

[[step]]
primitive = "ee_pose"
goal = [0.3, 0.1, 0.4]
goal_quat = [0.0, 0.0, 0.0, 1.0]
tau = 0.8
"""


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    """A copy of the shipped library (do not modify it)."""
    path = tmp_path_factory.mktemp("shipped") / "primitives.h5"
    shutil.copy(SHIPPED, path)
    return Library(path)


def composed(lib, text, source="t.toml"):
    task = parse_task(text, source)
    return task, compose(task, load_primitives(lib, task))


def fd_error(t, x, v):
    """Largest |dx/dt - v| with central differences (a jump J in x shows as J / (2 dt))."""
    d = (x[2:] - x[:-2]) / (t[2:, None] - t[:-2, None])
    return float(np.abs(d - v[1:-1]).max())


def test_a_rhythmic_step_between_discrete_steps_hands_over_exactly(lib):
    task, c = composed(lib, WIPE.format(blend=0, anchor=""))
    tr, h = c.trajectory, c.dt
    approach, wipe, retreat = c.steps
    wiping = load_primitives(lib, task)["wiping"]
    # the wipe lasts its cycles, at the learned period
    assert wipe.duration == pytest.approx(3 * wiping.period)
    assert wipe.goal is None and wipe.final_error is None and wipe.info["period"] == wiping.period
    for b, s in zip(c.boundaries, (wipe, retreat), strict=True):
        i = int(round(b.t / h))
        assert b.jump_pos == 0.0  # each step starts exactly where the previous one was
        assert b.jump_vel < 1e-12  # ... with its velocity
        assert np.array_equal(s.start, tr.x[i])
    # the wipe's cycle begins where the approach ended: its anchor moved with it
    L0 = (wiping.x0 - wiping.anchor) / wiping.amplitude  # the unit cycle at phase 0
    anchor = np.array(list(wipe.info["anchor"].values()))
    np.testing.assert_allclose(anchor, wipe.start - 0.8 * wiping.amplitude * L0, atol=1e-12)
    assert np.abs(anchor - wiping.anchor).max() > 0.05
    # ... and settles onto the cycle about it, 0.8 times the learned size
    learned = np.ptp(wiping.rollout(RolloutRequest()).traj.x, axis=0)
    k0, k1 = int(round((wipe.t_start + wiping.period) / h)), int(round(wipe.t_end / h))
    np.testing.assert_allclose(np.ptp(tr.x[k0:k1], axis=0), 0.8 * learned, rtol=0.01)
    np.testing.assert_allclose(
        tr.x[k0:k1].max(axis=0) - anchor,
        0.8 * (wiping.rollout(RolloutRequest()).traj.x.max(axis=0) - wiping.anchor),
        rtol=0.01,
    )
    assert retreat.final_error < 1e-3 and np.abs(tr.x[-1]).max() < 1e-3


def test_blending_makes_the_rhythmic_hand_overs_smooth(lib):
    _, plain = composed(lib, WIPE.format(blend=0, anchor=""))
    _, c = composed(lib, WIPE.format(blend=0.2, anchor=""))
    tr = c.trajectory
    assert c.blend == pytest.approx(0.2) and len(c.boundaries) == 2
    for b in c.boundaries:
        assert b.jump_pos == 0 and b.jump_vel == 0 and b.jump_acc == 0
    assert plain.max_jumps()["acceleration"] > 10  # the wipe's own acceleration at once
    # no jump anywhere in x or v on the written samples
    assert fd_error(tr.t, tr.x, tr.v) < 0.2 * fd_error(
        plain.trajectory.t, plain.trajectory.x, plain.trajectory.v
    )
    assert fd_error(tr.t, tr.v, tr.a) < 0.1 * fd_error(
        plain.trajectory.t, plain.trajectory.v, plain.trajectory.a
    )


def test_a_given_anchor_is_kept(lib):
    _, c = composed(lib, WIPE.format(blend=0, anchor="anchor = {x = 0.62, y = 0.05}"))
    wipe = c.steps[1]
    assert wipe.info["anchor"] == {"x": 0.62, "y": 0.05}
    assert c.boundaries[0].jump_pos == 0.0  # it still starts where the approach ended


def test_a_cartesian_task_hands_over_position_and_orientation(lib):
    for blend in (0, 0.3):
        _, c = composed(lib, PICK.format(blend=blend))
        tr = c.trajectory
        assert tr.names == POSE and c.points == ("x", "y", "z")
        q = tr.x[:, 3:]
        assert np.abs(np.linalg.norm(q, axis=1) - 1).max() < 1e-12  # unit, blended too
        b = c.boundaries[0]
        # the position continues exactly; the quaternion columns to rounding (the new
        # rollout starts at q through its rotation vector)
        assert b.jump_pos < 1e-12 and b.jump_vel < 1e-12
        i = int(round(b.t / c.dt))
        np.testing.assert_array_equal(tr.x[i, :3], c.steps[1].start[:3])
        assert np.dot(tr.x[i - 1, 3:], tr.x[i, 3:]) > 0.99  # no sign flip
        first, second = c.steps
        assert second.goal.tolist() == [0.3, 0.1, 0.4] and second.final_error < 1e-4
        assert second.info["final_angle_error"] < 1e-3
        np.testing.assert_allclose(tr.x[-1, 3:], [0, 0, 0, 1], atol=1e-3)
        if blend:
            assert b.jump_acc < 1e-12
    # the renormalized v and a are the derivatives of the written x, in the window too:
    # the finite-difference errors there shrink with the step (as h^2 for v; as h for a,
    # whose rate, the jerk, steps at the window's edges), an inconsistency would not
    errors = []
    for dt in (0.002, 0.001):
        _, c = composed(lib, PICK.format(blend=0.3).replace("[task]", f"[task]\ndt = {dt}"))
        tr, i = c.trajectory, int(round(c.boundaries[0].t / dt))
        w = slice(i - 2, i + int(round(0.3 / dt)) + 3)
        errors.append((fd_error(tr.t[w], tr.x[w], tr.v[w]), fd_error(tr.t[w], tr.v[w], tr.a[w])))
    (x2, v2), (x1, v1) = errors
    assert x1 < 0.3 * x2 and v1 < 0.6 * v2


def test_a_pose_start_is_given_over_the_pose_columns(lib):
    text = PICK.format(blend=0).replace(
        "[task]", "[task]\nstart = {x = 0.5, qw = 0.0, qx = 0.0, qy = 0.0, qz = 2.0}"
    )
    _, c = composed(lib, text)
    x0 = c.trajectory.x[0]
    assert x0[0] == 0.5
    np.testing.assert_allclose(x0[3:], [0.0, 0.0, 0.0, 1.0], rtol=0, atol=1e-15)  # normalized
    assert np.all(c.trajectory.v[0] == 0)  # at rest


def test_start_quat_on_a_step_is_refused(lib):
    text = PICK.format(blend=0).replace("hold = 0.2", "hold = 0.2\nstart_quat = [1, 0, 0, 0]")
    with pytest.raises(DataError) as info:
        composed(lib, text)
    assert str(info.value) == "t.toml: step 1: a start state excludes start, v0 and start_quat"


def test_options_of_another_kind_are_refused_before_any_rollout(lib):
    text = '[[step]]\nprimitive = "s_1"\ncycles = 4\n'
    with pytest.raises(DataError) as info:
        composed(lib, text)
    assert str(info.value) == (
        "t.toml: step 1: cycles does not apply to primitive 's_1' (discrete; its kind "
        "options: none)"
    )
    text = '[[step]]\nprimitive = "wiping"\ngoal_quat = [1, 0, 0, 0]\n'
    with pytest.raises(DataError) as info:
        composed(lib, text)
    assert str(info.value) == (
        "t.toml: step 1: goal_quat does not apply to primitive 'wiping' (rhythmic; its kind "
        "options: cycles, amplitude, anchor, period)"
    )


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("cycles = 'many'", "cycles must be a number, got 'many'"),
        ("cycles = [1, 2]", "cycles must be a number, got a list"),
        ("amplitude = []", "amplitude must be a number or a list of numbers, got a list"),
        ("amplitude = [1, nan]", "amplitude[1] must be a finite number, got nan"),
        ("goal_quat = [1, 0, 0]", "goal_quat must be a list of 4 numbers [w, x, y, z], got a list"),
        (
            "anchor = 3",
            "anchor must be a list of numbers (every dimension in order) or a table of "
            "dimension = number, got 3",
        ),
        ("cycels = 3", "unknown key 'cycels' (did you mean 'cycles'?)"),
    ],
)
def test_kind_option_schema_errors(line, message):
    with pytest.raises(DataError) as info:
        parse_task(f"[[step]]\nprimitive = 'a'\n{line}\n", "f.toml")
    assert str(info.value) == "f.toml: step 1: " + message


def test_kind_options_parse_by_type():
    text = (
        "[[step]]\nprimitive = 'a'\ncycles = 4\namplitude = [1, 1.5]\nanchor = {y = 0.1}\n"
        "[[step]]\nprimitive = 'b'\ngoal_quat = [1, 0, 0, 0]\namplitude = 2\n"
    )
    a, b = parse_task(text).steps
    assert a.options == (
        ("cycles", 4.0),
        ("amplitude", (1.0, 1.5)),
        ("anchor", GoalSpec("absolute", named=(("y", 0.1),))),
    )
    assert b.options == (("goal_quat", (1.0, 0.0, 0.0, 0.0)), ("amplitude", 2.0))


def test_a_kind_refuses_a_value_with_the_step_named(lib):
    text = WIPE.format(blend=0, anchor="").replace("cycles = 3", "cycles = -3")
    with pytest.raises(DataError) as info:
        composed(lib, text)
    assert str(info.value) == "t.toml: step 2: cycles must be positive, got -3.0"
    text = WIPE.format(blend=0, anchor="").replace("cycles = 3", "duration = 2.0\ncycles = 3")
    with pytest.raises(DataError) as info:
        composed(lib, text)
    assert str(info.value) == "t.toml: step 2: give duration or cycles, not both"


def test_kind_options_and_point_names_survive_the_record(lib):
    for text, names, points in (
        (WIPE.format(blend=0.2, anchor="anchor = {y = 0.05}"), ("x", "y"), ("x", "y")),
        (PICK.format(blend=0.3), POSE, ("x", "y", "z")),
    ):
        task = parse_task(text).resolved(names, points)
        record = task_to_record(task, names, meta={}, point_names=points)
        assert record.data["version"] == 2
        assert all(isinstance(s, str) for s in record.data["options"])
        back, back_names = task_from_record(record, "stored")
        assert back_names == names
        assert repr(back.steps) == repr(task.steps)  # repr: NaN == NaN
        prims = load_primitives(lib, task)
        a, b = compose(task, prims).trajectory, compose(back, prims).trajectory
        assert a.x.tobytes() == b.x.tobytes() and a.v.tobytes() == b.v.tobytes()
    record = task_to_record(parse_task(WIPE.format(blend=0, anchor="")), ("x", "y"), meta={})
    assert [json.loads(s) for s in record.data["options"]] == [
        {},
        {"cycles": 3.0, "amplitude": 0.8},
        {},
    ]


def test_a_task_without_kind_options_keeps_its_record_layout():
    task = parse_task('[[step]]\nprimitive = "a"\ngoal = [1.0, 2.0]\n')
    data = task_to_record(task, ("x", "y"), meta={}).data
    assert data["version"] == 1 and "options" not in data and "point_names" not in data


# -- through the command line -------------------------------------------------------


@pytest.fixture
def lib_path(lib, tmp_path):
    dst = tmp_path / "lib.h5"
    shutil.copy(lib.path, dst)
    return dst


def test_a_joint_space_step_after_a_pose_step_is_refused(lib_path, tmp_path):
    task = tmp_path / "mixed.toml"
    task.write_text('[[step]]\nprimitive = "noisy_reach"\n[[step]]\nprimitive = "ee_pose"\n')
    r = run("compose", "--library", lib_path, task)
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr == (
        f"Error: {task}: step 2: primitive 'ee_pose' has dimensions x, y, z, qw, qx, qy, qz, "
        "but step 1 ('noisy_reach') has x, y, z: consecutive steps must share dimension "
        "names\n"
    )


def test_an_option_of_another_kind_is_refused_on_the_command_line(lib_path, tmp_path):
    task = tmp_path / "t.toml"
    task.write_text('[[step]]\nprimitive = "o_1"\namplitude = 2\n')
    r = run("compose", "--library", lib_path, task, "--save", "t")
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {task}: step 1: amplitude does not apply to primitive 'o_1' (discrete; its "
        "kind options: none)\n"
    )
    assert "t" not in Library(lib_path).names(namespace="tasks")


def test_a_stored_pose_task_composes_to_the_same_bytes(lib_path, tmp_path):
    task = tmp_path / "pick.toml"
    task.write_text(PICK.format(blend=0.3))
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    r = run("compose", "--library", lib_path, task, "-o", a, "--save", "pick")
    assert r.exit_code == 0, r.stderr
    r = run("compose", "--library", lib_path, "pick", "-o", b)
    assert r.exit_code == 0, r.stderr
    assert a.read_bytes() == b.read_bytes()
    r = run("inspect", "--library", lib_path, "pick", "--json")
    info = json.loads(r.stdout)
    assert info["names"] == list(POSE)
    assert info["steps"][1]["goal"] == {
        "mode": "absolute",
        "values": {"x": 0.3, "y": 0.1, "z": 0.4},
    }
    assert info["steps"][1]["options"] == {"goal_quat": [0.0, 0.0, 0.0, 1.0]}
    assert math.isclose(info["duration"], 3.6 + 0.2 + 0.8 * 3.6 - 0.3, abs_tol=0.01)


def test_the_summary_of_a_task_that_ends_with_a_wipe(lib):
    _, c = composed(lib, replace_last_step(WIPE.format(blend=0, anchor="")))
    s = json.loads(json.dumps(c.summary("wipe")))
    assert s["goal"] is None and s["final_error"] is None
    assert s["steps"][-1]["period"] == pytest.approx(1.25, abs=1e-6)


def replace_last_step(text):
    """The task without its retreat: it ends with the wipe."""
    return text[: text.rindex("[[step]]")]


def test_compose_is_exact_on_its_own_grid(lib):
    """A single discrete step is its primitive's rollout from rest on the task's grid."""
    task, c = composed(lib, '[[step]]\nprimitive = "s_1"\ngoal = [0.6, 0.05]\n')
    prim = load_primitives(lib, task)["s_1"]
    rest = State(prim.x0, np.zeros(2))
    grid = c.trajectory.t
    r = prim.rollout(RolloutRequest(state=rest, goal=np.array([0.6, 0.05]), grid=grid))
    assert r.traj.x.tobytes() == c.trajectory.x.tobytes()
    assert r.traj.a.tobytes() == c.trajectory.a.tobytes()
