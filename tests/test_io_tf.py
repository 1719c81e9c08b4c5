"""TF trees (tf2_msgs/TFMessage in bags and MCAP, foxglove FrameTransform(s)) -> frame poses,
checked against the pose composed here with pytransform3d's TransformManager."""

from __future__ import annotations

import numpy as np
import pytest
from bag_helpers import T0, TF, S, tf_message, typestore, write_bag
from mcap_helpers import exact

from dmpctl.errors import DataError, UsageError
from dmpctl.io import inspect_file, read_demos

SLOW_NS = T0 + 50_000_000 * np.arange(41)  # world -> odom at 20 Hz, 2 s
FAST_NS = T0 + 10_000_000 * np.arange(201)  # base -> arm at 100 Hz (its stamps include SLOW's)
#: static links: (parent, child, x y z qw qx qy qz)
STATIC = [
    ("odom", "base", (0.0, 0.0, 0.1, np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4))),
    ("arm", "tool", (0.0, 0.0, 0.15, np.cos(np.pi / 12), np.sin(np.pi / 12), 0.0, 0.0)),
    ("base", "camera", (0.1, 0.05, 0.4, 1.0, 0.0, 0.0, 0.0)),
    ("map", "marker", (1.0, 2.0, 0.0, 1.0, 0.0, 0.0, 0.0)),  # a tree of its own
]


def _pq(p, axis, angle) -> np.ndarray:
    from pytransform3d.rotations import quaternion_from_axis_angle

    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([p, quaternion_from_axis_angle([*axis, angle])])


def world_odom(t: float) -> np.ndarray:
    return _pq([0.5 * t, 0.1 * np.sin(t), 0.0], [0, 0, 1], 0.3 * t)


def base_arm(t: float) -> np.ndarray:
    return _pq([0.2, 0.0, 0.3 + 0.05 * t], [1, 1, 0], 0.5 * np.sin(2 * t))


DYNAMIC = {("world", "odom"): (SLOW_NS, world_odom), ("base", "arm"): (FAST_NS, base_arm)}


def tree_messages(ts):
    """/tf_static once, /tf with each dynamic link in messages of its own rate."""
    static = [(p, c, T0, pq) for p, c, pq in STATIC]
    msgs = [("/tf_static", TF, T0, tf_message(ts, static))]
    for (parent, child), (stamps, f) in DYNAMIC.items():
        for ns in stamps:
            pq = f((ns - T0) / S)
            msgs.append(("/tf", TF, int(ns), tf_message(ts, [(parent, child, int(ns), pq)])))
    return sorted(msgs, key=lambda m: m[2])


@pytest.fixture(scope="module")
def tree_bag(tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp("tf") / "tree", tree_messages(typestore()))


def _link_at(stamps, f, ns: int) -> np.ndarray:
    """A dynamic link at ``ns``: translation linear, rotation slerp between its samples."""
    from pytransform3d.rotations import quaternion_slerp

    k = min(int(np.searchsorted(stamps, ns, side="right")) - 1, stamps.size - 2)
    a, b = f((stamps[k] - T0) / S), f((stamps[k + 1] - T0) / S)
    u = (ns - stamps[k]) / (stamps[k + 1] - stamps[k])
    q = quaternion_slerp(a[3:], b[3:], u, shortest_path=True)
    return np.concatenate([(1 - u) * a[:3] + u * b[:3], q])


def expected_poses(frame: str, base: str, times_ns) -> np.ndarray:
    """base_T_frame at each time, composed by pytransform3d's TransformManager."""
    from pytransform3d.transform_manager import TransformManager
    from pytransform3d.transformations import pq_from_transform, transform_from_pq

    out = []
    for ns in times_ns:
        tm = TransformManager()
        for parent, child, pq in STATIC:
            tm.add_transform(child, parent, transform_from_pq(np.asarray(pq)))
        for (parent, child), (stamps, f) in DYNAMIC.items():
            tm.add_transform(child, parent, transform_from_pq(_link_at(stamps, f, int(ns))))
        out.append(pq_from_transform(tm.get_transform(frame, base)))
    return np.array(out)


