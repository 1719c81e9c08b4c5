"""The robot options: ``--robot`` (learn, rollout, generalize, compose), ``--ee-frame``,
``--ee-csv`` and ``--acc-limits``, and the :class:`~dmpctl.robot.arm.Arm` they give."""

from __future__ import annotations

import math
from dataclasses import dataclass

import click

from dmpctl.cli.options import complete_files, grouped
from dmpctl.errors import DataError, UsageError

ROBOT_HELP = (
    "Robot model: a URDF file, or panda (the shipped Franka Panda). The primitive's "
    "dimensions are its joints"
)


def learn_robot_option(f):
    """``learn --robot``: the robot model stored with the primitives."""
    return click.option(
        "--robot",
        metavar="URDF|panda",
        shell_complete=complete_files,
        help=ROBOT_HELP + "; stored with the primitive (rollout, generalize, compose use it).",
    )(f)


@dataclass(frozen=True)
class RobotArgs:
    """The values of ``--robot``, ``--ee-frame`` and ``--acc-limits``, as typed."""

    robot: str | None
    ee_frame: str | None
    acc_limits: str | None
    start_joints: str | None = None

    def arm(self, library_path, name: str | None, names, ee_csv: str | None = None, meta=None):
        """The :class:`~dmpctl.robot.arm.Arm` of primitive ``name`` (dimensions ``names``):
        ``--robot``, else the one stored with it (in ``meta``, its stored meta, when the
        command has read it already); None when there is neither."""
        if self.robot is not None:
            from dmpctl.robot.model import load_robot

            model = load_robot(self.robot)
        else:
            model = None if name is None else _stored_robot(library_path, name, meta)
        if model is None:
            given = (
                (self.ee_frame, "--ee-frame"),
                (self.acc_limits, "--acc-limits"),
                (ee_csv, "--ee-csv"),
            )
            for value, word in given:
                if value is not None:
                    raise UsageError(
                        f"{word} needs a robot (--robot, or one stored with the primitive)"
                    )
            return None
        if self.ee_frame is not None:
            _chain(model, self.ee_frame)
        return self._arm_for(model, names, self.ee_frame)

    def _arm_for(self, model, joints, frame: str | None):
        """The arm of ``joints`` of ``model`` moving ``frame``, with ``--acc-limits``."""
        from dmpctl.robot.arm import arm_for, read_acceleration_limits

        acc = None
        if self.acc_limits is not None:
            acc = read_acceleration_limits(self.acc_limits, model.joint_names)
        return arm_for(model, joints, frame, acc)

    def pose_arm(
        self, names, library_path=None, name: str | None = None, point_names=None, meta=None
    ):
        """With ``--robot`` and dimensions ``names`` of a pose (a Cartesian primitive:
        x y z qw qx qy qz, its ``point_names`` x y z): the :class:`~dmpctl.robot.arm.Arm` of
        all the robot's joints that move ``--ee-frame``, which executes the pose; else None.

        The frame defaults to the link whose pose primitive ``name`` (in ``library_path``)
        was learned from (``learn --frame``), else the chain's tip; a pose learned for a
        link the robot lacks, or in another frame than the robot's base, is refused.
        ``meta``: the primitive's stored meta, when the command has read it already."""
        from dmpctl.io.common import POSE_NAMES

        if self.robot is None or tuple(names) != POSE_NAMES:
            return None  # not a pose: the dimensions must be joints (arm() says which are not)
        if point_names is not None and tuple(point_names) != POSE_NAMES[:3]:
            return None  # pose-named dimensions of another kind: no orientation to follow
        from dmpctl.catalog import recorded_tool
        from dmpctl.robot.model import load_robot

        model = load_robot(self.robot)
        meta = _stored_meta(library_path, name, meta)
        tool, base = (None, None) if meta is None else recorded_tool(meta)
        if base is not None and base != model.base:
            raise UsageError(
                f"{name}: its poses are in frame {base!r}, not in {model.name}'s base "
                f"{model.base!r} (learn it with --base {model.base})"
            )
        if self.ee_frame is None and tool is not None and tool not in model.frames:
            raise UsageError(
                f"{name}: it was learned for frame {tool!r}, which robot {model.name!r} "
                "lacks: give --ee-frame LINK"
            )
        frame = self.ee_frame or tool or model.chain_tip(model.joint_names)
        chain = set(_chain(model, frame))
        joints = [j for j, link in model.joint_links if link in chain]
        return self._arm_for(model, joints, frame)

    def start(self, arm, library_path=None, name: str | None = None, meta=None):
        """``--start-joints`` for ``arm`` (values in its joint order, or name=value
        pairs: the joints not named at the recorded start, else at their neutral value),
        else the start recorded with primitive ``name`` (:mod:`dmpctl.robot.start`), else
        None: a start the IK finds. ``meta``: as for :meth:`pose_arm`."""
        if self.start_joints is None:
            return _recorded_start(arm, library_path, name, meta)
        import numpy as np

        from dmpctl.robot.ik import neutral

        parts = [p.strip() for p in self.start_joints.split(",") if p.strip()]
        q = neutral(arm)
        if parts and all("=" in p for p in parts):  # the others where they were recorded
            try:
                recorded = _recorded_start(arm, library_path, name, meta)
            except DataError:  # another robot's joints: the pairs still name this one's
                recorded = None
            q = q if recorded is None else np.array(recorded, dtype=float)
        try:
            if all("=" in p for p in parts):
                for p in parts:
                    key, value = p.split("=", 1)
                    if key not in arm.joints:
                        raise UsageError(
                            f"--start-joints: {key!r} is not a joint "
                            f"(joints: {', '.join(arm.joints)})"
                        )
                    q[arm.joints.index(key)] = float(value)
            elif len(parts) == len(arm.joints):
                q = np.array([float(p) for p in parts])
            else:
                raise UsageError(
                    f"--start-joints needs {len(arm.joints)} values or name=value pairs, "
                    f"got {self.start_joints!r}"
                )
        except ValueError:
            raise UsageError(f"--start-joints: not numbers: {self.start_joints!r}") from None
        for name, value in zip(arm.joints, q, strict=True):
            if not math.isfinite(value):
                raise UsageError(f"--start-joints: {name} = {value:g} is not a finite number")
            joint = arm.robot.joint(name)
            if not joint.lower <= value <= joint.upper:  # the IK would start elsewhere
                raise UsageError(
                    f"--start-joints: {name} = {value:g} is outside its limits "
                    f"[{joint.lower:g}, {joint.upper:g}]"
                )
        return q

    def check_start_used(self, executed: bool) -> None:
        """``--start-joints`` only where a pose is executed by the robot's joints."""
        if self.start_joints is not None and not executed:
            raise UsageError(
                "--start-joints is for a Cartesian primitive executed by a robot's joints "
                "(with --robot)"
            )


