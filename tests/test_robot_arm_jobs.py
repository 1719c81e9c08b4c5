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


# -- compose -----------------------------------------------------------------------------

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _joint_task(tmp_path) -> str:
    """arm_reach to GOAL (its elbow through ELBOW_SPHERE), held, and back to READY."""

    def goal(q):
        return (
            "{ " + ", ".join(f"{j} = {v!r}" for j, v in zip(JOINTS, q.tolist(), strict=True)) + " }"
        )

    path = tmp_path / "reach_and_back.toml"
    path.write_text(
        '[task]\nname = "reach_and_back"\n\n'
        f'[[step]]\nprimitive = "arm_reach"\ngoal = {goal(GOAL)}\nhold = 0.5\n\n'
        f'[[step]]\nprimitive = "arm_reach"\ngoal = {goal(READY)}\n'
    )
    return str(path)


def _clearance(q: np.ndarray, spheres) -> float:
    """The links' clearance of joints ``q (n, 7)`` to ``spheres`` ((x, y, z, r), ...)."""
    from dmpctl.core.coupling.obstacles import Obstacles
    from dmpctl.robot.arm import arm_for
    from dmpctl.robot.avoid import ArmAvoidance
    from dmpctl.robot.model import load_robot

    s = np.array(spheres, dtype=float)
    avoid = ArmAvoidance(arm_for(load_robot("panda"), JOINTS), Obstacles(s[:, :3], s[:, 3]))
    return float(avoid.link_clearance(q[None])[0][0])


def _tool(q: np.ndarray) -> np.ndarray:
    """The tool's positions (n, 3) of Panda joints ``q (n, 7)`` by Pinocchio's kinematics."""
    from dmpctl.robot.kinematics import base_from_frame_pinocchio
    from dmpctl.robot.model import load_robot

    return base_from_frame_pinocchio(load_robot("panda"), JOINTS, "panda_hand_tcp", q)[:, :3, 3]


def test_compose_steers_the_links_of_every_joint_space_step(tmp_path):
    import pandas as pd

    task = _joint_task(tmp_path)
    base = ("compose", task, "--robot", "panda", "--library", LIBRARY, "--json")
    bare_csv, csv, mcap = tmp_path / "bare.csv", tmp_path / "joints.csv", tmp_path / "traj.mcap"
    r = run(*base, "-o", bare_csv)
    assert r.exit_code == 0, r.stderr
    bare = pd.read_csv(bare_csv)[JOINTS].to_numpy()
    sphere = (-0.155, -0.215, 0.557, 0.04)
    assert _clearance(bare, [sphere]) < -0.01  # without avoidance the elbow goes through
    avoided = ("--obstacle", ELBOW_SPHERE, "--margin", "0.06")
    r = run(*base, *avoided, "-o", csv)
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["within_limits"] is True and out["collision"] is False
    assert out["link_clearance"]["min"] > 0.03
    assert out["link_clearance"]["link"] in ("panda_link3", "panda_link4")
    q = pd.read_csv(csv)[JOINTS].to_numpy()
    assert _clearance(q, [sphere]) == pytest.approx(out["link_clearance"]["min"], abs=1e-12)
    # the tool's path unchanged within 1 mm, by Pinocchio's kinematics
    deviation = np.linalg.norm(_tool(q) - _tool(bare), axis=1).max()
    assert deviation < 1e-3 and deviation == pytest.approx(out["ee_deviation"], abs=1e-9)
    assert np.abs(q - bare).max() > 0.05  # the links did move
    np.testing.assert_allclose(q[-1], READY, atol=2e-2)  # back where it started
    # the same joints as one JointTrajectory (read back with mcap-ros2-support)
    r = run(*base, *avoided, "-o", mcap, "--message", "joint-trajectory", "--max-points", 100000)
    assert r.exit_code == 0, r.stderr
    from tests.test_ros_outputs import _messages

    _, _, msgs = _messages(mcap)
    points = msgs[0][2].points
    assert list(msgs[0][2].joint_names) == JOINTS and len(points) == q.shape[0]
    np.testing.assert_array_equal([list(p.positions) for p in points], q)


