"""What to read from a recording, and the one dispatch: a topic, or a TF frame's pose.

A reader (:func:`dmpctl.io.mcap.read_mcap`, :func:`dmpctl.io.rosbag.read_bag`) checks the
request (:func:`read_request`), scans its file for the channels the request needs
(:func:`keep_channels`) and hands the scan over as a :class:`Recording` to
:func:`read_recording`: a topic's messages go through :mod:`dmpctl.io.topics`, a frame's
pose through :mod:`dmpctl.io.tf`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from dmpctl.core.demo import Demo
from dmpctl.errors import UsageError

#: Default gap (seconds) between messages that starts a new demonstration.
DEFAULT_SPLIT_GAP = 1.0


@dataclass(frozen=True)
class ReadRequest:
    """What to read from a recording (validated by :func:`read_request`).

    ``joints``: the joints to keep, in this order (None: the most frequent joint set);
    ``frame``/``base``: read the pose of TF frame ``frame`` in ``base`` instead of a topic;
    ``dt``: the step of the common time base of merged joint states and TF poses (None:
    the fastest selected joint publisher's stamps, the slowest moving TF link's stamps);
    ``joint_topic``: with ``frame``, the JointState topic whose joints at each
    demonstration's start are kept (:mod:`dmpctl.io.startjoints`; None: ``/joint_states``
    when recorded).
    """

    topic: str | None = None
    joints: tuple[str, ...] | None = None
    frame: str | None = None
    base: str | None = None
    time_source: str = "header"
    split_gap: float = DEFAULT_SPLIT_GAP
    dedupe: bool = False
    dt: float | None = None
    joint_topic: str | None = None


def read_request(
    *,
    topic: str | None = None,
    joints: Sequence[str] | str | None = None,
    frame: str | None = None,
    base: str | None = None,
    time_source: str = "header",
    split_gap: float | None = None,
    dedupe: bool = False,
    dt: float | None = None,
    joint_topic: str | None = None,
) -> ReadRequest:
    """A checked :class:`ReadRequest`: the options of the MCAP and ROS bag readers.

    Parameters
    ----------
    topic : str, optional
        Topic to read; default: the only topic of a readable type.
    joints : sequence of str or a comma-separated str, optional
        Joint names to keep, in this order (joint topics), from whichever messages carry
        them (several publishers on one topic are merged by joint name,
        :mod:`dmpctl.io.jointsets`). Default: the joint set published most often, in its
        first message's order.
    frame, base : str, optional
        Read the pose of TF frame ``frame`` in ``base`` (default: the root of its tree)
        from the TF topics (:mod:`dmpctl.io.tf`) instead of a topic.
    time_source : {'header', 'log'}
        Header stamp (when there is one) or log time.
    split_gap : float, optional
        Start a new demonstration at a gap longer than this (seconds); default
        :data:`DEFAULT_SPLIT_GAP`.
    dedupe : bool
        Drop messages whose time repeats the previous one (keeping the first) instead of
        failing.
    dt : float, optional
        The step of the common time base of merged joint states and TF poses.
    joint_topic : str, optional
        With ``frame``: the JointState topic recorded with the TF tree, whose joints at
        each demonstration's first sample become the primitive's start configuration
        (default ``/joint_states``, when the recording has it).
    """
    if time_source not in ("header", "log"):
        raise UsageError(f"time source must be 'header' or 'log', got {time_source!r}")
    gap = DEFAULT_SPLIT_GAP if split_gap is None else float(split_gap)
    if not gap > 0:
        raise UsageError(f"split gap must be positive, got {split_gap!r}")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise UsageError(f"dt must be positive, got {dt!r}")
    if isinstance(joints, str):
        joints = [j.strip() for j in joints.split(",") if j.strip()]
    if joints is not None:
        joints = tuple(str(j) for j in joints)
        if not joints:
            raise UsageError("joints: select at least one joint")
        if len(set(joints)) != len(joints):
            raise UsageError("joints: a joint is selected twice")
    if base is not None and frame is None:
        raise UsageError("base goes with frame (the TF frame whose pose is read)")
    if frame is not None and joints is not None:
        raise UsageError("give joints or frame, not both")
    if joint_topic is not None and frame is None:
        raise UsageError("joint_topic goes with frame (the TF frame whose pose is read)")
    frame = None if frame is None else frame.lstrip("/")
    base = None if base is None else base.lstrip("/")
    return ReadRequest(topic, joints, frame, base, time_source, gap, dedupe, dt, joint_topic)


@dataclass(frozen=True)
class Recording:
    """A recording read into a scan: what the pipeline needs besides the request.

    ``factories`` makes the message decoders (:class:`dmpctl.io.msgdecode.Factories`, or a
    ROS bag's type store); ``meta`` is added to every demonstration's provenance.
    """

    scan: object  # dmpctl.io.mcap.Scan
    name: str
    sha256: str
    format: str
    factories: object
    meta: dict = field(default_factory=dict)


def keep_channels(request: ReadRequest):
    """Which channels' messages a scan keeps for ``request``: (channel, schema) -> bool."""
    from dmpctl.io.msgdecode import channel_kind
    from dmpctl.io.startjoints import DEFAULT_TOPIC
    from dmpctl.io.topics import wanted_topics

    wanted = wanted_topics(request.topic)
    joint_topics = wanted_topics(request.joint_topic or DEFAULT_TOPIC)

    def keep(ch, schema) -> bool:
        if schema is None:
            return False
        kind = channel_kind(ch.message_encoding, schema.name, schema.encoding)
        if request.frame is not None:  # the TF tree, and the joint states beside it
            return kind == "tf" or (kind == "joint" and ch.topic in joint_topics)
        if wanted is not None and ch.topic not in wanted:
            return False
        return kind is not None

    return keep


def read_recording(rec: Recording, request: ReadRequest) -> list[Demo]:
    """The demonstrations ``request`` asks for in ``rec``: a topic, or a TF frame's pose."""
    if request.frame is not None:
        from dmpctl.io.tf import read_frame

        return read_frame(rec, request)
    from dmpctl.io.topics import read_topic

    return read_topic(rec, request)