def assert_poses(y: np.ndarray, want: np.ndarray) -> None:
    """Positions within 1e-6 m, orientations within 1e-6 rad."""
    np.testing.assert_allclose(y[:, :3], want[:, :3], rtol=0, atol=1e-6)
    dots = np.abs(np.sum(y[:, 3:] * want[:, 3:], axis=1))
    angle = 2 * np.arccos(np.clip(dots, -1, 1))
    assert angle.max() < 1e-6


def test_the_pose_of_a_frame_on_the_slowest_links_stamps(tree_bag):
    (d,) = read_demos(tree_bag, frame="tool", base="world")
    assert d.names == ("x", "y", "z", "qw", "qx", "qy", "qz") and d.meta["kind"] == "pose"
    assert d.n_steps == 41 and d.meta["t0_ns"] == T0
    np.testing.assert_array_equal(d.t, (SLOW_NS - T0) / 1e9)
    assert_poses(d.y, expected_poses("tool", "world", SLOW_NS))
    assert d.meta["tf_chain"] == ["world -> odom", "odom -> base", "base -> arm", "arm -> tool"]
    assert d.meta["time_base"] == "world -> odom" and d.meta["topic"] == "/tf,/tf_static"


def test_dt_samples_between_the_transforms_interpolated(tree_bag):
    (d,) = read_demos(tree_bag, frame="tool", base="world", dt=0.025)
    grid = T0 + 25_000_000 * np.arange(81)
    np.testing.assert_array_equal(d.t, (grid - T0) / 1e9)
    assert_poses(d.y, expected_poses("tool", "world", grid))
    assert d.meta["time_base"] == "dt 0.025 s"


def test_a_chain_through_a_common_ancestor_and_against_the_links(tree_bag):
    # camera -> base -> arm -> tool: walked up from the camera, down to the tool
    (d,) = read_demos(tree_bag, frame="camera", base="tool")
    np.testing.assert_array_equal(d.t, (FAST_NS - T0) / 1e9)  # the only moving link
    assert_poses(d.y, expected_poses("camera", "tool", FAST_NS))
    assert d.meta["time_base"] == "base -> arm"


def test_the_default_base_is_the_root_of_the_tree(tree_bag):
    (d,) = read_demos(tree_bag, frame="/arm")  # tf2's leading slash is dropped
    assert d.meta["base"] == "world"
    assert_poses(d.y, expected_poses("arm", "world", SLOW_NS))


def test_a_broken_chain_lists_the_frames(tree_bag):
    frames = "arm, base, camera, map, marker, odom, tool, world"
    with pytest.raises(
        DataError, match=exact(f"{tree_bag}: no path from world to marker; frames: {frames}")
    ):
        read_demos(tree_bag, frame="marker", base="world")
    with pytest.raises(
        DataError, match=exact(f"{tree_bag}: no path from world to tcp; frames: {frames}")
    ):
        read_demos(tree_bag, frame="tcp", base="world")
    with pytest.raises(DataError, match=exact(f"{tree_bag}: no frame tcp; frames: {frames}")):
        read_demos(tree_bag, frame="tcp")


def test_a_static_chain_and_bad_requests(tree_bag):
    with pytest.raises(
        DataError,
        match=exact(
            f"{tree_bag}:map->marker: nothing moves: every link from map to marker is static"
        ),
    ):
        read_demos(tree_bag, frame="marker", base="map")
    with pytest.raises(UsageError, match="^base goes with frame"):
        read_demos(tree_bag, base="world")
    with pytest.raises(
        DataError,
        match=r": no topic of a readable type .* \(a TF tree: read a frame's pose with frame "
        r"and base\); topics: /tf \(tf2_msgs/msg/TFMessage\), /tf_static",
    ):
        read_demos(tree_bag)


