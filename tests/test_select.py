"""``dmpctl select`` and task steps that pick a primitive by tag (issue 21)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_helpers import SAMPLES, run

from dmpctl.errors import DataError
from dmpctl.jobs.select import distance_score, rank
from dmpctl.storage import Library
from dmpctl.tasks.model import GoalSpec

SHELF = sorted((SAMPLES / "shelf").glob("reach_*.csv"))


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    """Two single reaches (to the lowest and the highest shelf), the parameterized one of
    all eight, and a 2-D stroke; the reaches tagged ``reach``."""
    path = tmp_path_factory.mktemp("select") / "lib.h5"
    for name, files, extra in [
        ("low", SHELF[:1], []),
        ("high", SHELF[-1:], []),
        ("shelf", SHELF, ["--parameterized", "--query", "z"]),
    ]:
        r = run(
            "learn",
            "--library",
            path,
            *files,
            "--name",
            name,
            "--tag",
            "reach",
            "--kernels",
            "30",
            *extra,
        )
        assert r.exit_code == 0, r.stderr
    r = run("learn", "--library", path, SAMPLES / "strokes" / "s_1.csv", "--name", "s")
    assert r.exit_code == 0, r.stderr
    return path


def test_distance_score_is_distance_over_extent(lib):
    from dmpctl.catalog import load_primitive

    low = load_primitive(Library(lib), "low")
    g = np.array(low.goal) + [0.0, 0.0, 0.1]
    got = distance_score(low, None, g)
    extent = np.abs(low.goal - low.x0).max()
    assert got["goal_distance"] == pytest.approx(0.1)
    assert got["score"] == pytest.approx(0.1 / extent)
    assert distance_score(low, low.x0, low.goal)["score"] == 0.0


def test_between_the_shelves_the_parameterized_primitive_ranks_first(lib):
    ranked = rank(Library(lib), GoalSpec("absolute", named=(("z", 0.45),)), tag="reach")
    assert ranked[0].name == "shelf" and {c.name for c in ranked[1:]} == {"low", "high"}
    assert ranked[0].info["predicted_std"] == ranked[0].score
    assert ranked[0].info["outside_range"] is False


def test_at_a_demonstrated_goal_its_own_primitive_ranks_first(lib):
    from dmpctl.catalog import load_primitive

    low = load_primitive(Library(lib), "low")
    ranked = rank(Library(lib), GoalSpec("absolute", tuple(low.goal)), tag="reach")
    assert ranked[0].name == "low" and ranked[0].score == 0.0
    assert ranked[1].name == "shelf"


def test_primitives_of_other_dimensions_are_left_out(lib):
    ranked = rank(Library(lib), GoalSpec("absolute", (0.01, 0.02)))
    assert [c.name for c in ranked] == ["s"]


def test_select_command_json_and_table(lib):
    r = run("select", "--library", lib, "--goal", "z=0.45", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert [c["name"] for c in out["ranked"]][0] == "shelf"
    assert out["ranked"][0]["goal"]["z"] == 0.45
    scores = [c["score"] for c in out["ranked"]]
    assert scores == sorted(scores)
    r = run("select", "--library", lib, "--goal", "z=0.45", "--limit", "1")
    assert r.exit_code == 0
    lines = r.stdout.splitlines()
    assert lines[0].split() == ["rank", "name", "kind", "score", "why", "tags"]
    assert len(lines) == 2 and lines[1].split()[:3] == ["1", "shelf", "parameterized"]
    r = run("select", "--library", lib, "--goal", "q=1", "--tag", "reach")
    assert r.exit_code == 2
    assert r.stderr == f"Error: no primitive tagged 'reach' in {lib} takes this goal's dimensions\n"


def test_a_task_step_picks_by_tag_when_composed(lib, tmp_path):
    task = tmp_path / "shelves.toml"
    task.write_text(
        '[[step]]\nprimitive = { tag = "reach", pick = "nearest" }\ngoal = { z = 0.45 }\n'
        'hold = 0.2\n\n[[step]]\nprimitive = { tag = "reach" }\ngoal = { z = 0.74 }\n'
    )
    r = run("compose", "--library", lib, task, "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    # between the shelves: the parameterized reach; at the top shelf's goal: its own reach
    assert [s["primitive"] for s in out["steps"]] == ["shelf", "high"]
    assert out["final_error"] < 1e-3
    saved = tmp_path / "saved.h5"
    import shutil

    shutil.copy(lib, saved)
    r = run("compose", "--library", saved, task, "--save", "shelves")
    assert r.exit_code == 0, r.stderr
    r = run("inspect", "--library", saved, "shelves", "--json")
    assert json.loads(r.stdout)["primitives"] == ["shelf", "high"]  # the names picked


def test_a_pick_needs_an_absolute_goal_and_known_keys(tmp_path):
    from dmpctl.tasks.taskfile import read_task_file

    bad = tmp_path / "t.toml"
    bad.write_text('[[step]]\nprimitive = { tag = "reach" }\n')
    with pytest.raises(DataError, match=r"step 1: a primitive picked by tag needs the step's goal"):
        read_task_file(str(bad))
    bad.write_text('[[step]]\nprimitive = { tag = "reach", pick = "best" }\ngoal = [1]\n')
    with pytest.raises(DataError, match=r"step 1: primitive: pick must be 'nearest', got 'best'"):
        read_task_file(str(bad))
    bad.write_text('[[step]]\nprimitive = { tags = "reach" }\ngoal = [1]\n')
    with pytest.raises(DataError, match=r"primitive: unknown key 'tags' \(did you mean 'tag'\?\)"):
        read_task_file(str(bad))


def test_a_pick_without_candidates_names_the_step(lib, tmp_path):
    task = tmp_path / "t.toml"
    task.write_text('[[step]]\nprimitive = { tag = "nothing" }\ngoal = { z = 0.4 }\n')
    r = run("compose", "--library", lib, task, "--json")
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {task}: step 1: no primitive tagged 'nothing' in {lib} takes this goal's "
        "dimensions\n"
    )
