"""The robot options: ``--robot`` (learn, rollout, generalize, compose), ``--ee-frame``,
``--ee-csv`` and ``--acc-limits``, and the :class:`~dmpctl.robot.arm.Arm` they give."""

from __future__ import annotations

import click

from dmpctl.cli.options import complete_files
from dmpctl.errors import UsageError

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


def robot_options(ee_csv: bool = True):
    """``--robot``, ``--ee-frame``, ``--acc-limits`` (and ``--ee-csv``) for a rolling command."""

    def decorate(f):
        opts = [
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
                metavar="YAML",
                shell_complete=complete_files,
                help="Joint acceleration limits from a MoveIt joint_limits.yaml "
                "(max_acceleration per joint), on top of --max-acc.",
            ),
        ]
        if ee_csv:
            opts.append(
                click.option(
                    "--ee-csv",
                    shell_complete=complete_files,
                    help="With a robot: write the end-effector pose per sample "
                    "(t,x,y,z,qw,qx,qy,qz, base frame).",
                )
            )
        for opt in reversed(opts):
            f = opt(f)
        return f

    return decorate


def learn_robot(spec: str | None):
    """The robot model of ``learn --robot`` (None without one)."""
    if spec is None:
        return None
    from dmpctl.robot.model import load_robot

    return load_robot(spec)


def arm_from(library_path, name, names, *, robot, ee_frame, acc_limits, ee_csv=None):
    """The :class:`~dmpctl.robot.arm.Arm` of primitive ``name`` (dimensions ``names``):
    ``--robot``, else the one stored with it; None when there is neither."""
    from dmpctl.cli.options import open_library
    from dmpctl.robot.arm import arm_for, read_acceleration_limits
    from dmpctl.robot.model import load_robot
    from dmpctl.robot.store import stored_robot

    if robot is not None:
        model = load_robot(robot)
    else:
        model = None if name is None else stored_robot(open_library(library_path), name)
    if model is None:
        for value, word in (
            (ee_frame, "--ee-frame"),
            (acc_limits, "--acc-limits"),
            (ee_csv, "--ee-csv"),
        ):
            if value is not None:
                raise UsageError(
                    f"{word} needs a robot (--robot, or one stored with the primitive)"
                )
        return None
    acc = None if acc_limits is None else read_acceleration_limits(acc_limits)
    return arm_for(model, names, ee_frame, acc)
