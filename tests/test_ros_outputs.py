"""Outputs a robot takes: JointTrajectory and PoseStamped MCAP, FollowJointTrajectory goals.

The recordings are written by rosbags' rosbag2 writer; the outputs are read back with
mcap-ros2-support's decoder, rosbags' reader and PyYAML, never with dmpctl's readers.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import yaml
from cli_helpers import run

from dmpctl.io.jointtraj import decimated

S_NS = 1_765_000_000_500_000_000  # when the recordings start: 2025-12-06T05:46:40.5Z
JOINTS = ("shoulder", "elbow", "wrist")
# RIHS01 type hashes as a ROS 2 Jazzy system reports them (`ros2 topic info -v`)
TYPE_HASHES = {
    "trajectory_msgs/msg/JointTrajectory": (
        "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e"
    ),
    "sensor_msgs/msg/JointState": (
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    ),
}
# control_msgs/action/FollowJointTrajectory's goal fields (control_msgs 4, Humble and later)
GOAL_FIELDS = {
    "trajectory",
    "multi_dof_trajectory",
    "path_tolerance",
    "component_path_tolerance",
    "goal_tolerance",
    "component_goal_tolerance",
    "goal_time_tolerance",
}


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _record(folder, topic, msgtype, make, n=201, dt_ns=10_000_000):
    """A rosbag2 folder (MCAP storage) written by rosbags; returns its .mcap file."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = _typestore()
    T = ts.types
    with Writer(folder, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection(topic, msgtype, typestore=ts)
        for i in range(n):
            ns = S_NS + i * dt_ns
            sec, nanosec = divmod(ns, 10**9)
            stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
            msg = make(T, T["std_msgs/msg/Header"], stamp, i / (n - 1))
            w.write(conn, ns, ts.serialize_cdr(msg, msgtype))
    return folder / f"{folder.name}.mcap"


def _min_jerk(s: float) -> float:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _joint_state(T, header, stamp, s):
    q = np.array([0.1, -0.4, 0.8]) + _min_jerk(s) * np.array([0.6, 0.5, -0.3])
    return T["sensor_msgs/msg/JointState"](
        header=header(stamp=stamp, frame_id=""),
        name=list(JOINTS),
        position=q,
        velocity=np.empty(0),
        effort=np.empty(0),
    )


def _pose(T, header, stamp, s):
    m = _min_jerk(s)
    p = T["geometry_msgs/msg/Point"](x=0.4 + 0.1 * m, y=-0.1 + 0.2 * m, z=0.3 - 0.1 * m)
    th = 0.5 * m  # about z
    q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))
    pose = T["geometry_msgs/msg/Pose"](position=p, orientation=q)
    return T["geometry_msgs/msg/PoseStamped"](
        header=header(stamp=stamp, frame_id="base_link"), pose=pose
    )


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    """A library of ``reach`` (joints) and ``pose`` (Cartesian), learned from rosbags' files."""
    tmp = tmp_path_factory.mktemp("ros")
    joints = _record(tmp / "joints", "/joint_states", "sensor_msgs/msg/JointState", _joint_state)
    poses = _record(tmp / "poses", "/ee_pose", "geometry_msgs/msg/PoseStamped", _pose)
    path = tmp / "lib.h5"
    for f, name in ((joints, "reach"), (poses, "pose")):
        r = run("learn", "--library", path, f, "--name", name)
        assert r.exit_code == 0, r.stderr
    return path


def _rollout(lib, *args):
    r = run("rollout", "--library", lib, *args)
    assert r.exit_code == 0, r.stderr
    return r


def _reference(lib, tmp_path, name="reach"):
    """The rollout as CSV (shortest round-trip floats): t and, per joint, x, v, a."""
    out = tmp_path / "ref.csv"
    _rollout(lib, name, "-o", out)
    table = np.genfromtxt(out, delimiter=",", names=True)
    return table


