"""The robot on the command line: learn --robot stores it, rollout, generalize and compose
check its joint limits, report the end effector and draw the arm in Rerun."""

from __future__ import annotations

import csv
import hashlib
import json
import math

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from cli_helpers import SAMPLES, run  # noqa: E402
from test_robot_model import ARM_URDF, arm3_tool  # noqa: E402

PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


@pytest.fixture(scope="module")
def reach_lib(tmp_path_factory):
    """``reach``: the first arm demo, learned with the shipped Panda."""
    lib = tmp_path_factory.mktemp("robot") / "lib.h5"
    r = run(
        "learn", SAMPLES / "arm_reach_place.mcap", "--take", "1", "--name", "reach",
        "--robot", "panda", "--library", lib,
    )  # fmt: skip
    assert r.exit_code == 0, r.stderr
    return lib


@pytest.fixture
def arm3(tmp_path):
    """The 3-joint arm's URDF and a library with ``swing``, learned on it from a CSV."""
    urdf = tmp_path / "arm3.urdf"
    urdf.write_text(ARM_URDF)
    demo = tmp_path / "swing.csv"
    t = np.linspace(0, 2, 201)
    s = 10 * (t / 2) ** 3 - 15 * (t / 2) ** 4 + 6 * (t / 2) ** 5  # minimum jerk
    with open(demo, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "yaw", "shoulder", "elbow"])
        for row in zip(t, 0.8 * s, 0.6 * s, -1.2 * s, strict=True):
            w.writerow([f"{v:.6f}" for v in row])
    lib = tmp_path / "arm3.h5"
    r = run("learn", demo, "--name", "swing", "--robot", urdf, "--library", lib)
    assert r.exit_code == 0, r.stderr
    return urdf, lib


def test_done_when_reach_with_the_panda(reach_lib, tmp_path):
    rrd = tmp_path / "reach.rrd"
    r = run("rollout", "reach", "--goal", "panda_joint1=0.5", "--json", "--rrd", rrd,
            "--library", reach_lib)  # fmt: skip
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["within_limits"] is True
    ee = out["ee_final"]
    assert ee["frame"] == "panda_hand_tcp" and ee["base_frame"] == "panda_link0"
    assert len(ee["position"]) == 3 and abs(np.linalg.norm(ee["quaternion"]) - 1) < 1e-12
    assert out["ee_path_length"] > 0.1
    limits = out["robot"]["limits"]
    assert out["robot"]["name"] == "panda"
    assert limits["upper"]["panda_joint4"] == -0.0698 and limits["max_vel"]["panda_joint7"] == 2.61
    from dmpctl.viz.rerun_log import read_rrd_summary

    entities = read_rrd_summary(rrd)
    for j in PANDA_JOINTS:
        assert entities[f"/robot/joints/{j}"] == out["n_steps"]
    assert entities["/ee/paths"] == 1 and entities["/ee/position"] == out["n_steps"]
    assert any(e.startswith("/robot/panda/visual_geometries/panda_link4") for e in entities)


