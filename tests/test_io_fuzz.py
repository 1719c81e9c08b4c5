"""Fuzzing the readers: whatever the bytes, a valid demo or a DataError, nothing else."""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dmpctl.core.demo import Demo
from dmpctl.errors import DataError, DmpctlError
from dmpctl.io import inspect_file, read_demos

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"
FUZZ = settings(
    max_examples=int(__import__("os").environ.get("DMPCTL_FUZZ_EXAMPLES", "150")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def check(data: bytes | str, **kw) -> None:
    """Read ``data``: the demos must be valid, and any error must be a DataError."""
    stream = io.StringIO(data) if isinstance(data, str) else io.BytesIO(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            demos = read_demos(stream, **kw)
        except DataError as e:
            assert isinstance(e, DmpctlError)
            assert "\n" not in str(e), str(e)  # one line
            return
    assert demos
    for d in demos:
        assert isinstance(d, Demo) and d.n_steps >= 5
        assert np.isfinite(d.y).all() and (np.diff(d.t) > 0).all()


def check_inspect(data: bytes, fmt: str) -> None:
    try:
        inspect_file(io.BytesIO(data), fmt=fmt)
    except DataError:
        pass


@FUZZ
@given(st.binary(max_size=2000))
def test_random_bytes(data):
    check(data)
    check(data, fmt="csv")
    check(data, fmt="mcap")


@FUZZ
@given(st.binary(max_size=300))
def test_random_bytes_after_the_mcap_magic(data):
    check(b"\x89MCAP0\r\n" + data)


CELLS = [
    "t",
    "time",
    "x",
    "y",
    "demo",
    "0",
    "1",
    "0.5",
    "-2e-3",
    "1e400",
    "nan",
    "inf",
    "",
    "abc",
    "#",
    '"',
    " ",
    "0x1",
    "1_0",
    "a",
]
SEPS = [",", "\t", ";", ", "]


@st.composite
def csv_text(draw):
    sep = draw(st.sampled_from(SEPS))
    n_cols = draw(st.integers(1, 4))
    lines = []
    for _ in range(draw(st.integers(0, 12))):
        kind = draw(st.integers(0, 9))
        if kind == 0:
            lines.append("# " + draw(st.text(max_size=10)))
        elif kind == 1:
            lines.append(draw(st.text(max_size=20)))
        else:
            width = n_cols + draw(st.sampled_from([0, 0, 0, 1, -1]))
            lines.append(sep.join(draw(st.sampled_from(CELLS)) for _ in range(max(width, 0))))
    newline = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    return newline.join(lines)


@FUZZ
@given(csv_text())
def test_malformed_csv_text(text):
    check(text)
    check("t,x,y\n" + text)


@FUZZ
@given(
    st.lists(
        st.tuples(
            st.floats(allow_nan=True, allow_infinity=True, width=32),
            st.floats(-1e3, 1e3),
        ),
        max_size=12,
    ),
    st.booleans(),
)
def test_numeric_csv_with_bad_times(rows, dedupe):
    text = "t,x\n" + "".join(f"{a!r},{b!r}\n" for a, b in rows)
    check(text, dedupe=dedupe)


def _small_chunks() -> bytes:
    """400 JointState messages in 4 kB chunks: truncation lands between complete chunks."""
    from mcap_ros2.writer import Writer

    from dmpctl.io.writers import JOINT_STATE_MSGDEF

    f = io.BytesIO()
    w = Writer(f, chunk_size=4096)
    schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)
    for k in range(400):
        ns = 10**9 + k * 10**7
        msg = {
            "header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}},
            "name": ["a", "b", "c"],
            "position": [k, -k, 0.5 * k],
        }
        w.write_message("/joint_states", schema, msg, log_time=ns)
    w.finish()
    return f.getvalue()


MCAPS = ["arm_reach_place.mcap", "ee_pose_foxglove.mcap", "pour.mcap", "small_chunks"]


@pytest.fixture(scope="module")
def mcap_bytes():
    files = {name: (SAMPLES / name).read_bytes() for name in MCAPS[:3]}
    files["small_chunks"] = _small_chunks()
    return files


@FUZZ
@given(
    st.sampled_from(MCAPS),
    st.floats(0, 1),
)
def test_truncated_mcap(mcap_bytes, name, frac):
    data = mcap_bytes[name]
    cut = data[: int(len(data) * frac)]
    check(cut)
    check(cut, topic="/joint_states", time_source="log")
    check_inspect(cut, "mcap")


@FUZZ
@given(
    st.sampled_from(MCAPS),
    st.lists(
        st.tuples(st.floats(0, 1, exclude_max=True), st.integers(1, 255)), min_size=1, max_size=4
    ),
)
def test_corrupted_mcap(mcap_bytes, name, flips):
    data = bytearray(mcap_bytes[name])
    for where, xor in flips:
        data[int(where * len(data))] ^= xor
    check(bytes(data))
    check_inspect(bytes(data), "mcap")


def _one_channel(schema_name, schema_enc, msg_enc, schema_data, payloads) -> bytes:
    from mcap.writer import CompressionType, Writer

    f = io.BytesIO()
    w = Writer(f, compression=CompressionType.NONE)
    w.start()
    sid = w.register_schema(schema_name, schema_enc, schema_data)
    cid = w.register_channel("/fuzz", msg_enc, sid)
    for k, p in enumerate(payloads):
        w.add_message(cid, 10**9 + k * 10**7, p, 0)
    w.finish()
    return f.getvalue()


def _schemas():
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from mcap_protobuf.schema import build_file_descriptor_set

    from dmpctl.io.writers import JOINT_STATE_MSGDEF, POSE_STAMPED_MSGDEF

    return [
        ("sensor_msgs/msg/JointState", "ros2msg", "cdr", JOINT_STATE_MSGDEF.encode()),
        ("geometry_msgs/msg/PoseStamped", "ros2msg", "cdr", POSE_STAMPED_MSGDEF.encode()),
        ("sensor_msgs/msg/JointState", "ros2msg", "cdr", b"string[] name\nfloat64[] position\n"),
        (
            "foxglove.PoseInFrame",
            "protobuf",
            "protobuf",
            build_file_descriptor_set(PoseInFrame).SerializeToString(),
        ),
        (
            "foxglove.JointStates",
            "protobuf",
            "protobuf",
            build_file_descriptor_set(JointStates).SerializeToString(),
        ),
        ("foxglove.PoseInFrame", "jsonschema", "json", b"{}"),
        ("sensor_msgs/msg/JointState", "jsonschema", "json", b"{}"),
    ]


SCHEMAS = _schemas()
JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda c: (
        st.lists(c, max_size=4)
        | st.dictionaries(
            st.sampled_from(
                [
                    "name",
                    "position",
                    "pose",
                    "orientation",
                    "x",
                    "y",
                    "z",
                    "w",
                    "header",
                    "stamp",
                    "sec",
                    "nanosec",
                    "timestamp",
                    "joints",
                    "nsec",
                ]
            ),
            c,
            max_size=5,
        )
    ),
    max_leaves=12,
)


@FUZZ
@given(
    st.integers(0, len(SCHEMAS) - 1),
    st.lists(
        st.binary(max_size=120) | JSONISH.map(lambda v: __import__("json").dumps(v).encode()),
        min_size=1,
        max_size=8,
    ),
)
def test_garbage_payloads_in_a_valid_file(i, payloads):
    check(_one_channel(*SCHEMAS[i], payloads * 2))


def _stock_count(data: bytes) -> int:
    """Messages mcap's own NonSeekingReader yields (validating CRCs) before it stops."""
    from mcap.reader import NonSeekingReader

    n = 0
    try:
        reader = NonSeekingReader(io.BytesIO(data), validate_crcs=True)
        for _ in reader.iter_messages(log_time_order=False):
            n += 1
    except Exception:  # noqa: BLE001 - any failure ends the stock reader's stream
        pass
    return n


@FUZZ
@given(
    st.sampled_from(MCAPS),
    st.floats(0, 1),
)
def test_scan_recovers_what_the_stock_reader_recovers(mcap_bytes, name, frac):
    from dmpctl.io.mcap import scan

    data = mcap_bytes[name][: int(len(mcap_bytes[name]) * frac)]
    assert scan(data).n_messages == _stock_count(data)


def test_small_chunks_recover_partially(mcap_bytes):
    data = mcap_bytes["small_chunks"]
    counts = {_stock_count(data[: len(data) * k // 10]) for k in range(11)}
    assert len(counts) > 5  # truncation really keeps a varying number of chunks