def _messages(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header, summary = reader.get_header(), reader.get_summary()
        msgs = [(ch, m, d) for _, ch, m, d in reader.iter_decoded_messages()]
    return header, summary, msgs


def test_joint_trajectory_reads_back_with_mcap_ros2(lib, tmp_path):
    ref = _reference(lib, tmp_path)
    out = tmp_path / "traj.mcap"
    _rollout(lib, "reach", "-o", out, "--message", "joint-trajectory", "--max-points", 100000)
    header, summary, msgs = _messages(out)
    assert len(msgs) == 1
    ch, m, traj = msgs[0]
    assert (header.profile, ch.topic, ch.message_encoding) == (
        "ros2",
        "/dmpctl/joint_trajectory",
        "cdr",
    )
    assert summary.schemas[ch.schema_id].name == "trajectory_msgs/msg/JointTrajectory"
    assert summary.schemas[ch.schema_id].encoding == "ros2msg"
    assert list(traj.joint_names) == list(JOINTS)
    assert len(traj.points) == ref.shape[0]
    # default start: when the demonstration was recorded (its first sample)
    assert (traj.header.stamp.sec, traj.header.stamp.nanosec) == divmod(S_NS, 10**9)
    assert m.log_time == m.publish_time == S_NS
    assert traj.header.frame_id == ""  # JointState recordings name no frame
    for k, p in enumerate(traj.points):
        ns = round(ref["t"][k] * 1e9)
        assert (p.time_from_start.sec, p.time_from_start.nanosec) == divmod(ns, 10**9)
        assert list(p.positions) == [ref[j][k] for j in JOINTS]
        assert list(p.velocities) == [ref[f"{j}_vel"][k] for j in JOINTS]
        assert list(p.accelerations) == [ref[f"{j}_acc"][k] for j in JOINTS]
        assert list(p.effort) == []


def test_joint_trajectory_is_decimated_keeping_first_and_last(lib, tmp_path):
    ref = _reference(lib, tmp_path)
    out = tmp_path / "traj.mcap"
    _rollout(lib, "reach", "-o", out, "--message", "joint-trajectory", "--max-points", 7)
    ((_, _, traj),) = _messages(out)[2]
    keep = np.round(np.linspace(0, ref.shape[0] - 1, 7)).astype(int)
    assert keep[0] == 0 and keep[-1] == ref.shape[0] - 1
    got = [p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in traj.points]
    assert got == [round(ref["t"][i] * 1e9) for i in keep]
    assert [list(p.positions) for p in traj.points] == [[ref[j][i] for j in JOINTS] for i in keep]


def test_the_help_states_the_default_points():
    from dmpctl.cli.ros_options import MAX_POINTS_DEFAULT
    from dmpctl.io.jointtraj import DEFAULT_MAX_POINTS

    assert MAX_POINTS_DEFAULT == DEFAULT_MAX_POINTS


@pytest.mark.parametrize("n", [1, 2, 3, 10, 99, 100, 101, 250, 1001])
@pytest.mark.parametrize("most", [2, 3, 7, 100])
def test_decimation_keeps_first_and_last_evenly(n, most):
    idx = decimated(n, most)
    assert idx[0] == 0 and idx[-1] == n - 1
    assert len(idx) == min(n, most)
    gaps = np.diff(idx)
    assert (gaps > 0).all()
    if len(gaps):
        assert gaps.max() - gaps.min() <= 1  # evenly spread


def _as_message(ts, msgtype, value, where="goal"):
    """Build a rosbags message from YAML data as ``ros2``'s set_message_fields does:
    unknown fields fail, a float64 list takes floats only (rosidl setters refuse ints)."""
    from rosbags.typesys.store import Nodetype

    cls = ts.types[msgtype]
    fields = dict(ts.fielddefs[msgtype][1])
    assert set(value) <= set(fields), f"{where}: unknown fields {set(value) - set(fields)}"
    kw = {}
    for name, (node, detail) in fields.items():
        if name not in value:
            continue
        v = value[name]
        if node == Nodetype.NAME:
            kw[name] = _as_message(ts, detail, v, f"{where}.{name}")
        elif node == Nodetype.BASE:
            typ = detail[0]
            want = str if typ == "string" else float if typ.startswith("float") else int
            assert type(v) is want, f"{where}.{name}: {v!r} is not a {want.__name__}"
            kw[name] = v
        else:  # a sequence
            (inner, inner_detail), _ = detail
            assert isinstance(v, list), f"{where}.{name} is not a list"
            if inner == Nodetype.BASE and inner_detail[0].startswith("float"):
                assert all(type(x) is float for x in v), f"{where}.{name}: not all floats"
                kw[name] = np.array(v, dtype=float)
            elif inner == Nodetype.BASE:
                kw[name] = list(v)
            else:
                kw[name] = [_as_message(ts, inner_detail, x, f"{where}.{name}[]") for x in v]
    return cls(**{**_defaults(ts, msgtype), **kw})


def _defaults(ts, msgtype):
    """Zero values of every field (what a missing YAML field is left as)."""
    from rosbags.typesys.store import Nodetype

    out = {}
    for name, (node, detail) in ts.fielddefs[msgtype][1]:
        if node == Nodetype.NAME:
            out[name] = ts.types[detail](**_defaults(ts, detail))
        elif node == Nodetype.BASE:
            out[name] = "" if detail[0] == "string" else 0
        else:
            inner = detail[0]
            is_float = inner[0] == Nodetype.BASE and inner[1][0].startswith("float")
            out[name] = np.empty(0) if is_float else []
    return out


def test_goal_yaml_parses_back_field_by_field(lib, tmp_path):
    ref = _reference(lib, tmp_path)
    out = tmp_path / "goal.yaml"
    r = _rollout(lib, "reach", "-o", out)
    assert r.stdout == ""
    goal = yaml.safe_load(out.read_text())
    assert set(goal) <= GOAL_FIELDS
    assert goal["path_tolerance"] == [] and goal["goal_tolerance"] == []
    assert goal["goal_time_tolerance"] == {"sec": 0, "nanosec": 0}
    traj = goal["trajectory"]
    # stamp 0: the controller starts the trajectory when it receives it
    assert traj["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert traj["joint_names"] == list(JOINTS)
    keep = np.round(np.linspace(0, ref.shape[0] - 1, 100)).astype(int)
    assert len(traj["points"]) == 100 and ref.shape[0] > 100
    for p, i in zip(traj["points"], keep, strict=True):
        assert set(p) == {"positions", "velocities", "accelerations", "time_from_start"}
        sec, nanosec = divmod(round(ref["t"][i] * 1e9), 10**9)
        assert p["time_from_start"] == {"sec": sec, "nanosec": nanosec}
        assert type(p["time_from_start"]["sec"]) is int
        assert p["positions"] == [ref[j][i] for j in JOINTS]
        assert p["velocities"] == [ref[f"{j}_vel"][i] for j in JOINTS]
        assert p["accelerations"] == [ref[f"{j}_acc"][i] for j in JOINTS]
    assert traj["points"][-1]["time_from_start"] == dict(
        zip(("sec", "nanosec"), divmod(round(ref["t"][-1] * 1e9), 10**9), strict=True)
    )
    # the trajectory is a valid JointTrajectory for the ROS 2 message rules, CDR-serializable
    ts = _typestore()
    msg = _as_message(ts, "trajectory_msgs/msg/JointTrajectory", traj)
    assert len(ts.serialize_cdr(msg, "trajectory_msgs/msg/JointTrajectory")) > 100


def test_a_goal_too_long_for_one_argument_warns(tmp_path):
    from cli_helpers import REPO

    shipped = REPO / "library" / "primitives.h5"  # arm_reach: 7 joints, 401 samples
    small, large = tmp_path / "small.yaml", tmp_path / "large.yaml"
    r = run("rollout", "--library", shipped, "arm_reach", "-o", small)
    assert r.exit_code == 0 and r.stderr == ""
    assert len(small.read_bytes()) < 131072
    r = run("rollout", "--library", shipped, "arm_reach", "-o", large, "--max-points", 400)
    size = len(large.read_bytes())
    assert r.exit_code == 0 and size >= 131072
    assert r.stderr == (
        f"Warning: the goal is {size} bytes, more than Linux takes in one command-line "
        'argument (131071): ros2 action send_goal ... "$(cat FILE)" fails (\'Argument list too '
        "long'); fewer points make it fit\n"
    )


def test_goal_yaml_frame_stamp_and_points(lib, tmp_path):
    out = tmp_path / "goal.yml"
    _rollout(
        lib, "reach", "-o", out, "--frame", "base", "--stamp", "1800000000.25", "--max-points", 2
    )
    traj = yaml.safe_load(out.read_text())["trajectory"]
    assert traj["header"] == {
        "stamp": {"sec": 1800000000, "nanosec": 250000000},
        "frame_id": "base",
    }
    assert len(traj["points"]) == 2
    assert traj["points"][0]["time_from_start"] == {"sec": 0, "nanosec": 0}


def _first(path):
    _, summary, msgs = _messages(path)
    ch, m, d = msgs[0]
    return ch, m, d, msgs


@pytest.mark.parametrize(
    "stamp, ns",
    [
        ("1700000000", 1_700_000_000 * 10**9),
        ("1700000000.000000001", 1_700_000_000 * 10**9 + 1),
        ("2026-12-18T12:00:00Z", 1_797_595_200 * 10**9),
        ("2026-12-18T12:00:00.123456789Z", 1_797_595_200_123_456_789),
        ("2026-12-18T13:00:00+01:00", 1_797_595_200 * 10**9),
        ("2026-12-18 12:00:00.5", 1_797_595_200_500_000_000),  # no zone: UTC
        ("0", 0),
    ],
)
def test_stamps_in_the_mcap_output(lib, tmp_path, stamp, ns):
    out = tmp_path / "js.mcap"
    _rollout(lib, "reach", "-o", out, "--stamp", stamp)
    ch, m, js, msgs = _first(out)
    assert (js.header.stamp.sec, js.header.stamp.nanosec) == divmod(ns, 10**9)
    assert m.log_time == ns
    last = msgs[-1]
    t_end = last[2].header.stamp.sec * 10**9 + last[2].header.stamp.nanosec
    assert t_end == last[1].log_time > ns


def test_stamp_now(lib, tmp_path):
    out = tmp_path / "js.mcap"
    before = time.time_ns()
    _rollout(lib, "reach", "-o", out, "--stamp", "now", "--message", "joint-trajectory")
    after = time.time_ns()
    _, m, traj, _ = _first(out)
    assert before <= m.log_time <= after
    assert traj.header.stamp.sec * 10**9 + traj.header.stamp.nanosec == m.log_time


def test_pose_output_defaults_to_the_recorded_frame_and_start(lib, tmp_path):
    out = tmp_path / "pose.mcap"
    _rollout(lib, "pose", "-o", out)
    ch, m, pose, msgs = _first(out)
    assert ch.topic == "/dmpctl/pose"
    assert [d.header.frame_id for _, _, d in msgs] == ["base_link"] * len(msgs)
    assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == divmod(S_NS, 10**9)
    assert m.log_time == S_NS


def test_pose_output_takes_topic_frame_and_stamp(lib, tmp_path):
    out = tmp_path / "pose.mcap"
    _rollout(
        lib,
        "pose",
        "-o",
        out,
        "--topic",
        "arm/target_pose",
        "--frame",
        "world",
        "--stamp",
        "2026-01-01T00:00:00Z",
    )
    ch, m, pose, msgs = _first(out)
    assert ch.topic == "/arm/target_pose"
    assert {d.header.frame_id for _, _, d in msgs} == {"world"}
    assert m.log_time == 1_767_225_600 * 10**9
    q = pose.pose.orientation
    assert math.isclose(q.w**2 + q.x**2 + q.y**2 + q.z**2, 1.0, rel_tol=1e-9)


def test_topic_and_frame_options(lib, tmp_path):
    out = tmp_path / "js.mcap"
    _rollout(lib, "reach", "-o", out, "--topic", "/arm/joint_states", "--frame", "base")
    ch, _, js, msgs = _first(out)
    assert ch.topic == "/arm/joint_states"
    assert {d.header.frame_id for _, _, d in msgs} == {"base"}
    assert list(js.name) == list(JOINTS)


@pytest.mark.parametrize("message", ["joint-state", "joint-trajectory"])
def test_channel_metadata_as_rosbag2_writes_it(lib, tmp_path, message):
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability, QosHistory, QosReliability

    out = tmp_path / "out.mcap"
    _rollout(lib, "reach", "-o", out, "--message", message)
    header, summary, msgs = _messages(out)
    (ch,) = summary.channels.values()
    schema = summary.schemas[ch.schema_id]
    assert header.profile == "ros2" and schema.encoding == "ros2msg"
    assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
    assert ch.metadata["topic_type_hash"] == TYPE_HASHES[schema.name]
    (qos,) = yaml.safe_load(ch.metadata["offered_qos_profiles"])
    assert (qos["reliability"], qos["durability"], qos["history"], qos["depth"]) == (1, 2, 1, 10)
    # rosbags (a rosbag2 reader) understands the QoS, the schema and the messages
    with AnyReader([Path(out)]) as reader:
        (conn,) = reader.connections
        (q,) = conn.ext.offered_qos_profiles
        assert q.reliability == QosReliability.RELIABLE and q.durability == QosDurability.VOLATILE
        assert q.history == QosHistory.KEEP_LAST and q.depth == 10
        read = [reader.deserialize(raw, conn.msgtype) for _, _, raw in reader.messages()]
    assert len(read) == len(msgs)


def test_learn_records_frame_and_start(lib):
    from dmpctl.storage import Library

    (src,) = Library(lib).get("pose").meta["provenance"]["sources"]
    assert src["frame_id"] == "base_link"
    assert src["start"] == {"sec": S_NS // 10**9, "nanosec": S_NS % 10**9}
    (src,) = Library(lib).get("reach").meta["provenance"]["sources"]
    assert "frame_id" not in src and src["start"]["sec"] == S_NS // 10**9


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--stamp", "yesterday"],
            "--stamp 'yesterday': not seconds since the epoch, an ISO 8601 time or 'now'",
        ),
        (["--stamp", "nan"], "--stamp 'nan': not a finite number of seconds"),
        (
            ["--stamp", "-1"],
            "--stamp '-1': a ROS 2 stamp is between 1970-01-01T00:00:00Z and 2038-01-19T03:14:08Z",
        ),
        (
            ["--stamp", "2040-01-01"],
            "--stamp '2040-01-01': a ROS 2 stamp is between 1970-01-01T00:00:00Z and "
            "2038-01-19T03:14:08Z",
        ),
        (
            ["--stamp", "2026-01-01T00:00:00.1234567891Z"],
            "--stamp '2026-01-01T00:00:00.1234567891Z': more than 9 digits of a second",
        ),
        (["--frame", "/base"], "--frame '/base': a frame id does not start with '/' (tf2)"),
        (
            ["--topic", "/arm//cmd"],
            "--topic must be a ROS 2 name (tokens of letters, digits and _, not starting with a "
            "digit, separated by /), got '/arm//cmd'",
        ),
        (
            ["--max-points", "1", "--message", "joint-trajectory"],
            "--max-points must be at least 2, got 1",
        ),
        (
            ["--max-points", "5"],
            "--max-points applies to --message joint-trajectory or .yaml output",
        ),
    ],
)
def test_bad_options_are_refused_and_write_nothing(lib, tmp_path, args, message):
    out = tmp_path / "out.mcap"
    r = run("rollout", "--library", lib, "reach", "-o", out, *args)
    assert (r.exit_code, r.stderr) == (2, f"Error: {message}\n")
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args, message",
    [
        (["reach", "-o", "x.csv", "--topic", "/a"], "--topic applies to .mcap output (-o)"),
        (["reach", "--json", "--stamp", "now"], "--stamp applies to .mcap and .yaml output (-o)"),
        (
            ["reach", "-o", "g.yaml", "--message", "joint-trajectory"],
            "--message applies to .mcap output (-o)",
        ),
        (
            ["pose", "-o", "p.mcap", "--message", "joint-trajectory"],
            "--message is for joint trajectories; a pose goes to .mcap (PoseStamped)",
        ),
        (
            ["pose", "-o", "p.yaml"],
            "a .yaml goal (FollowJointTrajectory) is for joint trajectories; a pose goes to .mcap "
            "(PoseStamped)",
        ),
    ],
)
def test_options_that_do_not_apply_are_refused(lib, tmp_path, args, message):
    args = [tmp_path / a if a.endswith((".csv", ".mcap", ".yaml")) else a for a in args]
    r = run("rollout", "--library", lib, *args)
    assert (r.exit_code, r.stderr) == (2, f"Error: {message}\n")
    assert list(tmp_path.iterdir()) == []