def _recorded_ee(rrd, base: str, tip: str) -> np.ndarray:
    """The tip's position at the last time, composed from the recording's transforms."""
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    edges: dict[str, tuple[str, np.ndarray]] = {}
    for chunk in reader.store(store=reader.recordings()[0]).stream():
        b = chunk.to_record_batch()
        if "Transform3D:child_frame" not in b.schema.names:
            continue
        names = b.schema.names
        for i in range(b.num_rows):  # rows in time order: the last one wins
            child = b.column("Transform3D:child_frame")[i].as_py()[0]
            parent = b.column("Transform3D:parent_frame")[i].as_py()[0]
            t, (x, y, z, w) = np.zeros(3), (0.0, 0.0, 0.0, 1.0)  # a missing part: identity
            if "Transform3D:translation" in names:
                t = np.array(b.column("Transform3D:translation")[i].as_py()[0])
            if "Transform3D:quaternion" in names:
                x, y, z, w = b.column("Transform3D:quaternion")[i].as_py()[0]
            R = np.array(
                [
                    [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
                ]
            )
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, t
            edges[child] = (parent, T)
    T, frame = np.eye(4), tip
    while frame != base:
        parent, M = edges[frame]
        T, frame = M @ T, parent
    assert edges[base][0] == "tf#/"  # the arm hangs from the scene's origin
    return T[:3, 3]


def test_the_recorded_arm_ends_where_the_kinematics_say(reach_lib, tmp_path):
    """Rerun's own URDF joint transforms, composed, put the tool at ee_final."""
    rrd = tmp_path / "reach.rrd"
    r = run("rollout", "reach", "--goal", "panda_joint1=-0.4", "--json", "--rrd", rrd,
            "--library", reach_lib)  # fmt: skip
    assert r.exit_code == 0, r.stderr
    ee = json.loads(r.stdout)["ee_final"]
    got = _recorded_ee(rrd, "panda_link0", "panda_hand_tcp")
    np.testing.assert_allclose(got, ee["position"], atol=1e-5)  # float32 in the recording


def test_robot_stored_with_the_primitive_and_read_back(reach_lib):
    import h5py

    shipped = (SAMPLES.parent / "dmpctl" / "robot" / "data" / "panda.urdf").read_bytes()
    with h5py.File(reach_lib, "r", locking=False) as f:
        meta = json.loads(f["primitives/reach"].attrs["meta"].decode())
    robot = meta["robot"]
    assert robot["urdf"].encode() == shipped
    assert robot["sha256"] == hashlib.sha256(shipped).hexdigest()
    assert robot["name"] == "panda" and robot["joints"] == PANDA_JOINTS
    r = run("inspect", "reach", "--json", "--library", reach_lib)
    listed = json.loads(r.stdout)["robot"]
    assert listed["sha256"] == robot["sha256"] and listed["urdf_bytes"] == len(shipped)
    assert "urdf" not in listed


def test_a_tampered_stored_robot_is_refused(reach_lib, tmp_path):
    from dmpctl.storage import Library, Record

    lib = Library(tmp_path / "t.h5")
    rec = Library(reach_lib).get("reach")
    robot = dict(rec.meta["robot"])
    robot["urdf"] = robot["urdf"].replace('upper="-0.0698"', 'upper="3.0"')
    lib.put("reach", Record(rec.kind, dict(rec.data), {**rec.meta, "robot": robot}))
    r = run("rollout", "reach", "--json", "--library", lib.path)
    assert r.exit_code == 1
    assert "the stored robot's URDF does not match its sha256" in r.stderr
    assert r.stderr.count("\n") == 1


def test_old_libraries_roll_out_without_a_robot_and_take_one(library):
    r = run("rollout", "arm_reach", "--json", "--library", library)
    assert r.exit_code == 0 and "ee_final" not in json.loads(r.stdout)
    r = run("rollout", "arm_reach", "--json", "--robot", "panda", "--library", library)
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["ee_final"]["frame"] == "panda_hand_tcp"
    r = run("rollout", "arm_reach", "--ee-frame", "panda_hand", "--library", library)
    assert r.exit_code == 2
    assert (
        r.stderr == "Error: --ee-frame needs a robot (--robot, or one stored with the primitive)\n"
    )


def test_unknown_joint_name_lists_the_urdfs_joints(tmp_path):
    r = run("learn", SAMPLES / "strokes" / "s_1.csv", "--name", "s", "--robot", "panda",
            "--library", tmp_path / "l.h5")  # fmt: skip
    assert r.exit_code == 1
    assert r.stderr == (
        "Error: s: dimension 'x' is not a joint of robot 'panda' (its joints: "
        + ", ".join(PANDA_JOINTS)
        + ")\n"
    )
    assert not (tmp_path / "l.h5").exists()


@pytest.mark.parametrize("command", ["rollout", "generalize"])
def test_a_primitive_neither_joints_nor_a_pose_is_refused_with_a_robot(tmp_path, command):
    lib = tmp_path / "l.h5"
    assert (
        run("learn", SAMPLES / "strokes" / "s_1.csv", "--name", "s", "--library", lib).exit_code
        == 0
    )
    extra = ["--goal-grid", "x=0:0.1:2"] if command == "generalize" else []
    r = run(command, "s", "--robot", "panda", *extra, "--library", lib)
    assert r.exit_code == 1
    assert r.stderr == (
        "Error: dimension 'x' is not a joint of robot 'panda' (its joints: "
        + ", ".join(PANDA_JOINTS)
        + ")\n"
    )


def test_a_position_limit_from_the_urdf_exits_3_naming_the_joint(arm3, tmp_path):
    urdf, lib = arm3
    out = tmp_path / "rolled.csv"
    r = run("rollout", "swing", "--goal", "shoulder=1.2", "-o", out, "--library", lib)
    assert r.exit_code == 3
    assert r.stderr.startswith(
        "Error: swing: the rollout breaks a limit (shoulder upper position limit 1: 1.19"
    )
    assert not out.exists()  # nothing written on a broken limit
    r = run(
        "rollout", "swing", "--goal", "shoulder=1.2", "--json", "--fit-limits", "--library", lib
    )
    assert r.exit_code == 3  # time cannot fix a position
    broken = json.loads(r.stdout)["limits_broken"]
    assert broken[0]["dimension"] == "shoulder" and broken[0]["limit"] == "upper"
    assert broken[0]["bound"] == 1.0 and broken[0]["value"] > 1.19 and 0 < broken[0]["t"] <= 2.0


def test_ee_final_of_the_hand_written_arm(arm3, tmp_path):
    urdf, lib = arm3
    ee_csv = tmp_path / "ee.csv"
    r = run("rollout", "swing", "--goal", "0.3,0.2,-0.7", "--json", "--ee-csv", ee_csv,
            "--library", lib)  # fmt: skip
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    end = [out["goal"][n] for n in ("yaw", "shoulder", "elbow")]
    reached = np.array(end) - [out["final_error_per_dim"][n] for n in ("yaw", "shoulder", "elbow")]
    assert out["ee_final"]["frame"] == "tool"
    np.testing.assert_allclose(out["ee_final"]["position"], arm3_tool(*reached), atol=1e-3)
    import pandas as pd

    table = pd.read_csv(ee_csv)
    assert list(table.columns) == ["t", "x", "y", "z", "qw", "qx", "qy", "qz"]
    assert len(table) == out["n_steps"]
    np.testing.assert_allclose(table[["x", "y", "z"]].iloc[0], arm3_tool(0, 0, 0), atol=1e-6)
    np.testing.assert_allclose(table[["x", "y", "z"]].iloc[-1], out["ee_final"]["position"])
    steps = np.diff(table[["x", "y", "z"]].to_numpy(), axis=0)
    assert math.isclose(np.linalg.norm(steps, axis=1).sum(), out["ee_path_length"])
    # the yaw of the tool about z is q1 (w, x, y, z: a turn about z then about y)
    q = table[["qw", "qx", "qy", "qz"]].to_numpy()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)


