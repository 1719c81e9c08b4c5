"""Task files (TOML) and task records: the schema, its exact errors, the round trip."""

import math

import numpy as np
import pytest

from dmpctl.errors import DataError
from dmpctl.tasks.model import GoalSpec, Step, Task, task_from_record, task_to_record
from dmpctl.tasks.taskfile import parse_task, read_task_file

NAMES = ("x", "y", "z")

FULL = """\
[task]
name = "demo"
blend = 0.1
dt = 0.005
start = {x = 0.5}

[[step]]
primitive = "reach"
goal = [1.0, 2.0, 3.0]
duration = 1.5
wait = 0.25

[[step]]
primitive = "reach"
goal = {y = -1}
tau = 2

[[step]]
primitive = "place.1"
relative = {z = 0.1}
hold = 0.4
obstacles = [[0.1, 0.2, 0.3, 0.05], [1, 1, 1, 0.1]]
"""


def test_full_task_file_parses():
    task = parse_task(FULL, "t.toml")
    assert task.name == "demo" and task.blend == 0.1 and task.dt == 0.005
    assert task.source == "t.toml"
    assert task.start == GoalSpec("absolute", named=(("x", 0.5),))
    a, b, c = task.steps
    assert a == Step("reach", GoalSpec("absolute", (1.0, 2.0, 3.0)), duration=1.5, wait=0.25)
    assert b.goal == GoalSpec("absolute", named=(("y", -1.0),)) and b.tau == 2.0
    assert b.duration is None and b.hold == 0.0
    assert c.goal.mode == "relative" and c.hold == 0.4
    assert c.obstacles == ((0.1, 0.2, 0.3, 0.05), (1.0, 1.0, 1.0, 0.1))
    assert task.primitives == ("reach", "reach", "place.1")


def test_defaults_and_learned_goal():
    task = parse_task('[[step]]\nprimitive = "a"\n')
    assert task.blend == 0.0 and task.dt is None and task.start is None and task.name is None
    s = task.steps[0]
    assert s.goal == GoalSpec("learned") and s.duration is None and s.tau is None
    assert s.hold == 0.0 and s.wait == 0.0 and s.obstacles == ()


def test_malformed_toml_names_file_line_and_column(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[task]\nblend = 0.1\n\n[[step]]\nprimitive "reach"\n')
    with pytest.raises(DataError) as info:
        read_task_file(str(p))
    msg = str(info.value)
    assert msg == (
        f"{p}: invalid TOML: Expected '=' after a key in a key/value pair (at line 5, column 11)"
    )
    assert "\n" not in msg


def test_empty_task():
    for text in ("", "[task]\nname = 'x'\n", "step = []\n"):
        with pytest.raises(DataError) as info:
            parse_task(text, "e.toml")
        assert (
            str(info.value) == "e.toml: the task has no steps (add a [[step]] table for each step)"
        )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[step]\nprimitive = 'a'\n",
            "f.toml: 'step' must be an array of tables: write [[step]] for each step",
        ),
        (
            "[[steps]]\nprimitive = 'a'\n",
            "f.toml: unknown table or key 'steps' (did you mean 'step'?)",
        ),
        (
            "[[step]]\nprimitive = 'a'\ngaol = [1]\n",
            "f.toml: step 1: unknown key 'gaol' (did you mean 'goal'?)",
        ),
        (
            "[task]\nblnd = 1\n[[step]]\nprimitive = 'a'\n",
            "f.toml: [task]: unknown key 'blnd' (did you mean 'blend'?)",
        ),
        (
            "[[step]]\nprimitive = 'a'\n[[step]]\nduration = 1\n",
            "f.toml: step 2: 'primitive' is missing (the name of a primitive in the library)",
        ),
        (
            "[[step]]\nprimitive = 'a/b'\n",
            "f.toml: step 1: invalid name 'a/b': names are 1-128 characters of letters, "
            "digits, '_', '-' and '.', not starting with '.'",
        ),
        (
            "[[step]]\nprimitive = 'a'\ngoal = [1]\nrelative = [1]\n",
            "f.toml: step 1: give 'goal' (absolute) or 'relative' (offsets), not both",
        ),
        (
            "[[step]]\nprimitive = 'a'\nduration = 1\ntau = 2\n",
            "f.toml: step 1: give 'duration' (seconds) or 'tau' (a factor), not both",
        ),
        (
            "[[step]]\nprimitive = 'a'\nduration = 0\n",
            "f.toml: step 1: duration must be positive, got 0",
        ),
        (
            "[[step]]\nprimitive = 'a'\nhold = -1\n",
            "f.toml: step 1: hold must be zero or positive, got -1",
        ),
        (
            "[[step]]\nprimitive = 'a'\ntau = 'slow'\n",
            "f.toml: step 1: tau must be a number, got 'slow'",
        ),
        (
            "[[step]]\nprimitive = 'a'\ngoal = [1, nan]\n",
            "f.toml: step 1: goal[1] must be a finite number, got nan",
        ),
        (
            "[[step]]\nprimitive = 'a'\ngoal = 3\n",
            "f.toml: step 1: goal must be a list of numbers (every dimension in order) or a "
            "table of dimension = number, got 3",
        ),
        (
            "[[step]]\nprimitive = 'a'\nobstacles = [[1]]\n",
            "f.toml: step 1: obstacles[0] must be [x, y, z, r] (the center, then the radius), "
            "got a list",
        ),
        (
            "[[step]]\nprimitive = 'a'\nobstacles = [[1, 2, 3, -1]]\n",
            "f.toml: step 1: obstacles[0]: the radius must be zero or positive, got -1.0",
        ),
        (
            "[[step]]\nprimitive = 'a'\navoidance = 'push'\n",
            "f.toml: step 1: avoidance must be 'park' or 'steering', got 'push'",
        ),
        (
            "[task]\nblend = true\n[[step]]\nprimitive = 'a'\n",
            "f.toml: [task] blend must be a number, got true",
        ),
    ],
)
def test_schema_errors_are_exact(text, message):
    with pytest.raises(DataError) as info:
        parse_task(text, "f.toml")
    assert str(info.value) == message


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(DataError, match=r"nope\.toml: no such file$"):
        read_task_file(str(tmp_path / "nope.toml"))
    with pytest.raises(DataError, match="is a folder, not a task file"):
        read_task_file(str(tmp_path))


