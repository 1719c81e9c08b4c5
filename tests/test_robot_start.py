"""The start joints recorded with a Cartesian demonstration (issue 16, item 2): learned
from a TF pose beside joint states, the IK of rollout/generalize/compose starts there."""

from __future__ import annotations

import importlib.util
import json
import re

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from bag_helpers import ARM, FINGERS, JS, T0, TF, S, joint_state, tf_message, typestore, write_bag  # noqa: E402
from cli_helpers import SAMPLES, run  # noqa: E402

BAG = SAMPLES / "panda_bag"
FRAME = ("--frame", "panda_hand_tcp", "--base", "panda_link0")


def _make_bag():
    spec = importlib.util.spec_from_file_location("make_bag", SAMPLES / "make_bag.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


MB = _make_bag()


def q_true(t: np.ndarray) -> np.ndarray:
    """(n, 7) the arm's joints at times ``t`` (s): make_bag's minimum-jerk reach."""
    s = MB.min_jerk(np.asarray(t, dtype=float))[..., None]
    return MB.Q_START + (MB.Q_GOAL - MB.Q_START) * s


def _scene_bag(
    path, names=ARM, offset=0.0, joints_from=-0.007, topic="/joint_states", repeat=False
) -> str:
    """The arm's TF tree at 100 Hz (from 0 to 3 s) and its joint states at 50 Hz, 3 ms
    off the TF's stamps, from ``joints_from`` s; joint 1 off the TF's by ``offset`` rad;
    ``repeat``: the first joint state twice. Written by rosbags' writer (sqlite3)."""
    from pytransform3d.transformations import pq_from_transform

    ts = typestore()
    static = [(a, b, T0, pq_from_transform(MB.origin(x, r))) for a, b, x, r in MB.STATIC]
    msgs = [("/tf_static", TF, T0, tf_message(ts, static))]
    for k in range(301):
        ns = T0 + k * 10_000_000
        links = MB.arm_links(q_true(k / 100))
        tf = [(p, c, ns, pq_from_transform(m)) for p, c, m in links]
        msgs.append(("/tf", TF, ns, tf_message(ts, tf)))
    for t in np.arange(joints_from, 3.05, 0.02):
        ns = T0 + round(t * S)
        q = q_true(t) + offset * np.eye(7)[0]
        msgs.append((topic, JS, ns, joint_state(ts, ns, names, q)))
    if repeat:
        msgs.append(next(m for m in msgs if m[0] == topic))
    return write_bag(path, sorted(msgs, key=lambda m: m[2]), storage="sqlite3")


def _learn(bag, lib, *extra) -> dict:
    r = run("learn", bag, "--name", "hand", *FRAME, "--library", lib, *extra)
    assert r.exit_code == 0, r.stderr
    return json.loads(run("inspect", "hand", "--library", lib, "--json").stdout)


def _joints(csv) -> np.ndarray:
    import pandas as pd

    return pd.read_csv(csv)[list(ARM)].to_numpy()


def test_the_sample_bags_start_joints_are_stored_and_the_ik_starts_there(tmp_path):
    lib = tmp_path / "lib.h5"
    info = _learn(BAG, lib)
    start = info["start_joints"]
    assert start["names"] == [*ARM, *FINGERS] and start["topic"] == "/joint_states"
    # sampled at the demonstration's first stamp: the recorded values, bit for bit
    assert start["positions"] == [*MB.Q_START.tolist(), 0.04, 0.04]
    assert start["time"] == {"sec": 1_700_000_000, "nanosec": 0}
    assert start["frame"] == "panda_hand_tcp" and start["base"] == "panda_link0"
    np.testing.assert_allclose(start["pose"][:3], info["x0"], atol=1e-12)
    text = run("inspect", "hand", "--library", lib).stdout
    assert "start_joints:   panda_joint1=0, panda_joint2=-0.785," in text
    assert (
        "(/joint_states at 1700000000.000000000 s; the pose of panda_hand_tcp in panda_link0)"
        in text
    )

    base = ("--robot", "panda", "--library", lib)
    r = run("rollout", "hand", *base, "-o", tmp_path / "j.csv", "--json")
    assert r.exit_code == 0, r.stderr
    assert "Warning" not in r.stderr  # the TF and the joint states agree, no jump
    np.testing.assert_allclose(_joints(tmp_path / "j.csv")[0], MB.Q_START, atol=1e-12)
    assert json.loads(r.stdout)["ik_error"]["ik_max_position_error"] < 1e-4
    # generalize: every run from there
    r = run("generalize", "hand", *base, "--goal-grid", "x=0.35:0.37:2", "-o", tmp_path / "g.csv")
    assert r.exit_code == 0, r.stderr
    import pandas as pd

    runs = pd.read_csv(tmp_path / "g.csv")
    for i in (0, 1):
        q = runs[runs["run"] == i][list(ARM)].to_numpy()
        np.testing.assert_allclose(q[0], MB.Q_START, atol=1e-12)
    # compose: the first step's primitive's
    task = tmp_path / "task.toml"
    task.write_text('[task]\nname = "t"\n\n[[step]]\nprimitive = "hand"\n')
    r = run("compose", task, *base, "-o", tmp_path / "c.csv")
    assert r.exit_code == 0, r.stderr
    np.testing.assert_allclose(_joints(tmp_path / "c.csv")[0], MB.Q_START, atol=1e-12)
    # --start-joints wins over the recorded start
    given = MB.Q_START + 0.1 * np.eye(7)[0]
    r = run("rollout", "hand", *base, "-o", tmp_path / "k.csv",
            "--start-joints", ",".join(map(repr, given.tolist())))  # fmt: skip
    assert r.exit_code == 0, r.stderr
    assert "Warning: the joints start " in r.stderr  # they put the tool elsewhere
    assert np.abs(_joints(tmp_path / "k.csv")[0] - MB.Q_START).max() > 0.01  # not recorded


def test_a_trimmed_start_is_interpolated_between_the_joint_states(tmp_path):
    """Joint states at 50 Hz, 3 ms off the TF's 100 Hz: the start after --trim lies
    between two of them; each joint is interpolated there."""
    bag = _scene_bag(tmp_path / "scene")
    lib = tmp_path / "lib.h5"
    info = _learn(bag, lib, "--trim")
    start = info["start_joints"]
    (src,) = info["provenance"]["sources"]
    assert start["time"] == src["start"] and start["time"]["nanosec"] > 0  # trimmed
    t0 = start["time"]["nanosec"] / 1e9
    assert round(t0 * 1e9) % 20_000_000 != 7_000_000  # not on a joint state's stamp
    q = np.array(start["positions"])
    assert start["names"] == list(ARM)
    # linear interpolation of the minimum-jerk reach over 20 ms
    np.testing.assert_allclose(q, q_true(t0), atol=2e-5)
    r = run("rollout", "hand", "--robot", "panda", "--library", lib, "-o", tmp_path / "j.csv")
    assert r.exit_code == 0, r.stderr
    assert "Warning" not in r.stderr  # no disagreement, no jump at the start
    np.testing.assert_allclose(_joints(tmp_path / "j.csv")[0], q, atol=1e-4)


def test_joint_states_that_disagree_with_the_tf_are_named(tmp_path):
    bag = _scene_bag(tmp_path / "scene", offset=0.02)
    lib = tmp_path / "lib.h5"
    info = _learn(bag, lib)
    r = run("rollout", "hand", "--robot", "panda", "--library", lib, "-o", tmp_path / "j.csv")
    assert r.exit_code == 0, r.stderr
    m = re.search(
        r"Warning: .*: hand: the start joints recorded with the demonstration put "
        r"panda_hand_tcp ([0-9.]+) mm and ([0-9.]+) rad from its first pose in panda_link0: "
        r"the recording's TF and joint states disagree",
        r.stderr,
    )
    assert m, r.stderr
    # joint 1 turns the whole arm about the base's z axis by 0.02 rad
    radius = np.hypot(*info["start_joints"]["pose"][:2])
    assert float(m[1]) == pytest.approx(2e3 * radius * np.sin(0.01), rel=1e-2)
    assert float(m[2]) == pytest.approx(0.02, rel=1e-2)


def test_another_robots_start_is_refused_naming_both(tmp_path):
    ur = tuple(f"{j}_joint" for j in ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1",
                                       "wrist_2", "wrist_3", "tool"))  # fmt: skip
    lib = tmp_path / "lib.h5"
    info = _learn(_scene_bag(tmp_path / "scene", names=ur), lib)
    assert info["start_joints"]["names"] == list(ur)
    base = ("rollout", "hand", "--robot", "panda", "--library", lib, "-o", tmp_path / "j.csv")
    r = run(*base)
    assert r.exit_code == 1
    assert r.stderr == (
        f"Error: {lib}: hand: the start joints recorded with the demonstration "
        f"({', '.join(ur)}) are not the joints of robot 'panda' ({', '.join(ARM)}; missing "
        f"{', '.join(ARM)}): give --start-joints\n"
    )
    assert not (tmp_path / "j.csv").exists()
    r = run(*base, "--start-joints", ",".join(map(repr, MB.Q_START.tolist())))
    assert r.exit_code == 0, r.stderr


