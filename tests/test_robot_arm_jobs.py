"""Link avoidance and inverse kinematics through the jobs: generalize, compose (issue 16)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from tests.cli_helpers import REPO, run  # noqa: E402
from tests.test_robot_links import GOAL, JOINTS  # noqa: E402

LIBRARY = REPO / "library" / "primitives.h5"
#: On the elbow's path of the reach to GOAL (tests/test_robot_links.py), 15 cm from the tool's.
ELBOW_SPHERE = "-0.155,-0.215,0.557,r=0.04"
#: Around the Panda's shoulder (joints 1 and 2 meet at 0.333 m): no motion of the arm
#: moves that point, so every run collides, within its joint limits.
SHOULDER_SPHERE = "0,0,0.333,r=0.05"


def _goals(tmp_path, *goals) -> str:
    path = tmp_path / "goals.csv"
    path.write_text(",".join(JOINTS) + "\n" + "".join(",".join(map(repr, g)) + "\n" for g in goals))
    return str(path)


def test_generalize_flags_a_colliding_run_and_exits_3(tmp_path):
    import pandas as pd
    import pyarrow.parquet as pq

    goals = _goals(tmp_path, GOAL.tolist(), (GOAL + 0.05).tolist())
    base = ("generalize", "arm_reach", "--robot", "panda", "--library", LIBRARY, "--goals", goals)
    csv, parquet = tmp_path / "runs.csv", tmp_path / "runs.parquet"
    r = run(
        *base,
        "--obstacle",
        ELBOW_SPHERE,
        "--obstacle",
        SHOULDER_SPHERE,
        "--summary",
        csv,
        "--keep-output",
    )
    assert r.exit_code == 3, r.stderr
    assert r.stderr == (
        "Error: 2 of 2 runs break a limit (first: run 0: link panda_link1 enters an obstacle)\n"
    )
    rows = pd.read_csv(csv)
    assert rows["collision"].tolist() == [1.0, 1.0]
    assert rows["within_limits"].tolist() == [True, True]  # the joints' limits hold
    np.testing.assert_allclose(rows["link_clearance"], -0.05, atol=1e-12)
    assert rows["link_clearance_link"].tolist() == ["panda_link1"] * 2
    assert rows["link_clearance_obstacle"].tolist() == [1.0, 1.0]
    # the same rows as Parquet, the link's name a string column
    r = run(*base, "--obstacle", ELBOW_SPHERE, "--obstacle", SHOULDER_SPHERE, "--summary", parquet,
            "--keep-output")  # fmt: skip
    assert r.exit_code == 3, r.stderr
    table = pq.read_table(parquet)
    assert str(table.schema.field("link_clearance_link").type) == "string"
    back = table.to_pandas()
    assert back.columns.tolist() == rows.columns.tolist()
    for column in rows.columns:
        assert back[column].tolist() == rows[column].tolist(), column


def test_generalize_rows_are_the_rollouts_summaries(tmp_path):
    """One pipeline: each run's row carries what ``rollout --json`` of that run says."""
    import pandas as pd

    goals = [GOAL, GOAL + np.array([0.05, 0, 0, 0, 0, 0, 0])]
    csv = tmp_path / "runs.csv"
    r = run("generalize", "arm_reach", "--robot", "panda", "--library", LIBRARY,
            "--goals", _goals(tmp_path, *(g.tolist() for g in goals)),
            "--obstacle", ELBOW_SPHERE, "--margin", "0.06", "--summary", csv)  # fmt: skip
    assert r.exit_code == 0, r.stderr
    rows = pd.read_csv(csv)
    for i, goal in enumerate(goals):
        one = run("rollout", "arm_reach", "--robot", "panda", "--library", LIBRARY, "--json",
                  "--goal", ",".join(map(repr, goal.tolist())),
                  "--obstacle", ELBOW_SPHERE, "--margin", "0.06")  # fmt: skip
        assert one.exit_code == 0, one.stderr
        out = json.loads(one.stdout)
        row = rows.iloc[i]
        assert row["link_clearance"] == pytest.approx(out["link_clearance"]["min"], abs=1e-12)
        assert row["link_clearance_link"] == out["link_clearance"]["link"]
        assert row["ee_deviation"] == pytest.approx(out["ee_deviation"], abs=1e-12)
        assert bool(row["within_limits"]) is out["within_limits"] is True
        assert row["collision"] == 0.0 and out["collision"] is False
        assert out["link_clearance"]["min"] > 0.03 and out["ee_deviation"] < 1e-3
        for j in JOINTS:
            assert row[f"peak_vel_{j}"] == pytest.approx(out["peak_vel"][j], rel=1e-9)