def test_goal_vectors_against_dimensions():
    assert np.isnan(GoalSpec("learned").vector(NAMES)).all()
    v = GoalSpec("absolute", named=(("y", 2.0),)).vector(NAMES)
    assert math.isnan(v[0]) and v[1] == 2.0 and math.isnan(v[2])
    with pytest.raises(DataError) as info:
        GoalSpec("absolute", (1.0, 2.0)).vector(NAMES, "step 1: goal")
    assert str(info.value) == "step 1: goal has 2 values, but the dimensions are 3 (x, y, z)"
    with pytest.raises(DataError) as info:
        GoalSpec("relative", named=(("w", 1.0),)).vector(NAMES, "step 2: relative")
    assert str(info.value) == "step 2: relative: unknown dimension 'w' (dimensions: x, y, z)"


def test_record_round_trip_is_exact():
    task = parse_task(FULL, "t.toml").resolved(NAMES)
    record = task_to_record(task, NAMES, meta={"created": "2026-01-01T00:00:00Z"})
    assert record.kind == "task"
    assert record.data["primitives"] == ("reach", "reach", "place.1")
    assert record.data["goal"].shape == (3, 3) and record.data["obstacles"].shape == (2, 4)
    back, names = task_from_record(record, "stored")
    assert names == NAMES
    assert repr(back.steps) == repr(task.steps)  # repr: NaN == NaN
    assert back.blend == task.blend and back.dt == task.dt
    assert back.start.values[0] == 0.5 and all(math.isnan(v) for v in back.start.values[1:])
    assert back.source == "task 'stored'" and back.name == "stored"
    # through the library too (floats and NaN bit for bit)
    again, _ = task_from_record(task_to_record(back, names, meta={}), "stored")
    assert repr(again.steps) == repr(back.steps)


def test_record_round_trip_through_the_library(tmp_path):
    from dmpctl.storage import Library

    task = Task(steps=(Step("a"), Step("b", GoalSpec("relative", (0.0, 1.0, float("nan"))))))
    lib = Library(tmp_path / "lib.h5")
    lib.put("t", task_to_record(task, NAMES, meta={}))
    back, names = task_from_record(lib.get("t", namespace="tasks"), "t")
    assert back.steps[0] == Step("a")
    assert back.steps[1].goal.values[:2] == (0.0, 1.0) and math.isnan(back.steps[1].goal.values[2])


def test_malformed_record_is_refused():
    from dmpctl.storage import Record

    rec = Record("task", {"primitives": ("a",), "goal_x": 0.5}, {})
    with pytest.raises(DataError, match=r"^task 't': malformed task record \(record version"):
        task_from_record(rec, "t")