def test_a_frame_with_two_parents_is_refused(tmp_path):
    ts = typestore()
    pq = (0, 0, 0, 1.0, 0, 0, 0)
    msgs = [
        ("/tf", TF, T0 + k, tf_message(ts, [("a", "c", T0 + k, pq), ("b", "c", T0 + k, pq)]))
        for k in range(3)
    ]
    bag = write_bag(tmp_path / "two", msgs)
    with pytest.raises(DataError, match=exact(f"{bag}: TF frame 'c' has two parents, 'a' and 'b'")):
        read_demos(bag, frame="c")


def test_inspect_prints_the_tree(tree_bag):
    info = inspect_file(tree_bag)
    got = {(lk["parent"], lk["child"]): lk for lk in info["tf"]}
    assert set(got) == {("world", "odom"), ("base", "arm"), *((p, c) for p, c, _ in STATIC)}
    assert got[("world", "odom")]["static"] is False
    assert got[("world", "odom")]["rate_hz"] == pytest.approx(20.0)
    assert got[("base", "arm")]["rate_hz"] == pytest.approx(100.0)
    assert got[("odom", "base")] == {
        "parent": "odom",
        "child": "base",
        "static": True,
        "transforms": 1,
        "rate_hz": None,
        "topic": "/tf_static",
    }
    # parents before children
    order = [lk["child"] for lk in info["tf"]]
    assert order.index("odom") < order.index("base") < order.index("arm") < order.index("tool")


# --- the same tree in MCAP files, written by mcap-ros2-support and mcap-protobuf-support ---