def _stored_robot(library_path, name: str, meta):
    """The robot stored with primitive ``name`` (None: none), from its ``meta`` if read."""
    from dmpctl.cli.options import open_library
    from dmpctl.robot.store import robot_of_meta, stored_robot

    library = open_library(library_path)
    if meta is None:
        return stored_robot(library, name)
    return robot_of_meta(meta, f"{library.path}: {name}")


#: ``--robot``, ``--ee-frame``, ``--acc-limits``: the command gets ``robot_args``
#: (RobotArgs); its files are ``robot_args.robot`` and ``robot_args.acc_limits``.
robot_options = grouped(
    "robot_args",
    RobotArgs,
    [
        click.option(
            "--robot",
            metavar="URDF|panda",
            shell_complete=complete_files,
            help=ROBOT_HELP + " [default: the one stored with the primitive]. Adds its "
            "joint limits and the end effector's pose to the summary.",
        ),
        click.option(
            "--ee-frame",
            metavar="LINK",
            help="End-effector link [default: the tip of the chain the joints move].",
        ),
        click.option(
            "--acc-limits",
            metavar="YAML|panda",
            shell_complete=complete_files,
            help="Joint acceleration limits from a MoveIt joint_limits.yaml "
            "(max_acceleration per joint; panda: Franka's), on top of --max-acc.",
        ),
        click.option(
            "--start-joints",
            metavar="Q1,..|NAME=Q,..",
            help="A Cartesian primitive with --robot: the joints' start for the inverse "
            "kinematics [default: the one recorded with the demonstration (learn --frame "
            "from a recording with joint states), else a start the IK finds for the "
            "first pose].",
        ),
    ],
)