def test_acceleration_limits_from_a_moveit_yaml(arm3, tmp_path):
    import yaml

    urdf, lib = arm3
    limits = tmp_path / "joint_limits.yaml"
    entry = {"has_acceleration_limits": True, "max_acceleration": 0.5}
    limits.write_text(yaml.safe_dump({"joint_limits": {"yaw": entry}}))
    r = run("rollout", "swing", "--acc-limits", limits, "--json", "--library", lib)
    assert r.exit_code == 3
    assert "(yaw acceleration limit 0.5: " in r.stderr
    first = json.loads(r.stdout)
    r = run("rollout", "swing", "--acc-limits", limits, "--fit-limits", "--json", "--library", lib)
    out = json.loads(r.stdout)
    # stretched by sqrt(peak / limit): the fitted peak is at the limit (to the 0.1% margin
    # and the between-samples ripple that issue 17 deals with)
    k = math.sqrt(first["peak_acc"]["yaw"] / 0.5)
    assert out["duration"] == pytest.approx(2.0 * k * 1.001, rel=1e-3)
    assert out["peak_acc"]["yaw"] == pytest.approx(0.5, rel=5e-3)


def test_generalize_rows_give_the_end_effector_and_flag_position_limits(arm3, tmp_path):
    urdf, lib = arm3
    r = run("generalize", "swing", "--goal-grid", "shoulder=0.2:1.2:3", "--summary", "-",
            "--library", lib)  # fmt: skip
    assert r.exit_code == 3  # the rows are out on stdout; files are not
    assert r.stderr.startswith(
        "Error: 1 of 3 runs break a limit (first: run 2: shoulder upper position limit 1: 1.19"
    )
    rows = list(csv.DictReader(r.stdout.splitlines()))
    assert [row["within_limits"] for row in rows] == ["true", "true", "false"]
    single = run("rollout", "swing", "--goal", "shoulder=0.7", "--json", "--library", lib)
    ee = json.loads(single.stdout)["ee_final"]["position"]
    got = [float(rows[1][f"ee_{c}"]) for c in "xyz"]
    np.testing.assert_allclose(got, ee, atol=1e-12)
    assert float(rows[1]["ee_path_length"]) == pytest.approx(
        json.loads(single.stdout)["ee_path_length"], rel=1e-12
    )