def _ros2_tf_mcap(path) -> str:
    from mcap_ros2.writer import Writer

    text = typestore().generate_msgdef(TF, ros_version=2)[0]

    def transform(parent, child, ns, pq):
        return {
            "header": {"stamp": {"sec": ns // S, "nanosec": ns % S}, "frame_id": parent},
            "child_frame_id": child,
            "transform": {
                "translation": {"x": pq[0], "y": pq[1], "z": pq[2]},
                "rotation": {"x": pq[4], "y": pq[5], "z": pq[6], "w": pq[3]},
            },
        }

    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef(TF, text)
        static = {"transforms": [transform(p, c, T0, pq) for p, c, pq in STATIC]}
        w.write_message("/tf_static", schema, static, log_time=T0, publish_time=T0)
        for ns in FAST_NS:
            items = [transform("base", "arm", int(ns), base_arm((ns - T0) / S))]
            if ns in SLOW_NS:
                items.append(transform("world", "odom", int(ns), world_odom((ns - T0) / S)))
            ns = int(ns)
            w.write_message("/tf", schema, {"transforms": items}, log_time=ns, publish_time=ns)
        w.finish()
    return str(path)


def _foxglove_tf_mcap(path) -> str:
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from mcap_protobuf.writer import Writer

    def fill(m, parent, child, ns, pq):
        m.parent_frame_id, m.child_frame_id = parent, child
        m.timestamp.seconds, m.timestamp.nanos = divmod(int(ns), S)
        m.translation.x, m.translation.y, m.translation.z = (float(v) for v in pq[:3])
        m.rotation.w, m.rotation.x, m.rotation.y, m.rotation.z = (float(v) for v in pq[3:])
        return m

    with open(path, "wb") as f:
        w = Writer(f)
        for p, c, pq in STATIC:  # one FrameTransform a message on the static topic
            w.write_message("/tf_static", fill(FrameTransform(), p, c, T0, pq), T0, T0)
        for ns in FAST_NS:
            m = FrameTransforms()
            fill(m.transforms.add(), "base", "arm", ns, base_arm((ns - T0) / S))
            if ns in SLOW_NS:
                fill(m.transforms.add(), "world", "odom", ns, world_odom((ns - T0) / S))
            w.write_message("/tf", m, int(ns), int(ns))
        w.finish()
    return str(path)


@pytest.mark.parametrize("writer", [_ros2_tf_mcap, _foxglove_tf_mcap])
def test_tf_in_mcap_files(tmp_path, writer):
    path = writer(tmp_path / "tf.mcap")
    (d,) = read_demos(path, frame="tool", base="world")
    np.testing.assert_array_equal(d.t, (SLOW_NS - T0) / 1e9)
    assert_poses(d.y, expected_poses("tool", "world", SLOW_NS))
    assert d.meta["format"] == "mcap"
    info = inspect_file(path)
    assert len(info["tf"]) == 6 and all(t["kind"] == "tf" for t in info["topics"])


def test_poses_in_frame_is_a_pose_source(tmp_path):
    from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
    from mcap_protobuf.writer import Writer

    path = tmp_path / "poses.mcap"
    want = np.array([world_odom(t) for t in (SLOW_NS - T0) / S])
    with open(path, "wb") as f:
        w = Writer(f)
        for ns, pq in zip(SLOW_NS, want, strict=True):
            m = PosesInFrame(frame_id="world")
            m.timestamp.seconds, m.timestamp.nanos = divmod(int(ns), S)
            pose = m.poses.add()
            pose.position.x, pose.position.y, pose.position.z = (float(v) for v in pq[:3])
            o = pose.orientation
            o.w, o.x, o.y, o.z = (float(v) for v in pq[3:])
            w.write_message("/ee", m, int(ns), int(ns))
        m = PosesInFrame(frame_id="world")
        m.poses.add(), m.poses.add()
        w.write_message("/two", m, T0, T0)
        w.finish()
    (d,) = read_demos(path, topic="/ee")
    np.testing.assert_array_equal(d.y, want)
    assert d.meta["kind"] == "pose" and d.meta["message_type"] == "foxglove.PosesInFrame"
    with pytest.raises(DataError, match=r"not a pose \(ValueError: holds 2 poses; a pose"):
        read_demos(path, topic="/two")


def test_tf_in_a_ros1_bag(tmp_path):
    from bag_helpers import write_ros1_bag

    bag = write_ros1_bag(tmp_path / "tree.bag", tree_messages(typestore(ros1=True)))
    (d,) = read_demos(bag, frame="tool", base="world")
    assert_poses(d.y, expected_poses("tool", "world", SLOW_NS))
    assert d.meta["format"] == "rosbag1"


def test_tf_as_json(tmp_path):
    """JSON TFMessage (/tf) and foxglove.FrameTransform (/tf_static) in one MCAP file."""
    from mcap_helpers import raw_file

    def ros(parent, child, ns, pq):
        return {
            "header": {"stamp": {"sec": int(ns) // S, "nanosec": int(ns) % S}, "frame_id": parent},
            "child_frame_id": child,
            "transform": {
                "translation": dict(zip("xyz", map(float, pq[:3]), strict=True)),
                "rotation": dict(zip("wxyz", map(float, pq[3:]), strict=True)),
            },
        }

    def fox(parent, child, ns, pq):
        return {
            "timestamp": {"sec": int(ns) // S, "nsec": int(ns) % S},
            "parent_frame_id": parent,
            "child_frame_id": child,
            "translation": dict(zip("xyz", map(float, pq[:3]), strict=True)),
            "rotation": dict(zip("wxyz", map(float, pq[3:]), strict=True)),
        }

    import json

    msgs = [(1, T0, json.dumps(fox(p, c, T0, pq)).encode()) for p, c, pq in STATIC]
    for ns in FAST_NS:
        items = [ros("base", "arm", ns, base_arm((ns - T0) / S))]
        if ns in SLOW_NS:
            items.append(ros("world", "odom", ns, world_odom((ns - T0) / S)))
        msgs.append((0, int(ns), json.dumps({"transforms": items}).encode()))
    channels = [
        ("/tf", TF, "jsonschema", "json", b"{}"),
        ("/tf_static", "foxglove.FrameTransform", "jsonschema", "json", b"{}"),
    ]
    path = raw_file(tmp_path / "tf.mcap", channels, msgs)
    (d,) = read_demos(path, frame="tool", base="world")
    assert_poses(d.y, expected_poses("tool", "world", SLOW_NS))


def test_a_nan_transform_names_its_message(tmp_path):
    ts = typestore()
    good, bad = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (np.nan, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    msgs = [
        (
            "/tf",
            TF,
            T0 + k * 10**7,
            tf_message(ts, [("a", "c", T0 + k * 10**7, bad if k == 2 else good)]),
        )
        for k in range(5)
    ]
    bag = write_bag(tmp_path / "nan", msgs)
    with pytest.raises(
        DataError,
        match=exact(
            f"{bag}:/tf: message at t = 0.020 s (log time 1700000000.020000000): "
            "transform a -> c: a value is NaN or inf"
        ),
    ):
        read_demos(bag, frame="c")


def test_the_bulk_cdr_decoder_and_the_type_stores_agree(tree_bag, monkeypatch):
    import dmpctl.io.msgdecode as md
    import dmpctl.io.tf as tf

    calls = []
    bulk = tf.tf_transforms
    monkeypatch.setattr(tf, "tf_transforms", lambda d: calls.append(1) or bulk(d))
    (fast,) = read_demos(tree_bag, frame="tool", base="world")
    assert len(calls) == len(SLOW_NS) + len(FAST_NS) + 1  # every message, /tf_static too
    monkeypatch.setattr(md, "is_standard_definition", lambda kind, text: False)
    (slow,) = read_demos(tree_bag, frame="tool", base="world")
    np.testing.assert_array_equal(fast.y, slow.y)
    np.testing.assert_array_equal(fast.t, slow.t)


def _tree_without(drop_fast=(), drop_slow=()) -> list:
    """The tree's messages with the transforms of the links at these stamps left out."""
    ts = typestore()
    static = [(p, c, T0, pq) for p, c, pq in STATIC]
    msgs = [("/tf_static", TF, T0, tf_message(ts, static))]
    drop = {("world", "odom"): set(drop_slow), ("base", "arm"): set(drop_fast)}
    for (parent, child), (stamps, f) in DYNAMIC.items():
        for ns in (int(n) for n in stamps if int(n) not in drop[parent, child]):
            pq = f((ns - T0) / S)
            msgs.append(("/tf", TF, ns, tf_message(ts, [(parent, child, ns, pq)])))
    return sorted(msgs, key=lambda m: m[2])


def test_a_gap_in_a_fast_link_is_an_error_not_an_interpolation(tmp_path):
    # base -> arm silent from 0.50 s to 1.00 s while world -> odom (the time base) goes on
    gap = {int(ns) for ns in FAST_NS if 0.5 < (ns - T0) / S < 1.0}
    bag = write_bag(tmp_path / "gap", _tree_without(gap))
    want = (
        f"{bag}:world->tool: TF link base -> arm has no samples from t = 0.500 s to "
        "t = 1.000 s, where the chain's time base has"
    )
    with pytest.raises(DataError, match=exact(want)):
        read_demos(bag, frame="tool", base="world")
    with pytest.raises(DataError, match=exact(want)):
        read_demos(bag, frame="tool", base="world", dt=0.025)
    # a few missing transforms (under 5 median intervals) are interpolated as before
    few = {int(FAST_NS[k]) for k in (51, 52, 53)}
    (d,) = read_demos(write_bag(tmp_path / "few", _tree_without(few)), frame="tool", base="world")
    assert d.n_steps == 41


def test_dt_grid_does_not_bridge_a_recording_gap(tmp_path):
    # the whole recording pauses from 0.75 to 1.85 s (over the 1 s split gap): two demos
    pause = {int(ns) for ns in FAST_NS if 0.75 < (ns - T0) / S < 1.85}
    slow = {int(ns) for ns in SLOW_NS if 0.75 < (ns - T0) / S < 1.85}
    bag = write_bag(tmp_path / "pause", _tree_without(pause, slow))
    demos = read_demos(bag, frame="tool", base="world", dt=0.025)
    assert len(demos) == 2
    assert [d.n_steps for d in demos] == [31, 7]  # 0 .. 0.75 s and 1.85 .. 2.0 s at 25 ms