def test_compose_writes_a_joint_trajectory_and_a_goal(lib, tmp_path):
    task = tmp_path / "task.toml"
    task.write_text(
        '[[step]]\nprimitive = "reach"\n\n[[step]]\nprimitive = "reach"\ngoal = [0.1, -0.4, 0.8]\n'
    )
    csv, mcap, goal = tmp_path / "c.csv", tmp_path / "c.mcap", tmp_path / "c.yaml"
    for out, extra in (
        (csv, []),
        (mcap, ["--message", "joint-trajectory", "--max-points", 10**6]),
        (goal, ["--max-points", 20]),
    ):
        r = run("compose", "--library", lib, task, "-o", out, *extra)
        assert r.exit_code == 0, r.stderr
    ref = np.genfromtxt(csv, delimiter=",", names=True)
    ((_, m, traj),) = _messages(mcap)[2]
    assert m.log_time == S_NS  # the first step's recording
    assert len(traj.points) == ref.shape[0]
    assert [list(p.positions) for p in traj.points[::50]] == [
        [ref[j][i] for j in JOINTS] for i in range(0, ref.shape[0], 50)
    ]
    points = yaml.safe_load(goal.read_text())["trajectory"]["points"]
    assert len(points) == 20
    assert points[-1]["positions"] == [ref[j][-1] for j in JOINTS]


def test_compose_refuses_a_goal_of_a_pose_task(lib, tmp_path):
    task = tmp_path / "pose.toml"
    task.write_text('[[step]]\nprimitive = "pose"\n')
    for out in (tmp_path / "p.yaml", tmp_path / "p.mcap"):
        extra = ["--message", "joint-trajectory"] if out.suffix == ".mcap" else []
        r = run("compose", "--library", lib, task, "-o", out, *extra)
        assert (r.exit_code, r.stderr) == (
            2,
            "Error: a pose task's trajectory is not a joint trajectory: write it as .csv\n",
        )
        assert not out.exists()