def test_generalize_rrd_draws_every_runs_end_effector_path(arm3, tmp_path):
    urdf, lib = arm3
    rrd = tmp_path / "runs.rrd"
    r = run("generalize", "swing", "--goal-grid", "yaw=0.4:1.0:4", "--rrd", rrd, "--library", lib)
    assert r.exit_code == 0, r.stderr
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    strips = None
    for chunk in reader.store(store=reader.recordings()[0]).stream():
        if chunk.entity_path == "/ee/paths":
            b = chunk.to_record_batch()
            if "LineStrips3D:strips" in b.schema.names:
                strips = b.column("LineStrips3D:strips")[0].as_py()
    assert strips is not None and len(strips) == 4
    np.testing.assert_allclose(strips[0][0], arm3_tool(0, 0, 0), atol=1e-6)


def test_compose_with_a_robot_checks_its_limits(tmp_path):
    """The pouring demo returns joint 7 at 2.97 rad/s (its own samples), faster than the
    Panda's 2.61: composed with the Panda, the task breaks that limit."""
    lib = tmp_path / "pour.h5"
    r = run("learn", SAMPLES / "pour.csv", "--segment", "auto", "--name", "pour", "--robot",
            "panda", "--library", lib)  # fmt: skip
    assert r.exit_code == 0, r.stderr
    rrd, ee_csv = tmp_path / "pour.rrd", tmp_path / "ee.csv"
    r = run("compose", "pour", "--json", "--rrd", rrd, "--ee-csv", ee_csv, "--library", lib)
    assert r.exit_code == 3
    out = json.loads(r.stdout)
    assert out["within_limits"] is False and out["ee_final"]["frame"] == "panda_hand_tcp"
    b = out["limits_broken"][0]
    assert (b["dimension"], b["limit"], b["bound"]) == ("panda_joint7", "velocity", 2.61)
    assert 2.9 < b["value"] < 3.1 and 7.0 < b["t"] < 7.8
    assert r.stderr.startswith(
        "Error: pour: the task breaks a limit (panda_joint7 velocity limit 2.61: 2.9"
    )
    assert not rrd.exists() and not ee_csv.exists()  # no output on a broken limit