def test_joint_topic_and_recordings_without_joint_states(tmp_path):
    bag = _scene_bag(tmp_path / "scene", topic="/arm/joint_states")
    lib = tmp_path / "lib.h5"
    assert "start_joints" not in _learn(bag, lib)  # no /joint_states: none recorded
    r = run("rollout", "hand", "--robot", "panda", "--library", lib, "-o", tmp_path / "n.csv")
    assert r.exit_code == 0, r.stderr  # from the neutral pose, as before
    info = _learn(bag, lib, "--joint-topic", "arm/joint_states", "--replace")
    assert info["start_joints"]["topic"] == "/arm/joint_states"
    r = run("learn", bag, "--name", "x", *FRAME, "--library", lib, "--joint-topic", "/nope")
    assert r.exit_code == 1
    assert r.stderr.startswith(f"Error: {bag}: --joint-topic: no topic '/nope'; topics: ")
    r = run("learn", bag, "--name", "x", "--library", lib, "--joint-topic", "/arm/joint_states")
    assert r.exit_code == 2
    assert r.stderr == "Error: --joint-topic goes with --frame (the TF frame whose pose is read)\n"


def test_joint_states_that_start_late_record_no_start(tmp_path):
    bag = _scene_bag(tmp_path / "scene", joints_from=0.5)
    lib = tmp_path / "lib.h5"
    r = run("learn", bag, "--name", "hand", *FRAME, "--library", lib)
    assert r.exit_code == 0, r.stderr
    assert (
        "joint 'panda_joint1' has no samples then (the demonstration's first sample): "
        "no start joints recorded"
    ) in r.stderr
    info = json.loads(run("inspect", "hand", "--library", lib, "--json").stdout)
    assert "start_joints" not in info


