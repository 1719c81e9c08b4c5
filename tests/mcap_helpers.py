"""Writing small MCAP files for the reader tests (shared by the io test modules)."""

from __future__ import annotations

import json
import re

import numpy as np

from dmpctl.io.writers import JOINT_STATE_MSGDEF

S = 1_000_000_000  # ns per second
J3 = ("j1", "j2", "j3")


def exact(message: str) -> str:
    return "^" + re.escape(message) + "$"


def _stamp(ns: int) -> dict:
    return {"sec": ns // S, "nanosec": ns % S}


def ros2_file(path, messages, *, topic="/joint_states", msgdef=JOINT_STATE_MSGDEF, **kw):
    """JointState messages ``(stamp_ns, log_ns, names, positions)``; returns the path."""
    from mcap_ros2.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f, **kw)
        schema = w.register_msgdef("sensor_msgs/msg/JointState", msgdef)
        for stamp, log, names, pos in messages:
            msg = {
                "header": {"stamp": _stamp(stamp), "frame_id": "base"},
                "name": list(names),
                "position": [float(p) for p in pos],
                "velocity": [],
                "effort": [],
            }
            w.write_message(topic, schema, msg, log_time=log, publish_time=log)
        w.finish()
    return str(path)


def joint_messages(n=10, names=J3, t0=S, dt=10_000_000, shuffle=None):
    """n messages; joint j has position 10 * j + k at message k; ``shuffle(k)`` reorders."""
    out = []
    for k in range(n):
        order = list(range(len(names))) if shuffle is None else shuffle(k)
        out.append(
            (t0 + k * dt, t0 + k * dt, [names[i] for i in order], [10 * i + k for i in order])
        )
    return out


def expected(n=10, dims=3):
    return np.array([[10 * j + k for j in range(dims)] for k in range(n)], dtype=float)


def raw_file(path, channels, messages, compression=None):
    """Low-level writer: channels [(topic, schema_name, schema_enc, msg_enc, data)],
    messages [(channel_index, log_ns, bytes)]."""
    from mcap.writer import CompressionType, Writer

    with open(path, "wb") as f:
        w = Writer(f, compression=compression or CompressionType.ZSTD)
        w.start()
        ids = []
        for topic, sname, senc, menc, sdata in channels:
            sid = w.register_schema(sname, senc, sdata)
            ids.append(w.register_channel(topic, menc, sid))
        for ci, log, data in messages:
            w.add_message(ids[ci], log, data, log)
        w.finish()
    return str(path)


def json_file(path, schema_name, payloads, topic="/demo"):
    msgs = [(0, S + k * 10_000_000, json.dumps(p).encode()) for k, p in enumerate(payloads)]
    return raw_file(path, [(topic, schema_name, "jsonschema", "json", b"{}")], msgs)