def _pose_task(tmp_path, name="pose.toml") -> tuple[str, np.ndarray]:
    """ee_pose from the tool's pose at READY to the one at READY + a 0.5 rad offset, and back.
    Returns the task file and that goal configuration."""
    from dmpctl.robot.arm import arm_for
    from dmpctl.robot.model import load_robot

    arm = arm_for(load_robot("panda"), JOINTS)
    goal_q = READY + np.array([0.5, 0.4, 0.1, 0.5, 0.2, -0.3, 0.2])
    (p0, o0), (pg, og) = arm.poses(READY), arm.poses(goal_q)

    def point(p, o=None):
        keys = ["x", "y", "z"] + ([] if o is None else ["qw", "qx", "qy", "qz"])
        values = list(p) + ([] if o is None else list(o))
        return (
            "{ "
            + ", ".join(f"{k} = {float(v)!r}" for k, v in zip(keys, values, strict=True))
            + " }"
        )

    def quat(o):
        return "[" + ", ".join(repr(float(v)) for v in o) + "]"

    path = tmp_path / name
    path.write_text(
        f'[task]\nname = "pose_there_and_back"\nstart = {point(p0, o0)}\n\n'
        f'[[step]]\nprimitive = "ee_pose"\nduration = 4.0\ngoal = {point(pg)}\n'
        f"goal_quat = {quat(og)}\nhold = 0.5\n\n"
        f'[[step]]\nprimitive = "ee_pose"\nduration = 4.0\ngoal = {point(p0)}\n'
        f"goal_quat = {quat(o0)}\n"
    )
    return str(path), goal_q


def test_compose_executes_cartesian_steps_by_the_joints(tmp_path):
    import pandas as pd

    task, goal_q = _pose_task(tmp_path)
    tool_csv, csv = tmp_path / "tool.csv", tmp_path / "joints.csv"
    r = run("compose", task, "--library", LIBRARY, "-o", tool_csv)
    assert r.exit_code == 0, r.stderr
    tool = pd.read_csv(tool_csv)
    start = ",".join(map(repr, READY.tolist()))
    base = ("compose", task, "--robot", "panda", "--library", LIBRARY, "--start-joints", start)
    r = run(*base, "--json", "-o", csv)
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["task"] == "pose_there_and_back" and out["within_limits"] is True
    assert out["ik_error"]["ik_max_position_error"] < 1e-4
    assert out["ik_error"]["ik_max_rotation_error"] < 1e-3
    assert out["tool"]["steps"][1]["primitive"] == "ee_pose"  # the tool's task summary
    joints = pd.read_csv(csv)
    assert joints.columns[0] == "t" and set(JOINTS) <= set(joints.columns)
    np.testing.assert_array_equal(joints["t"], tool["t"])
    q = joints[JOINTS].to_numpy()
    np.testing.assert_allclose(q[0], READY, atol=1e-6)  # from --start-joints
    error = np.linalg.norm(_tool(q) - tool[["x", "y", "z"]].to_numpy(), axis=1)
    assert error.max() < 1e-4  # Pinocchio's kinematics of the joints: the composed tool
    assert error.max() == pytest.approx(out["ik_error"]["ik_max_position_error"], abs=1e-9)
    i = int(np.argmin(np.abs(joints["t"] - 4.0)))  # the first step's end: at its goal pose
    np.testing.assert_allclose(_tool(q[[i]])[0], _tool(goal_q[None])[0], atol=1e-3)
    assert np.abs(np.diff(q, axis=0)).max() < 0.05  # one continuous path over both steps
    # the links kept out of a sphere around the shoulder: impossible, exit 3, no output
    bad = run(*base, "--obstacle", SHOULDER_SPHERE, "-o", tmp_path / "bad.csv")
    assert bad.exit_code == 3
    last = bad.stderr.splitlines()[-1]
    assert (
        last == "Error: pose_there_and_back: link panda_link1 enters obstacle 0 (clearance -0.05 m)"
    )
    assert not (tmp_path / "bad.csv").exists()


def test_compose_obstacles_need_a_robot(tmp_path):
    task, _ = _pose_task(tmp_path)
    r = run("compose", task, "--library", LIBRARY, "--obstacle", "0,0,0.5,r=0.1")
    assert r.exit_code == 2
    assert r.stderr == (
        "Error: --obstacle is for a robot's links: give --robot (a step's own obstacles go "
        "in the task file)\n"
    )