#: The robot's files a command reads (for ``guard_outputs``' ``inputs``).
ROBOT_INPUTS = {
    "robot_args.robot": "the --robot file",
    "robot_args.acc_limits": "the --acc-limits file",
}


def ee_csv_option(f):
    """``--ee-csv FILE``: the end-effector pose per sample (an output file)."""
    return click.option(
        "--ee-csv",
        metavar="FILE",
        shell_complete=complete_files,
        help="With a robot: write the end-effector pose per sample (t,x,y,z,qw,qx,qy,qz, "
        "in the robot's base frame).",
    )(f)


def learn_robot(spec: str | None):
    """The robot model of ``learn --robot`` (None without one)."""
    if spec is None:
        return None
    from dmpctl.robot.model import load_robot

    return load_robot(spec)


def robot_trajectory_outputs(**inputs: str):
    """The tail every command writing one robot trajectory shares: ``--robot`` and its
    options, ``--ee-csv``, ``--json``, ``--library`` and the output checks (``-o``,
    ``--rrd``, ``--ee-csv``; ``inputs``: the command's other input files, as for
    :func:`~dmpctl.cli.outputs.guard_outputs`)."""
    from dmpctl.cli.options import json_option, library_option
    from dmpctl.cli.outputs import guard_outputs

    guard = guard_outputs(
        {"output": "-o", "rrd": "--rrd", "ee_csv": "--ee-csv"},
        flags={"as_json": "--json"},
        inputs={"demo_path": "the --demo file", **inputs, **ROBOT_INPUTS},
    )

    def decorate(f):
        for option in (guard, library_option, json_option, ee_csv_option, robot_options):
            f = option(f)
        return f

    return decorate


def _chain(model, frame: str) -> list[str]:
    """``model.chain(frame)``; a frame the robot lacks is an option's value: exit 2."""
    try:
        return model.chain(frame)
    except DataError as e:
        raise UsageError(str(e).replace("frame", "--ee-frame", 1)) from None


def _stored_meta(library_path, name: str | None, meta):
    """Primitive ``name``'s stored meta: ``meta`` if the command read it, else read here
    (None without a name or an entry)."""
    if meta is not None or name is None:
        return meta
    from dmpctl.cli.options import open_library

    lib = open_library(library_path)
    return lib.get(name).meta if lib.exists(name) else None


def _recorded_start(arm, library_path, name: str | None, meta=None):
    """The start recorded with primitive ``name`` as ``arm``'s joints, or None."""
    meta = _stored_meta(library_path, name, meta)
    if meta is None:
        return None
    from dmpctl.cli.options import open_library
    from dmpctl.robot.start import recorded_start, start_joints

    stored = recorded_start(meta, f"{open_library(library_path).path}: {name}")
    return None if stored is None else start_joints(arm, stored)


def raise_if_broken(name: str, summary: dict, what: str) -> None:
    """Exit 3 (LimitsExceeded) for a ``summary`` whose links enter an obstacle
    (``collision``), whose joints miss the tool's pose (``ik_missed``) or that broke a
    limit; ``what``: "the rollout", "the task"."""
    from dmpctl.errors import LimitsExceeded

    if summary.get("collision"):
        c = summary["link_clearance"]
        raise LimitsExceeded(
            f"{name}: link {c['link']} enters obstacle {c['obstacle']} (clearance {c['min']:.4g} m)"
        )
    if "ik_missed" in summary:
        raise LimitsExceeded(f"{name}: {summary['ik_missed']}")
    if not summary.get("within_limits", True):
        from dmpctl.jobs.breaks import describe

        breaks = describe(summary["limits_broken"])
        raise LimitsExceeded(f"{name}: {what} breaks a limit ({breaks})")