def test_without_pinocchio_one_line_says_how_to_install_it(library, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pinocchio", None)  # import pinocchio -> ImportError
    r = run("rollout", "arm_reach", "--robot", "panda", "--json", "--library", library)
    assert r.exit_code == 1
    assert r.stderr == "Error: robot models need Pinocchio: pip install 'dmpctl[robot]'\n"
    r = run("rollout", "arm_reach", "--json", "--library", library)  # no robot: no Pinocchio
    assert r.exit_code == 0, r.stderr


def test_learn_each_stores_the_robot_with_every_primitive(tmp_path, arm3):
    urdf, _ = arm3
    lib = tmp_path / "each.h5"
    demo = tmp_path / "swing.csv"
    other = tmp_path / "swing2.csv"
    other.write_text(demo.read_text())
    r = run("learn", "--each", demo, other, "--robot", urdf, "--library", lib)
    assert r.exit_code == 0, r.stderr
    from dmpctl.robot.store import stored_robot
    from dmpctl.storage import Library

    for name in ("swing", "swing2"):
        robot = stored_robot(Library(lib), name)
        assert robot.name == "arm3" and robot.urdf == ARM_URDF


def test_compose_a_task_file_on_the_hand_written_arm(arm3, tmp_path):
    urdf, lib = arm3
    task = tmp_path / "there_and_back.toml"
    task.write_text(
        '[task]\nname = "there_and_back"\n\n'
        '[[step]]\nprimitive = "swing"\nhold = 0.2\n\n'
        '[[step]]\nprimitive = "swing"\ntau = 2.0\n'
        "goal = { yaw = 0.0, shoulder = 0.0, elbow = 0.0 }\n"
    )
    rrd, ee_csv = tmp_path / "task.rrd", tmp_path / "ee.csv"
    r = run("compose", task, "--json", "--rrd", rrd, "--ee-csv", ee_csv, "--library", lib)
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["within_limits"] is True and out["ee_final"]["frame"] == "tool"
    end = [out["end"][n] for n in ("yaw", "shoulder", "elbow")]
    np.testing.assert_allclose(out["ee_final"]["position"], arm3_tool(*end), atol=1e-12)
    from dmpctl.viz.rerun_log import read_rrd_summary

    entities = read_rrd_summary(rrd)
    assert {entities[f"/robot/joints/{j}"] for j in ("yaw", "shoulder", "elbow")} == {
        out["n_steps"]
    }
    assert len(open(ee_csv).read().splitlines()) == out["n_steps"] + 1


@pytest.mark.parametrize("command", ["rollout", "compose"])
def test_ee_csv_on_stdout_is_the_one_output_there(arm3, tmp_path, command):
    urdf, lib = arm3
    task = tmp_path / "t.toml"
    task.write_text('[task]\nname = "t"\n\n[[step]]\nprimitive = "swing"\n')
    r = run(command, "swing" if command == "rollout" else task, "--ee-csv", "-", "--library", lib)
    assert r.exit_code == 0, r.stderr
    import pandas as pd

    table = pd.read_csv(__import__("io").StringIO(r.stdout))  # one CSV, not two glued
    assert list(table.columns) == ["t", "x", "y", "z", "qw", "qx", "qy", "qz"]
    assert np.isfinite(table.to_numpy()).all()
    np.testing.assert_allclose(table[["x", "y", "z"]].iloc[0], arm3_tool(0, 0, 0), atol=1e-6)


def test_compose_save_of_a_task_that_breaks_a_limit_stores_nothing(tmp_path):
    lib = tmp_path / "pour.h5"
    r = run("learn", SAMPLES / "pour.csv", "--segment", "auto", "--name", "pour", "--robot",
            "panda", "--library", lib)  # fmt: skip
    assert r.exit_code == 0, r.stderr
    before = hashlib.sha256(lib.read_bytes()).hexdigest()
    r = run("compose", "pour", "--save", "fast_pour", "--library", lib)
    assert r.exit_code == 3, r.stderr
    assert "stored task" not in r.stderr
    assert (
        hashlib.sha256(lib.read_bytes()).hexdigest() == before
    )  # a failing command changes nothing
    assert "fast_pour" not in run("inspect", "--library", lib).stdout


def test_acc_limits_warn_about_joints_not_in_the_robot(arm3, tmp_path):
    urdf, lib = arm3
    limits = tmp_path / "joint_limits.yaml"
    limits.write_text(
        "joint_limits:\n"
        "  yaw: {has_acceleration_limits: true, max_acceleration: 100.0}\n"
        "  finger_joint1: {has_acceleration_limits: true, max_acceleration: 1.0}\n"
        "  gripper: {has_acceleration_limits: false}\n"
    )
    r = run("rollout", "swing", "--acc-limits", limits, "--json", "--library", lib)
    assert r.exit_code == 0, r.stderr
    warned = [line for line in r.stderr.splitlines() if line.startswith("Warning:")]
    assert warned == [
        f"Warning: {limits}: not joints of the robot, ignored: finger_joint1, gripper"
    ]


def test_acc_limits_take_yaml_booleans_only(arm3, tmp_path):
    urdf, lib = arm3
    limits = tmp_path / "joint_limits.yaml"
    limits.write_text(
        'joint_limits:\n  yaw: {has_acceleration_limits: "false", max_acceleration: 0.5}\n'
    )
    r = run("rollout", "swing", "--acc-limits", limits, "--json", "--library", lib)
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {limits}: joint 'yaw': has_acceleration_limits must be true or false, "
        "got 'false'\n"
    )


def test_an_ee_frame_that_is_not_a_link_is_a_usage_error(reach_lib):
    r = run("rollout", "reach", "--ee-frame", "nolink", "--json", "--library", reach_lib)
    assert r.exit_code == 2
    assert r.stderr.startswith(
        "Error: --ee-frame 'nolink' is not a link of robot 'panda' (its links: panda_link0, "
    )


@pytest.fixture(scope="module")
def hand_lib(tmp_path_factory):
    """The hand's pose in the sample bag (written by rosbags), learned in the Panda's base
    frame (``hand``) and in its first link's (``hand_in_link1``)."""
    lib = tmp_path_factory.mktemp("hand") / "lib.h5"
    for base, name in (("panda_link0", "hand"), ("panda_link1", "hand_in_link1")):
        r = run("learn", SAMPLES / "panda_bag", "--frame", "panda_hand", "--base", base,
                "--name", name, "--library", lib)  # fmt: skip
        assert r.exit_code == 0, r.stderr
    return lib


