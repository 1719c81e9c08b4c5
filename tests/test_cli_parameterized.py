"""``learn --parameterized``, ``rollout``/``generalize`` to new queries, from the command line."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from cli_helpers import SAMPLES, run

pd = pytest.importorskip("pandas")

SHELF = sorted((SAMPLES / "shelf").glob("reach_*.csv"))


@pytest.fixture(scope="module")
def shelf_lib(tmp_path_factory):
    """A library with the shelf reaches, each rewritten by pandas (an independent writer)."""
    d = tmp_path_factory.mktemp("shelf")
    files = []
    for p in SHELF:
        out = d / p.name
        pd.read_csv(p, comment="#").to_csv(out, index=False)
        files.append(out)
    lib = d / "lib.h5"
    r = run(
        "learn",
        "--library",
        lib,
        *files,
        "--name",
        "reach",
        "--parameterized",
        "--query",
        "z",
        "--kernels",
        "30",
        "--json",
    )
    assert r.exit_code == 0, r.stderr
    stored = json.loads(r.stdout)["stored"][0]
    assert stored["kind"] == "parameterized" and stored["demos"] == 8
    assert stored["query"] == ["z"] and stored["rmse"] < 0.003
    return lib, files


def test_rollout_to_a_new_shelf(shelf_lib):
    lib, _ = shelf_lib
    r = run("rollout", "reach", "--library", lib, "--goal", "z=0.45", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["kind"] == "parameterized" and out["goal"]["z"] == 0.45
    assert out["final_error"] < 1e-4
    assert out["query"] == {"z": 0.45} and out["outside_range"] is False
    assert out["nearest_demo_distance"] == pytest.approx(0.03)
    assert 0 < out["predicted_std"] < 0.5
    assert 1.84 < out["duration"] < 1.95  # between the reaches to 0.42 and 0.50
    assert r.stderr == ""


def test_a_query_past_the_shelves_warns(shelf_lib):
    lib, _ = shelf_lib
    r = run("rollout", "reach", "--library", lib, "--query", "z=0.95", "--json")
    assert r.exit_code == 0, r.stderr
    assert "Warning: the query lies outside the demonstrated range of z" in r.stderr
    assert json.loads(r.stdout)["outside_range"] is True


def test_goal_and_query_together_are_refused(shelf_lib):
    lib, _ = shelf_lib
    r = run("rollout", "reach", "--library", lib, "--query", "z=0.4", "--goal", "z=0.4")
    assert r.exit_code == 2
    assert r.stderr == "Error: give --goal or --query, not both\n"
    r = run("rollout", "reach", "--library", lib, "--query", "w=0.4")
    assert r.exit_code == 2 and "--query: unknown dimension 'w'" in r.stderr


def test_generalize_over_shelves(shelf_lib):
    lib, _ = shelf_lib
    r = run("generalize", "reach", "--library", lib, "--goal-grid", "z=0.2:0.7:6", "--summary", "-")
    assert r.exit_code == 0, r.stderr
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    assert len(rows) == 6
    assert {"nearest_demo_distance", "predicted_std", "outside_range"} <= set(rows[0])
    durations = [float(row["duration"]) for row in rows]
    assert np.all(np.diff(durations) > 0)  # each run its own predicted duration
    assert max(float(row["final_error"]) for row in rows) < 1e-4
    assert [float(row["outside_range"]) for row in rows] == [0.0] * 6
    assert r.stderr == ""
    r = run("generalize", "reach", "--library", lib, "--goal-grid", "z=0:1:101", "--summary", "-")
    assert r.exit_code == 0, r.stderr
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    flagged = sum(float(row["outside_range"]) for row in rows)
    assert flagged == 44  # z < 0.18 or z > 0.74 (the demonstrated goals)
    assert r.stderr == (  # once for the job, not per batch
        "Warning: 44 of 101 runs lie outside the range the primitive was demonstrated for: "
        "extrapolated (summary column outside_range)\n"
    )


def test_learn_refuses_bad_query_options(shelf_lib, tmp_path):
    _, files = shelf_lib

    def learn(*args):
        return run("learn", "--library", tmp_path / "x.h5", *files, "--name", "r", *args)

    r = learn("--query", "z")
    assert r.exit_code == 2
    assert "--query, --query-file and --query-regression go with --parameterized" in r.stderr
    r = learn("--parameterized", "--query", "w")
    assert r.exit_code == 2 and "--query: unknown dimension 'w'" in r.stderr
    bad = tmp_path / "params.csv"
    bad.write_text("shelf\n0.1\nhigh\n")
    r = learn("--parameterized", "--query-file", bad)
    assert r.exit_code == 1
    assert r.stderr == f"Error: {bad}: line 3: not a number in ['high']\n"
    r = learn("--parameterized", "--each")
    assert r.exit_code == 2
    assert not (tmp_path / "x.h5").exists()


def test_query_file_and_lwr(shelf_lib, tmp_path):
    _, files = shelf_lib
    params = tmp_path / "params.csv"
    pd.DataFrame({"shelf": [0.15, 0.23, 0.31, 0.39, 0.47, 0.55, 0.63, 0.71]}).to_csv(
        params, index=False
    )
    lib = tmp_path / "lib.h5"
    r = run(
        "learn",
        "--library",
        lib,
        *files,
        "--name",
        "r",
        "--parameterized",
        "--query-file",
        params,
        "--query-regression",
        "lwr",
        "--kernels",
        "30",
    )
    assert r.exit_code == 0, r.stderr
    r = run("rollout", "r", "--library", lib, "--query", "shelf=0.35", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert abs(out["goal"]["z"] - 0.38) < 0.002  # the goal is predicted: 3 cm above the shelf
    assert out["predicted_std"] is None  # locally weighted regression has no variance