def test_entries_without_a_start_read_as_before_and_a_malformed_one_is_refused():
    from dmpctl.errors import DataError
    from dmpctl.robot.start import recorded_start

    assert recorded_start({"provenance": {}}, "lib.h5: p") is None  # learned before
    good = {"names": ["a", "b"], "positions": [0.5, -1]}
    start = recorded_start({"start_joints": good}, "lib.h5: p")
    assert start.names == ("a", "b") and start.positions.tolist() == [0.5, -1.0]
    assert start.pose is None  # no pose to check the joints against
    for bad, what in (
        ({"names": "a", "positions": [0.5]}, "names"),
        ({"names": ["a", "b"], "positions": [0.5]}, "positions"),
        ({"names": ["a"], "positions": [True]}, "positions"),
        ([1, 2], "names"),
    ):
        with pytest.raises(DataError) as e:
            recorded_start({"start_joints": bad}, "lib.h5: p")
        assert str(e.value) == f"lib.h5: p: meta.start_joints is malformed ({what})"


def test_unreadable_joint_states_nobody_asked_for_only_warn(tmp_path):
    bag = _scene_bag(tmp_path / "dup", repeat=True)
    lib = tmp_path / "lib.h5"
    r = run("learn", bag, "--name", "hand", *FRAME, "--library", lib)
    assert r.exit_code == 0, r.stderr
    assert "repeated timestamp" in r.stderr and r.stderr.count("Warning:") == 1
    assert r.stderr.splitlines()[0].endswith(": no start joints recorded")
    assert "start_joints" not in json.loads(
        run("inspect", "hand", "--library", lib, "--json").stdout
    )
    # named, the same topic is what the user asked for: its problem is an error
    r = run("learn", bag, "--name", "hand2", *FRAME, "--joint-topic", "/joint_states",
            "--library", lib)  # fmt: skip
    assert r.exit_code == 1
    assert "repeated timestamp" in r.stderr and r.stderr.startswith("Error: ")


def test_start_joints_pairs_change_the_recorded_start_where_they_name_a_joint(tmp_path):
    lib = tmp_path / "lib.h5"
    _learn(BAG, lib)
    r = run("rollout", "hand", "--robot", "panda", "--library", lib, "-o", tmp_path / "k.csv",
            "--start-joints", f"panda_joint7={float(MB.Q_START[6])!r}")  # fmt: skip
    assert r.exit_code == 0, r.stderr
    assert "Warning" not in r.stderr  # the others at the recorded start: no jump
    np.testing.assert_allclose(_joints(tmp_path / "k.csv")[0], MB.Q_START, atol=1e-12)