def test_a_pose_is_executed_by_the_link_it_was_learned_for_from_no_start(hand_lib):
    # No --start-joints: the IK finds a start (the Panda's neutral pose is stretched out,
    # where it stalls) and the tool is the link the pose was learned for, not the tcp.
    r = run("rollout", "hand", "--robot", "panda", "--json", "--library", hand_lib)
    assert r.exit_code == 0, r.stderr
    done = json.loads(r.stdout)
    assert done["ee_final"]["frame"] == "panda_hand"
    assert done["ik_error"]["ik_max_position_error"] < 1e-6
    assert done["ik_error"]["ik_max_rotation_error"] < 1e-6
    rows = list(csv.DictReader(run("rollout", "hand", "--library", hand_lib).stdout.splitlines()))
    last = [float(rows[-1][k]) for k in ("x", "y", "z")]
    np.testing.assert_allclose(done["ee_final"]["position"], last, atol=1e-6)


def test_a_pose_the_joints_cannot_reach_exits_3(hand_lib, tmp_path):
    r = run("rollout", "hand", "--robot", "panda", "--goal", "1.5,0,0.3", "--library", hand_lib)
    assert r.exit_code == 3
    assert r.stderr.startswith("Error: hand: the joints do not reach the tool's pose from t = ")
    assert r.stderr.endswith("rad off; at most 0.001 m, 0.01 rad)\n")
    out = tmp_path / "runs.csv"
    r = run("generalize", "hand", "--robot", "panda", "--goal-grid", "x=0.3:1.5:3",
            "--summary", out, "--keep-output", "--library", hand_lib)  # fmt: skip
    assert r.exit_code == 3
    assert "2 of 3 runs break a limit" in r.stderr
    rows = list(csv.DictReader(out.open()))
    assert float(rows[0]["ik_max_position_error"]) < 1e-6
    assert float(rows[2]["ik_max_position_error"]) > 0.1


def test_a_pose_learned_in_another_frame_than_the_robots_base_is_refused(hand_lib):
    r = run("rollout", "hand_in_link1", "--robot", "panda", "--library", hand_lib)
    assert r.exit_code == 2
    assert r.stderr == (
        "Error: hand_in_link1: its poses are in frame 'panda_link1', not in panda's base "
        "'panda_link0' (learn it with --base panda_link0)\n"
    )


def test_starts_found_per_run_do_not_depend_on_the_batch(hand_lib, tmp_path):
    # every run from its own first pose (the starts differ), found from the same seeds
    goals, starts = tmp_path / "goals.csv", tmp_path / "starts.csv"
    goals.write_text("x,y,z\n" + "".join(f"{0.30 + 0.02 * k},0.3,0.65\n" for k in range(6)))
    starts.write_text("x,y,z\n" + "".join(f"{0.28 + 0.01 * k},{0.02 * k},0.6\n" for k in range(6)))
    out = {}
    for chunk in ("1", "64"):
        out[chunk] = tmp_path / f"runs{chunk}.csv"
        r = run("generalize", "hand", "--robot", "panda", "--goals", goals, "--starts", starts,
                "--chunk", chunk, "-o", out[chunk], "--library", hand_lib)  # fmt: skip
        assert r.exit_code == 0, r.stderr
    assert out["1"].read_bytes() == out["64"].read_bytes()
    rows = list(csv.DictReader(out["1"].open()))
    firsts = {row["run"]: row for row in reversed(rows)}  # each run's first sample
    assert len(firsts) == 6
    q0 = {tuple(row[j] for j in PANDA_JOINTS) for row in firsts.values()}
    assert len(q0) == 6  # six different start configurations


def test_pose_named_dimensions_of_another_kind_are_not_run_as_a_pose(tmp_path):
    lib = tmp_path / "l.h5"
    r = run("learn", SAMPLES / "ee_pose.csv", "--kind", "discrete", "--name", "p", "--library", lib)
    assert r.exit_code == 0, r.stderr
    r = run("rollout", "p", "--robot", "panda", "--library", lib)
    assert r.exit_code == 1
    assert r.stderr.startswith("Error: dimension 'x' is not a joint of robot 'panda'")


