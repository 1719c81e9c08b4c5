"""The joint configuration recorded with a Cartesian demonstration (a TF frame's pose).

A robot's recording holds its joint states beside the TF tree robot_state_publisher
computes from them. When a frame's pose is read (:func:`dmpctl.io.tf.read_frame`) the
joint states of the same recording (``/joint_states``, or the topic ``joint_topic``
names) are read too, every joint any of its publishers carries (:mod:`dmpctl.io.jointsets`),
and kept with each demonstration (``meta['joint_states']``, a :class:`JointStates`: not
stored). When a primitive is learned, :func:`start_record` takes them at the time of the
demonstration's first sample (after ``--take``, ``--trim``, segmentation), each joint
interpolated linearly between its two samples around that time,
``q_j(t_0) = q_j(t_k) + (t_0 - t_k) / (t_{k+1} - t_k) (q_j(t_{k+1}) - q_j(t_k))``,
and the library stores it as the primitive's ``meta['start_joints']``
(docs/library-format.md): the IK of ``rollout --robot`` starts there.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from dmpctl.errors import DataError
from dmpctl.io.common import DataWarning, printable

#: The topic read when none is named.
DEFAULT_TOPIC = "/joint_states"
#: The key of a demonstration's ``meta`` that holds its :class:`JointStates`.
META_KEY = "joint_states"


@dataclass(frozen=True)
class JointStates:
    """Every joint of a JointState topic as its own series.

    names : the joints, the most published joint set's first, each in its messages' order
    ns : per joint, its sample times (int64 ns, increasing); positions : per joint, (k,)
    gaps : per joint, the longest interval (ns) interpolated across
        (:data:`~dmpctl.io.jointsets.GAP_FACTOR` of its median interval)
    """

    topic: str
    where: str
    time_source: str
    names: tuple[str, ...]
    ns: tuple[np.ndarray, ...]
    positions: tuple[np.ndarray, ...]
    gaps: tuple[float, ...]

    def at(self, t_ns: int) -> np.ndarray:
        """(n_joints,) the positions at ``t_ns``, each interpolated between its two samples
        around it; DataError where a joint has none on one side or a gap around it."""
        out = np.empty(len(self.names))
        for j, (t, v, gap) in enumerate(zip(self.ns, self.positions, self.gaps, strict=True)):
            k = int(np.searchsorted(t, t_ns, side="right")) - 1
            if k < 0 or (k == t.size - 1 and t[k] != t_ns):
                raise DataError(f"{self.where}: joint {self.names[j]!r} has no samples then")
            if t[k] == t_ns:
                out[j] = v[k]
                continue
            if t[k + 1] - t[k] > gap:
                raise DataError(f"{self.where}: joint {self.names[j]!r} has a gap then")
            u = (t_ns - t[k]) / (t[k + 1] - t[k])
            out[j] = v[k] + u * (v[k + 1] - v[k])
        return out


def read_joint_states(rec, topic: str | None, time_source: str, tf_time: str, dedupe: bool):
    """The :class:`JointStates` of ``topic`` (None: :data:`DEFAULT_TOPIC`, if recorded) in
    ``rec``, on the times the TF poses used (``tf_time``: 'header' or 'log'); None when
    there is no such topic and none was named. DataError for a named topic that is not
    there, not JointState or unreadable; the default topic, which nobody asked for, only
    warns (the pose is learned without start joints)."""
    try:
        return _joint_states(rec, topic, time_source, tf_time, dedupe)
    except DataError as e:
        if topic is not None:
            raise
        warnings.warn(DataWarning(f"{e}: no start joints recorded"), stacklevel=2)
        return None


def _joint_states(rec, topic: str | None, time_source: str, tf_time: str, dedupe: bool):
    from dmpctl.io.jointsets import GAP_FACTOR, joint_sets, select
    from dmpctl.io.msgdecode import joint_groups
    from dmpctl.io.series import choose_times, sort_unique
    from dmpctl.io.topics import channel_kind_of, topic_list, wanted_topics

    sc = rec.scan
    wanted = wanted_topics(topic or DEFAULT_TOPIC)
    chans = [ch for ch in sc.channels.values() if ch.topic in wanted]
    kinds = {channel_kind_of(sc.schemas, ch) for ch in chans}
    if not chans or kinds != {"joint"}:
        if topic is None:
            return None
        what = "no topic" if not chans else "not a JointState topic:"
        raise DataError(
            f"{rec.name}: joint_topic: {what} {printable(topic)!r}; topics: {topic_list(sc)}"
        )
    where = f"{rec.name}:{printable(chans[0].topic)}"
    lt = np.array([t for ch in chans for t in sc.log_times.get(ch.id, [])], dtype=np.int64)
    datas = [d for ch in chans for d in sc.datas.get(ch.id, [])]
    if not datas:
        raise DataError(f"{where}: topic has no messages")
    schema = sc.schemas[chans[0].schema_id]
    enc = chans[0].message_encoding
    groups, ctx, _ = joint_groups(enc, schema, lt, datas, where, rec.factories)
    names = tuple(dict.fromkeys(n for s in joint_sets(groups, lt) for n in s.names))
    ex = select(groups, names, ctx)
    used, ns = choose_times(lt[ex.rows], ex.stamps, time_source)
    if used != tf_time:  # the TF's times and these cannot be compared
        warnings.warn(
            DataWarning(
                f"{where}: the joint states have {used} times, the TF poses {tf_time} "
                "times: no start joints recorded"
            ),
            stacklevel=2,
        )
        return None
    series = []
    for j, name in enumerate(names):
        have = ex.present[:, j] & np.isfinite(ex.y[:, j])
        t, v, _ = sort_unique(f"{where} (joint {name!r})", ns[have], ex.y[have, j], used, dedupe)
        gap = GAP_FACTOR * float(np.median(np.diff(t))) if t.size > 1 else 0.0
        series.append((t, v, gap))
    ts, vs, gaps = zip(*series, strict=True)
    return JointStates(chans[0].topic, where, used, names, ts, vs, gaps)


def start_record(demo) -> dict | None:
    """``meta['start_joints']`` of a primitive learned from ``demo`` (its first one): the
    joints at its first sample, the time and its pose; None without joint states. A
    time the joint states do not cover is a DataWarning and no start."""
    states = demo.meta.get(META_KEY)
    if not isinstance(states, JointStates) or not demo.n_steps:
        return None
    t_ns = int(demo.meta["t0_ns"]) + round(float(demo.t[0]) * 1e9)
    try:
        q = states.at(t_ns)
    except DataError as e:
        warnings.warn(
            DataWarning(f"{e} (the demonstration's first sample): no start joints recorded"),
            stacklevel=2,
        )
        return None
    return {
        "names": list(states.names),
        "positions": [float(v) for v in q],
        "topic": states.topic,
        "time": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9},
        "frame": demo.meta.get("frame"),
        "base": demo.meta.get("base"),
        "pose": [float(v) for v in demo.y[0]],
    }
