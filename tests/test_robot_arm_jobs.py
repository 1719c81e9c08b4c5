"""Link avoidance and inverse kinematics through the jobs: generalize, compose (issue 16)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from tests.cli_helpers import REPO, run  # noqa: E402
from tests.test_robot_links import GOAL, JOINTS  # noqa: E402

LIBRARY = REPO / "library" / "primitives.h5"
#: On the elbow's path of the reach to GOAL (tests/test_robot_links.py), 15 cm from the tool's.
ELBOW_SPHERE = "-0.155,-0.215,0.557,r=0.04"
#: On the elbow's path (panda_link3) of the IK of the Cartesian reach from READY (which
#: keeps its elbow 16 cm from ELBOW_SPHERE), 33 cm from the tool's; the IK's start is
#: 5 cm from it (bench/arm_scene.py's IK_SPHERE).
IK_SPHERE = "-0.267,-0.053,0.499,r=0.04"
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
    csv, one = tmp_path / "runs.csv", tmp_path / "one.csv"
    args = ("generalize", "arm_reach", "--robot", "panda", "--library", LIBRARY,
            "--goals", _goals(tmp_path, *(g.tolist() for g in goals)),
            "--obstacle", ELBOW_SPHERE, "--margin", "0.06")  # fmt: skip
    r = run(*args, "--summary", csv)
    assert r.exit_code == 0, r.stderr
    r = run(*args, "--summary", one, "--chunk", "1")  # batched or run by run: the same bytes
    assert r.exit_code == 0, r.stderr
    assert one.read_bytes() == csv.read_bytes()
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
    rrd = tmp_path / "task.rrd"
    r = run(*base, *avoided, "-o", csv, "--rrd", rrd)
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["within_limits"] is True and out["collision"] is False
    assert out["link_clearance"]["min"] > 0.03
    assert out["link_clearance"]["link"] in ("panda_link3", "panda_link4")
    steps = [step["link_clearance"]["min"] for step in out["steps"]]
    assert len(steps) == 2 and min(steps) == out["link_clearance"]["min"]
    q = pd.read_csv(csv)[JOINTS].to_numpy()
    t = pd.read_csv(csv)["t"].to_numpy()
    for step, clearance in zip(out["steps"], steps, strict=True):  # each while it runs
        sel = (t >= step["t_start"] - 1e-9) & (t <= step["t_end"] + 1e-9)
        assert _clearance(q[sel], [sphere]) == pytest.approx(clearance, abs=1e-12)
    assert _clearance(q, [sphere]) == pytest.approx(out["link_clearance"]["min"], abs=1e-12)
    # the tool's path unchanged within 1 mm, by Pinocchio's kinematics
    deviation = np.linalg.norm(_tool(q) - _tool(bare), axis=1).max()
    assert deviation < 1e-3 and deviation == pytest.approx(out["ee_deviation"], abs=1e-9)
    assert np.abs(q - bare).max() > 0.05  # the links did move
    np.testing.assert_allclose(q[-1], READY, atol=2e-2)  # back where it started
    # the arm in the recording, clear of the sphere drawn there
    at, radius = _recorded_obstacle(rrd)
    np.testing.assert_allclose([*at, radius], sphere, atol=1e-7)
    frames = _recorded_frames(rrd)
    assert frames["panda_link4"].shape[0] == q.shape[0]
    assert _segment_clearance(frames, sphere[:3], sphere[3]).min() > 0.02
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
    tool_csv, csv, mcap = tmp_path / "tool.csv", tmp_path / "joints.csv", tmp_path / "q.mcap"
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
    # a pose task's joints as one JointTrajectory (refused without a robot)
    r = run(*base, "-o", mcap, "--message", "joint-trajectory", "--max-points", 100000)
    assert r.exit_code == 0, r.stderr
    from tests.test_ros_outputs import _messages

    points = _messages(mcap)[2][0][2].points
    np.testing.assert_array_equal([list(p.positions) for p in points], q)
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


# -- generalize of a Cartesian primitive with a robot -----------------------------------


def _pose_sweep(tmp_path, arm) -> tuple[tuple, np.ndarray]:
    """generalize ee_pose from the tool's pose at READY to three goals about the tool's pose
    at READY + a 0.5 rad offset (no singularity on the way); the arguments, the goals."""
    goal_q = READY + np.array([0.5, 0.4, 0.1, 0.5, 0.2, -0.3, 0.2])
    (p0, o0), (pg, og) = arm.poses(READY), arm.poses(goal_q)
    goals = pg + np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.0, 0.03, -0.02]])
    starts, goals_csv = tmp_path / "starts.csv", tmp_path / "goals.csv"
    starts.write_text("x,y,z\n" + ",".join(map(repr, p0.tolist())) + "\n")
    goals_csv.write_text("x,y,z\n" + "".join(",".join(map(repr, g)) + "\n" for g in goals.tolist()))

    def values(v):
        return ",".join(map(repr, np.asarray(v).tolist()))

    args = ("generalize", "ee_pose", "--library", LIBRARY, "--starts", starts, "--goals",
            goals_csv, "--start-quat", values(o0), "--goal-quat", values(og),
            "--durations", "4")  # fmt: skip
    return args, goals


@pytest.fixture(scope="module")
def panda():
    from dmpctl.robot.arm import arm_for
    from dmpctl.robot.model import load_robot

    return arm_for(load_robot("panda"), JOINTS)


def test_generalize_executes_cartesian_runs_by_the_joints(tmp_path, panda):
    import pandas as pd

    args, goals = _pose_sweep(tmp_path, panda)
    tool_csv = tmp_path / "tool.csv"
    r = run(*args, "-o", tool_csv)
    assert r.exit_code == 0, r.stderr
    tool = pd.read_csv(tool_csv)
    robot = ("--robot", "panda", "--start-joints", ",".join(map(repr, READY.tolist())))
    summary, joints_csv = tmp_path / "summary.csv", tmp_path / "joints.csv"
    r = run(*args, *robot, "--summary", summary, "-o", joints_csv)
    assert r.exit_code == 0, r.stderr
    rows, joints = pd.read_csv(summary), pd.read_csv(joints_csv)
    assert rows["joints_within_limits"].tolist() == [1.0] * 3 and rows["within_limits"].all()
    assert list(joints.columns[:3]) == ["run", "t", "panda_joint1"]
    for i in range(3):
        q = joints[joints["run"] == i][JOINTS].to_numpy()
        np.testing.assert_allclose(q[0], READY, atol=1e-6)
        p = tool[tool["run"] == i][["x", "y", "z"]].to_numpy()
        error = np.linalg.norm(_tool(q) - p, axis=1)  # Pinocchio's kinematics of the joints
        assert error.max() < 1e-4
        assert rows["ik_max_position_error"][i] == pytest.approx(error.max(), abs=1e-9)
        assert rows["ik_max_rotation_error"][i] < 1e-3
        np.testing.assert_allclose(_tool(q[[-1]])[0], goals[i], atol=1e-4)
    worst = int(rows["ik_max_position_error"].idxmax())
    value = rows["ik_max_position_error"][worst]
    assert f"Note: largest ik_max_position_error: {value:.3g} (run {worst})\n" in r.stderr
    # batched or run by run: the same bytes
    one = tmp_path / "one.csv"
    r = run(*args, *robot, "--summary", one, "--chunk", "1")
    assert r.exit_code == 0, r.stderr
    assert one.read_bytes() == summary.read_bytes()


def test_generalize_of_cartesian_runs_judges_the_joints(tmp_path, panda):
    import pandas as pd

    args, _ = _pose_sweep(tmp_path, panda)
    robot = ("--robot", "panda", "--start-joints", ",".join(map(repr, READY.tolist())))
    limits = tmp_path / "joint_limits.yaml"
    limits.write_text("joint_limits:\n  panda_joint1:\n    max_acceleration: 0.01\n")
    summary = tmp_path / "summary.csv"
    r = run(*args, *robot, "--acc-limits", limits, "--summary", summary, "--keep-output")
    assert r.exit_code == 3
    assert r.stderr.splitlines()[-1].startswith(
        "Error: 3 of 3 runs break a limit (first: run 0: panda_joint1 acceleration limit 0.01: "
    )
    rows = pd.read_csv(summary)
    assert rows["joints_within_limits"].tolist() == [0.0] * 3
    assert not rows["within_limits"].any()
    # the links kept out of a sphere around the shoulder: impossible, flagged
    r = run(*args, *robot, "--obstacle", SHOULDER_SPHERE, "--summary", summary, "--keep-output")
    assert r.exit_code == 3
    assert r.stderr.splitlines()[-1] == (
        "Error: 3 of 3 runs break a limit (first: run 0: link panda_link1 enters an obstacle)"
    )
    rows = pd.read_csv(summary)
    assert rows["collision"].tolist() == [1.0] * 3
    assert rows["link_clearance_link"].tolist() == ["panda_link1"] * 3


# -- the "Done when" of issue 16, read back from the recordings ---------------------------

#: The Panda's chain, base to tool: the control points lie on the segments between
#: consecutive frames' origins (the shipped model has no collision geometry).
CHAIN = [f"panda_link{i}" for i in range(1, 9)] + ["panda_hand", "panda_hand_tcp"]


def _recorded_frames(rrd, base: str = "panda_link0") -> dict[str, np.ndarray]:
    """Every frame's pose in ``base`` (n_t, 4, 4) per time of the recording, composed
    from its Transform3D rows (a joint's per time, the fixed ones static) as Rerun's
    reader gives them."""
    from rerun.chunk import RrdReader

    def matrix(t, q) -> np.ndarray:
        x, y, z, w = q
        T = np.eye(4)
        T[:3, :3] = [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
        T[:3, 3] = t
        return T

    edges: dict[str, tuple[str, np.ndarray]] = {}
    reader = RrdReader(rrd)
    for chunk in reader.store(store=reader.recordings()[0]).stream():
        b = chunk.to_record_batch()
        if "Transform3D:quaternion" not in b.schema.names:
            continue
        timed = "time" in b.schema.names
        rows = sorted(b.to_pylist(), key=lambda row: row["time"]) if timed else b.to_pylist()
        by_child: dict[str, list] = {}
        for row in rows:
            by_child.setdefault(row["Transform3D:child_frame"][0], []).append(row)
        for child, mine in by_child.items():
            parent = mine[0]["Transform3D:parent_frame"][0]
            T = np.stack(
                [
                    matrix(row["Transform3D:translation"][0], row["Transform3D:quaternion"][0])
                    for row in mine
                ]
            )
            if timed or child not in edges:  # a joint's motion over its static placement
                edges[child] = (parent, T if timed else T[-1])

    def pose(frame: str) -> np.ndarray:
        if frame == base:
            return np.eye(4)
        parent, T = edges[frame]
        return pose(parent) @ T

    poses = {frame: pose(frame) for frame in CHAIN}
    return {frame: P if P.ndim == 3 else P[None] for frame, P in poses.items()}


def _segment_clearance(frames: dict[str, np.ndarray], center, radius) -> np.ndarray:
    """Per time (n_t,): the smallest distance of the chain's segments to a sphere's surface."""
    c = np.asarray(center, dtype=float)
    points = [frames[f][:, :3, 3] for f in CHAIN]
    out = np.full(max(p.shape[0] for p in points), np.inf)
    for a, b in zip(points[:-1], points[1:], strict=True):
        a, b = np.broadcast_arrays(a, b)
        ab = b - a
        s = np.clip(((c - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-18), 0, 1)
        out = np.minimum(out, np.linalg.norm(a + s[:, None] * ab - c, axis=1) - radius)
    return out


def _recorded_obstacle(rrd) -> tuple[list, float]:
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    for chunk in reader.store(store=reader.recordings()[0]).stream():
        if chunk.entity_path == "/obstacles":
            row = chunk.to_record_batch().to_pylist()[0]
            return row["Points3D:positions"][0], row["Points3D:radii"][0]
    raise AssertionError("no /obstacles in the recording")


def test_done_when_the_arm_clears_a_sphere_on_its_elbows_path(tmp_path):
    """Issue 16: on the shipped Panda a joint-space reach whose elbow passes through a
    sphere clears it with the tool's path unchanged (within 1 mm), and the same scene
    through a Cartesian primitive (learned from that reach's tool path) gives a joint
    trajectory that clears it too; both read back from their .rrd."""
    import pandas as pd

    lib = tmp_path / "scene.h5"
    lib.write_bytes(LIBRARY.read_bytes())
    goal = ",".join(map(repr, GOAL.tolist()))
    center, radius = (-0.155, -0.215, 0.557), 0.04
    scene = ("--obstacle", ELBOW_SPHERE, "--margin", "0.06")
    reach = ("rollout", "arm_reach", "--robot", "panda", "--goal", goal, "--library", lib)
    bare_csv, tool_csv = tmp_path / "bare.csv", tmp_path / "tool.csv"
    r = run(*reach, "-o", bare_csv, "--ee-csv", tool_csv, "--rrd", tmp_path / "bare.rrd")
    assert r.exit_code == 0, r.stderr
    bare = pd.read_csv(bare_csv)[JOINTS].to_numpy()
    assert _clearance(bare, [(*center, radius)]) < -0.01  # the elbow goes through
    assert _segment_clearance(_recorded_frames(tmp_path / "bare.rrd"), center, radius).min() < 0

    rrd, csv = tmp_path / "reach.rrd", tmp_path / "reach.csv"
    r = run(*reach, *scene, "--json", "--rrd", rrd, "-o", csv)
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["link_clearance"]["min"] > 0.03 and out["ee_deviation"] < 1e-3
    assert out["within_limits"] is True
    q = pd.read_csv(csv)[JOINTS].to_numpy()
    np.testing.assert_allclose(q[-1], GOAL, atol=2e-2)
    # the recording: the sphere where it is, the arm clear of it, the tool on its path
    at, r_at = _recorded_obstacle(rrd)
    np.testing.assert_allclose(at, center, atol=1e-7)
    assert r_at == pytest.approx(radius, abs=1e-7)
    frames = _recorded_frames(rrd)
    clear = _segment_clearance(frames, center, radius)
    assert clear.shape == (q.shape[0],) and clear.min() > 0.02
    assert clear.min() <= out["link_clearance"]["min"] + 1e-5  # segments, not points
    recorded_tool = frames["panda_hand_tcp"][:, :3, 3]
    assert np.linalg.norm(recorded_tool - _tool(bare), axis=1).max() < 1e-3

    # the same scene through a Cartesian primitive: the reach's tool path, learned, and
    # executed by the IK, whose elbow keeps clear of the sphere but crosses IK_SPHERE
    r = run("learn", tool_csv, "--name", "tool_reach", "--library", lib)
    assert r.exit_code == 0, r.stderr
    rollout_csv = tmp_path / "tool_rollout.csv"  # the Cartesian rollout the tool follows
    assert run("rollout", "tool_reach", "--library", lib, "-o", rollout_csv).exit_code == 0
    poses = pd.read_csv(rollout_csv)[["x", "y", "z", "qw", "qx", "qy", "qz"]].to_numpy()
    start = ",".join(map(repr, bare[0].tolist()))
    cartesian = ("rollout", "tool_reach", "--robot", "panda", "--start-joints", start,
                 "--library", lib, "--json")  # fmt: skip
    spheres = [(*center, radius), tuple(float(v) for v in IK_SPHERE.replace("r=", "").split(","))]
    r = run(*cartesian, "--rrd", tmp_path / "ik_bare.rrd", "-o", tmp_path / "ik_bare.csv")
    assert r.exit_code == 0, r.stderr
    q = pd.read_csv(tmp_path / "ik_bare.csv")[JOINTS].to_numpy()
    assert _clearance(q, spheres[:1]) > 0.1  # the IK's elbow far from the reach's sphere...
    assert _clearance(q, spheres[1:]) < -0.015  # ...but through IK_SPHERE
    frames = _recorded_frames(tmp_path / "ik_bare.rrd")
    assert _segment_clearance(frames, spheres[1][:3], spheres[1][3]).min() < -0.015
    _assert_follows(frames, poses)
    rrd, csv = tmp_path / "tool_reach.rrd", tmp_path / "tool_joints.csv"
    ik_scene = ("--obstacle", ELBOW_SPHERE, "--obstacle", IK_SPHERE, "--margin", "0.04")
    r = run(*cartesian, *ik_scene, "--rrd", rrd, "-o", csv)
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["within_limits"] is True and out["collision"] is False
    assert out["link_clearance"]["min"] > 0.03
    assert out["ik_error"]["ik_max_position_error"] < 1e-4
    assert out["ik_error"]["ik_max_rotation_error"] < 1e-3
    q = pd.read_csv(csv)[JOINTS].to_numpy()
    assert _clearance(q, spheres) == pytest.approx(out["link_clearance"]["min"], abs=1e-12)
    # the recording: both spheres, the arm clear of them, the tool on the rollout's poses
    frames = _recorded_frames(rrd)
    for sphere in spheres:
        clear = _segment_clearance(frames, sphere[:3], sphere[3])
        assert clear.shape == (q.shape[0],) and clear.min() > 0.02
    _assert_follows(frames, poses)
    assert np.linalg.norm(frames["panda_hand_tcp"][:, :3, 3] - _tool(q), axis=1).max() < 1e-5


def _assert_follows(frames: dict[str, np.ndarray], poses: np.ndarray) -> None:
    """The recorded tool (panda_hand_tcp) on ``poses`` (n, 7: x y z qw qx qy qz) within
    1e-4 m and 1e-3 rad."""
    from dmpctl.robot.ik import rotations

    T = frames["panda_hand_tcp"]
    assert T.shape[0] == poses.shape[0]
    assert np.linalg.norm(T[:, :3, 3] - poses[:, :3], axis=1).max() < 1e-4
    E = np.swapaxes(rotations(poses[:, 3:]), 1, 2) @ T[:, :3, :3]  # R^T T, near I
    # the angle from the skew part, sin(a) = |vee(E - E^T)| / 2 (arccos of the trace would
    # lose it in the recording's float32 rotations)
    skew = E - np.swapaxes(E, 1, 2)
    sin = np.linalg.norm(skew[:, [2, 0, 1], [1, 2, 0]], axis=1) / 2
    assert np.arcsin(np.clip(sin, 0, 1)).max() < 1e-3


def test_rollout_holds_with_the_links_steered():
    goal = ",".join(map(repr, GOAL.tolist()))
    base = ("rollout", "arm_reach", "--robot", "panda", "--library", LIBRARY, "--json",
            "--goal", goal, "--obstacle", ELBOW_SPHERE, "--margin", "0.06")  # fmt: skip
    r = run(*base, "--hold", "1")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["duration"] == 4.0 and out["hold"] == pytest.approx(1.0, abs=1e-9)
    assert out["n_steps"] == 501  # 5 s at the learned 0.01 s
    assert out["link_clearance"]["min"] > 0.03 and out["ee_deviation"] < 1e-3
    assert out["within_limits"] is True


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("rollout", "s_1", "--margin", "0.1"), "--margin needs --obstacle or --obstacles"),
        (("rollout", "s_1", "--lambda", "0.1"), "--lambda needs --obstacle or --obstacles"),
        (
            ("rollout", "arm_reach", "--start-joints", "0,0,0,0,0,0,0"),
            "--start-joints is for a Cartesian primitive executed by a robot's joints "
            "(with --robot)",
        ),
        (
            ("generalize", "ee_pose", "--goal-grid", "x=0:0.1:2", "--start-joints", "0,0"),
            "--start-joints is for a Cartesian primitive executed by a robot's joints "
            "(with --robot)",
        ),
        (
            (
                "compose",
                REPO / "examples" / "pour_new_cup.toml",
                "--robot",
                "panda",
                "--start-joints",
                "0",
            ),
            "--start-joints is for a Cartesian primitive executed by a robot's joints "
            "(with --robot)",
        ),
        (
            ("rollout", "ee_pose", "--robot", "panda", "--start-joints", "0,0,0,-2,0,2,5"),
            "--start-joints: panda_joint7 = 5 is outside its limits [-2.8973, 2.8973]",
        ),
    ],
)
def test_options_that_would_be_ignored_are_refused(tmp_path, args, message):
    r = run(*args, "--library", LIBRARY, "-o", tmp_path / "x.csv")
    assert r.exit_code == 2
    assert r.stderr == f"Error: {message}\n"
    assert not (tmp_path / "x.csv").exists()


def test_start_joints_that_miss_the_tools_start_are_named(tmp_path, panda):
    """Joints that do not put the tool at the rollout's start: the IK's first sample is
    elsewhere, and a warning says by how much (a controller would jump there)."""
    args, _ = _pose_sweep(tmp_path, panda)
    starts = tmp_path / "starts.csv"
    p0 = np.loadtxt(starts, delimiter=",", skiprows=1)
    o0 = args[args.index("--start-quat") + 1]
    base = ("rollout", "ee_pose", "--library", LIBRARY, "--robot", "panda", "--start",
            ",".join(map(repr, p0.tolist())), "--start-quat", o0, "--duration", "4",
            "-o", tmp_path / "j.csv")  # fmt: skip
    ready = ",".join(map(repr, READY.tolist()))
    r = run(*base, "--start-joints", ready)
    assert "the joints start" not in r.stderr
    off = READY + np.eye(7)[6] * 0.3  # the wrist turned: the tool's orientation differs
    r = run(*base, "--start-joints", ",".join(map(repr, off.tolist())))
    jump = re.search(
        r"Warning: the joints start ([0-9.]+) rad from the start joints \(panda_joint7\)", r.stderr
    )
    assert jump and 0.1 < float(jump[1]) <= 0.3