def test_a_pose_learned_for_a_link_the_robot_lacks_needs_ee_frame(hand_lib, tmp_path):
    from dmpctl.robot.model import shipped_urdf

    urdf = tmp_path / "renamed.urdf"
    urdf.write_text(shipped_urdf("panda").replace("panda_hand", "gripper_base"))
    r = run("rollout", "hand", "--robot", urdf, "--library", hand_lib)
    assert r.exit_code == 2
    assert r.stderr == (
        "Error: hand: it was learned for frame 'panda_hand', which robot 'panda' lacks: "
        "give --ee-frame LINK\n"
    )
    r = run("rollout", "hand", "--robot", urdf, "--ee-frame", "gripper_base", "--json",
            "--library", hand_lib)  # fmt: skip
    assert r.exit_code == 0, r.stderr
    r = run("rollout", "hand", "--robot", "panda", "--ee-frame", "nope", "--library", hand_lib)
    assert r.exit_code == 2
    assert r.stderr.startswith("Error: --ee-frame 'nope' is not a link of robot 'panda'")


def test_start_joints_must_be_finite(hand_lib):
    r = run("rollout", "hand", "--robot", "panda", "--start-joints", "0,0,0,-1.5,0,1.5,inf",
            "--library", hand_lib)  # fmt: skip
    assert r.exit_code == 2
    assert r.stderr == "Error: --start-joints: panda_joint7 = inf is not a finite number\n"


def test_a_pose_stamped_in_another_frame_than_the_robots_base_is_refused(tmp_path):
    from mcap_ros2.writer import Writer

    from dmpctl.io.writers import POSE_STAMPED_MSGDEF

    path = tmp_path / "world.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED_MSGDEF)
        for k in range(50):
            ns = 10**18 + k * 10**7
            msg = {
                "header": {
                    "stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9},
                    "frame_id": "world",
                },
                "pose": {
                    "position": {"x": 0.4 + 0.002 * k, "y": 0.0, "z": 0.5},
                    "orientation": {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0},
                },
            }
            w.write_message("/pose", schema, msg, log_time=ns)
        w.finish()
    lib = tmp_path / "l.h5"
    assert run("learn", path, "--name", "pw", "--library", lib).exit_code == 0
    r = run("rollout", "pw", "--robot", "panda", "--library", lib)
    assert r.exit_code == 2
    assert r.stderr == (
        "Error: pw: its poses are in frame 'world', not in panda's base 'panda_link0' "
        "(learn it with --base panda_link0)\n"
    )


def test_every_step_of_a_pose_task_is_checked_for_its_frames(hand_lib, tmp_path):
    import shutil

    lib = tmp_path / "lib.h5"
    shutil.copy(hand_lib, lib)
    r = run("learn", SAMPLES / "panda_bag", "--frame", "panda_hand_tcp", "--base", "panda_link0",
            "--name", "tcp", "--library", lib)  # fmt: skip
    assert r.exit_code == 0, r.stderr
    task = tmp_path / "t.toml"
    task.write_text(
        '[task]\nname = "t"\n[[step]]\nprimitive = "hand"\n[[step]]\nprimitive = "tcp"\n'
    )
    r = run("compose", task, "--robot", "panda", "--library", lib, "-o", tmp_path / "t.csv")
    assert r.exit_code == 2
    assert r.stderr == (
        "Error: the task's steps were learned for different links (hand: panda_hand, "
        "tcp: panda_hand_tcp): give --ee-frame\n"
    )
    task.write_text(
        '[task]\nname = "t"\n[[step]]\nprimitive = "hand"\n[[step]]\nprimitive = "hand_in_link1"\n'
    )
    r = run("compose", task, "--robot", "panda", "--library", lib, "-o", tmp_path / "t.csv")
    assert r.exit_code == 2
    assert r.stderr.startswith("Error: hand_in_link1: its poses are in frame 'panda_link1'")
    assert not (tmp_path / "t.csv").exists()


def test_a_pose_run_by_joints_names_the_joints_in_its_parquet_metadata(hand_lib, tmp_path):
    pytest.importorskip("pyarrow")
    out = tmp_path / "r.parquet"
    r = run("generalize", "hand", "--robot", "panda", "--goal-grid", "x=0.3:0.4:2", "-o", out,
            "--library", hand_lib)  # fmt: skip
    assert r.exit_code == 0, r.stderr
    info = json.loads(run("inspect", out, "--json").stdout)
    assert info["names"] == PANDA_JOINTS
    assert info["columns"][2] == "panda_joint1: double"
