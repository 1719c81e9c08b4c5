"""Options of the outputs a ROS 2 system takes: ``--message --topic --frame --stamp --max-points``.

``-o traj.mcap`` writes the trajectory as a JointState stream (PoseStamped for a pose), or
with ``--message joint-trajectory`` as one JointTrajectory; ``-o goal.yaml`` writes a
FollowJointTrajectory goal. The frame and the start default to those the primitive's
demonstration was recorded with, when its provenance has them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import click

from dmpctl.cli.options import grouped
from dmpctl.errors import UsageError

#: --message values: a JointState stream, or one JointTrajectory.
MESSAGES = ("joint-state", "joint-trajectory")
MAX_POINTS_DEFAULT = 100  # dmpctl.io.jointtraj.DEFAULT_MAX_POINTS, without importing numpy
_NS = 1_000_000_000
_STAMP_LIMIT_NS = 2**31 * _NS  # builtin_interfaces/Time.sec is an int32
_ISO_FRACTION = re.compile(r"^(.*\d\d:\d\d:\d\d)[.,](\d+)(.*)$")


def parse_stamp(text: str) -> int:
    """``--stamp``: ns since the epoch of ``now``, a number of seconds or an ISO 8601 time.

    Numbers are read exactly (``1700000000.000000001`` is 1 ns after the second); an ISO
    time without a zone is UTC, its fraction read to the nanosecond.
    """
    import decimal
    import time

    word = text.strip()
    if word.lower() == "now":
        return _in_range(time.time_ns(), text)
    try:
        seconds = decimal.Decimal(word)
    except decimal.InvalidOperation:
        return _in_range(_iso_ns(word, text), text)
    if not seconds.is_finite():
        raise UsageError(f"--stamp {text!r}: not a finite number of seconds")
    return _in_range(int((seconds * _NS).to_integral_value(decimal.ROUND_HALF_EVEN)), text)


def _iso_ns(word: str, text: str) -> int:
    import datetime as dt

    m = _ISO_FRACTION.match(word)
    whole, fraction = (m[1] + m[3], m[2]) if m else (word, "")
    try:
        when = dt.datetime.fromisoformat(whole)
    except ValueError:
        raise UsageError(
            f"--stamp {text!r}: not seconds since the epoch, an ISO 8601 time or 'now'"
        ) from None
    if len(fraction) > 9:
        raise UsageError(f"--stamp {text!r}: more than 9 digits of a second")
    if when.tzinfo is None:
        when = when.replace(tzinfo=dt.UTC)
    epoch = dt.datetime(1970, 1, 1, tzinfo=dt.UTC)
    seconds = (when - epoch) // dt.timedelta(seconds=1)
    return seconds * _NS + int(fraction.ljust(9, "0") or 0)


def _in_range(ns: int, text: str) -> int:
    if not 0 <= ns < _STAMP_LIMIT_NS:
        raise UsageError(
            f"--stamp {text!r}: a ROS 2 stamp is between 1970-01-01T00:00:00Z and "
            "2038-01-19T03:14:08Z"
        )
    return ns


@dataclass(frozen=True)
class RosOutput:
    """How a trajectory output is set up for ROS 2: None means "the default".

    message : a key of :data:`MESSAGES` or None (the kind's stream)
    topic, frame_id : str or None
    stamp_ns : int or None, the start in ns since the epoch
    max_points : int or None
    """

    message: str | None = None
    topic: str | None = None
    frame_id: str | None = None
    stamp_ns: int | None = None
    max_points: int | None = None

    def needs_origin(self, kind: str | None) -> bool:
        """Whether a default comes from the recording (the frame, or an .mcap's start)."""
        if kind == "mcap":
            return self.frame_id is None or self.stamp_ns is None
        return kind == "yaml" and self.frame_id is None


@dataclass(frozen=True)
class RosArgs:
    """The values of ``--message --topic --frame --stamp --max-points``, as typed."""

    message: str | None
    topic: str | None
    frame: str | None
    stamp: str | None
    max_points: int | None

    def for_output(self, kind: str | None) -> RosOutput:
        """Checked against the output's ``kind`` (``csv``, ``mcap``, ``yaml``, or None)."""
        applies = {"mcap": ("--message", "--topic", "--frame", "--stamp", "--max-points")}
        applies["yaml"] = ("--frame", "--stamp", "--max-points")
        given = {
            "--message": self.message,
            "--topic": self.topic,
            "--frame": self.frame,
            "--stamp": self.stamp,
            "--max-points": self.max_points,
        }
        for word, value in given.items():
            if value is not None and word not in applies.get(kind or "", ()):
                outputs = " and ".join(f".{k}" for k, v in applies.items() if word in v)
                raise UsageError(f"{word} applies to {outputs} output (-o)")
        if self.max_points is not None and kind == "mcap" and self.message != "joint-trajectory":
            raise UsageError("--max-points applies to --message joint-trajectory or .yaml output")
        if self.frame is not None and self.frame.startswith("/"):
            raise UsageError(f"--frame {self.frame!r}: a frame id does not start with '/' (tf2)")
        ns = None if self.stamp is None else parse_stamp(self.stamp)
        return RosOutput(self.message, self.topic, self.frame, ns, self.max_points)


#: The options of ``.mcap`` and ``.yaml`` trajectory outputs: the command gets ``ros_args``.
ros_output_options = grouped(
    "ros_args",
    RosArgs,
    [
        click.option(
            "--message",
            type=click.Choice(MESSAGES),
            help="With .mcap: a JointState stream or one JointTrajectory "
            "[default: JointState; a pose: PoseStamped].",
        ),
        click.option(
            "--topic",
            help="With .mcap: the topic [default: /dmpctl/joint_states, /dmpctl/pose or "
            "/dmpctl/joint_trajectory].",
        ),
        click.option(
            "--frame",
            help="With .mcap/.yaml: the header frame id [default: the frame the "
            "demonstration was recorded in; else none, a pose: world].",
        ),
        click.option(
            "--stamp",
            metavar="START",
            help="With .mcap/.yaml: when the trajectory starts: seconds since the epoch, an "
            "ISO 8601 time (UTC unless it has a zone) or 'now' [default: .mcap: the "
            "demonstration's recorded start, else 0; .yaml: 0, which a controller "
            "starts on receipt].",
        ),
        click.option(
            "--max-points",
            type=int,
            help=f"With --message joint-trajectory or .yaml: at most this many points, "
            f"evenly spread, the first and last kept [default: {MAX_POINTS_DEFAULT}].",
        ),
    ],
)


def recorded_origin(library_path: str | None, name: str) -> tuple[str | None, int | None]:
    """``(frame_id, start ns)`` the primitive ``name``'s demonstration was recorded with."""
    from dmpctl.catalog import recorded_origin as origin
    from dmpctl.cli.options import open_library

    return origin(open_library(library_path).get(name).meta)
