"""``dmpctl compose``: a task (a TOML file or a stored task) rolled out as one trajectory."""

from __future__ import annotations

import os

import click

from dmpctl.cli.options import (
    echo_json,
    name_completer,
    obstacle_options,
    open_library,
    trajectory_output_options,
)
from dmpctl.cli.robot_options import raise_if_broken, robot_trajectory_outputs
from dmpctl.cli.ros_options import ros_output_options
from dmpctl.errors import UsageError

TASKS = {"namespace": "tasks"}


def is_task_file(target: str) -> bool:
    """A task file (``-``, an existing file, a path, ``*.toml``) rather than a stored task."""
    return (
        target == "-"
        or target.lower().endswith(".toml")
        or "/" in target
        or os.sep in target
        or os.path.isfile(target)
    )


def load_target(lib, target: str):
    """``(task, names, primitives, label, source meta)`` of a task file or a stored task."""
    from dmpctl.tasks.sequence import check_steps
    from dmpctl.tasks.store import load_primitives, load_stored_task
    from dmpctl.tasks.taskfile import read_task_file

    if is_task_file(target):
        from dmpctl.tasks.pick import resolve_picks

        task, _ = resolve_picks(lib, read_task_file(target))
        prims = load_primitives(lib, task)
        names = check_steps(task, prims)  # before anything is rolled out
        label = task.name or (
            "task" if target == "-" else os.path.splitext(os.path.basename(target))[0]
        )
        return task, names, prims, label, _file_source(target)
    from dmpctl.storage import check_name

    check_name(target)
    task, names, prims = load_stored_task(lib, target)
    return task, names, prims, target, {"task": target}


def _file_source(path: str) -> dict:
    if path == "-":
        return {"path": "-"}
    import hashlib

    with open(path, "rb") as fh:
        digest = hashlib.sha256(fh.read()).hexdigest()
    return {"path": path, "sha256": digest}


@click.command("compose")
@click.argument("task", shell_complete=name_completer("tasks", files=True))
@trajectory_output_options
@ros_output_options
@click.option("--save", "save_name", metavar="NAME", help="Store the task in the library as NAME.")
@click.option("--replace", is_flag=True, help="With --save: overwrite a stored task of that name.")
@click.option("--tag", "tags", multiple=True, help="With --save: tag to store (repeatable).")
@obstacle_options
@robot_trajectory_outputs(task="the task file", **{"obstacle_args.path": "the --obstacles file"})
def compose(
    task,
    output,
    rrd,
    demo_path,
    ros_args,
    save_name,
    replace,
    tags,
    as_json,
    library_path,
    robot_args,
    ee_csv,
    obstacle_args,
):
    """Roll a task out into one continuous trajectory.

    TASK is a task file (TOML, - for stdin) or the name of a task stored in the
    library (with --save, or by learn --segment). Each step starts from the
    state (position and velocity) where the previous one handed over; with
    [task] blend = B the hand-over's acceleration and jerk jumps are spread over
    B seconds, so acceleration and jerk are continuous too. Without -o, --rrd, --json or --save the
    trajectory goes to stdout as CSV (t, then <dim>, <dim>_vel, <dim>_acc).
    --json prints a summary with the largest jumps at each hand-over.

    \b
    Examples:
      dmpctl compose examples/pour_new_cup.toml -o pour.csv --json
      dmpctl compose examples/pour_new_cup.toml --save pour_new_cup
      dmpctl compose pour --rrd pour.rrd --demo sample_data/pour.csv
      dmpctl compose pour -o pour.mcap --message joint-trajectory --stamp now
      dmpctl compose pour --robot panda --json --rrd pour.rrd

    \b
    With a robot (--robot, or the one stored with the first step's
    primitive) the composed trajectory is checked against its joints'
    position and velocity limits (and --acc-limits); a broken one exits
    with 3. --json then gives the end effector's final pose and path length.
    With a robot, --obstacle is in its base frame and the links avoid it: in a
    task of joint-space steps every step is steered (the end effector kept on
    course, as for rollout), --json gives link_clearance and ee_deviation; a
    task of Cartesian steps is executed by the joints (inverse kinematics from
    --start-joints, each step from the joints where the previous one ended):
    the outputs are the joints', --json gives ik_error, link_clearance and the
    tool's summary under tool. A run whose links enter an obstacle exits with 3.
    """
    from dmpctl.catalog import created_timestamp
    from dmpctl.cli.outputs import load_demo, output_kind
    from dmpctl.storage import check_name
    from dmpctl.tasks.store import save_task, task_meta

    kind = output_kind(output, ("csv", "mcap", "yaml"))
    ros = ros_args.for_output(kind)
    lib = open_library(library_path)
    if save_name is not None and not replace and lib.exists(check_name(save_name), **TASKS):
        from dmpctl.storage import EntryExistsError

        raise EntryExistsError(
            f"task {save_name!r} already exists in {lib.path} (use --replace to overwrite it)"
        )
    spec, names, prims, label, source = load_target(lib, task)
    first = spec.steps[0].primitive if lib.exists(spec.steps[0].primitive) else None
    pose_arm = _pose_arm(robot_args, names, library_path, spec, lib)  # a pose task: the joints
    robot_args.check_start_used(pose_arm is not None)
    arm = pose_arm or robot_args.arm(library_path, first, names, ee_csv)
    avoid = obstacle_args.avoidance()
    if avoid is not None and arm is None:
        raise UsageError(
            "--obstacle is for a robot's links: give --robot (a step's own obstacles go in "
            "the task file)"
        )
    start = None if pose_arm is None else robot_args.start(pose_arm, library_path, first)
    result, joints, summary = _composed(spec, prims, arm, avoid, start, save_name or label)
    traj = result.trajectory
    if kind is None and not rrd and not as_json and save_name is None and ee_csv != "-":
        kind, output = "csv", "-"  # the one output on stdout, unless --ee-csv - is
    if kind is not None:
        _write(kind, output, result, joints, ros, (lib, spec))
    if rrd:
        from dmpctl.viz.rerun_log import write_rrd

        demo = load_demo(demo_path) if demo_path else None
        kw = _rrd_obstacles(spec, result, avoid)
        if arm is not None:
            kw["robot"] = (arm, [joints])
        write_rrd(rrd, [traj], demo=demo, labels=[save_name or label], **kw)
    if ee_csv:
        from dmpctl.robot.outputs import write_ee_csv

        write_ee_csv(ee_csv, arm, joints.t, joints.x)
    if as_json:
        echo_json(summary)
    elif output != "-":
        jumps = result.max_jumps()
        click.echo(
            f"composed {label}: {len(spec.steps)} steps, {traj.t[-1]:.3f} s; largest jump at a "
            f"hand-over: position {jumps['position']:.3g}, velocity {jumps['velocity']:.3g}, "
            f"acceleration {jumps['acceleration']:.3g}",
            err=True,
        )
    raise_if_broken(label, summary, "the task")
    # saved only once it is judged within its limits: a failing command changes nothing
    if save_name is not None:
        meta = task_meta(created=created_timestamp(), source=source, tags=tags)
        save_task(
            lib,
            save_name,
            spec,
            names,
            float(traj.t[-1]),
            meta,
            replace=replace,
            point_names=result.points,
        )
        click.echo(
            f"stored task {save_name}: {len(spec.steps)} steps, {traj.t[-1]:.3f} s", err=True
        )


def _pose_arm(robot_args, names, library_path, spec, lib):
    """The arm executing a pose task (:meth:`RobotArgs.pose_arm`), every step's primitive
    checked: each must be in the robot's base frame and all learned for the same link."""
    steps = [p for p in dict.fromkeys(s.primitive for s in spec.steps) if lib.exists(p)]
    arms = {p: robot_args.pose_arm(names, library_path, p) for p in steps or [None]}
    frames = {p: a.frame for p, a in arms.items() if a is not None}
    if len(set(frames.values())) > 1:
        learned = ", ".join(f"{p}: {f}" for p, f in frames.items())
        raise UsageError(
            f"the task's steps were learned for different links ({learned}): give --ee-frame"
        )
    return next(iter(arms.values()))


def _composed(spec, prims, arm, avoid, start, label: str):
    """The composition, the trajectory of the arm's joints (the composition's without an
    arm) and the task's summary; ``start``: a pose task's start joints (None: found)."""
    if arm is None:
        from dmpctl.tasks.sequence import compose as run_task

        result = run_task(spec, prims)
        return result, result.trajectory, result.summary(label)
    from dmpctl.jobs.arm_task import compose_on_arm

    done = compose_on_arm(spec, prims, arm, avoid, start)
    summary = done.composition.summary(label)
    for step, clearance in zip(summary["steps"], done.steps, strict=False):
        step["link_clearance"] = clearance
    if not done.in_joints:  # the joints' summary; the tool's as the primitives composed it
        return done.composition, done.joints, {"task": label, **done.summary, "tool": summary}
    from dmpctl.core.batch import Limits

    summary.update(done.summary)
    summary.update(arm.judged(done.joints, arm.limits(Limits.from_values(len(arm.joints)))))
    return done.composition, done.joints, summary


def _rrd_obstacles(spec, result, avoid) -> dict:
    """The obstacles to draw: the steps' own (2-D or 3-D points) and a robot's."""
    import numpy as np

    kw: dict = {}
    obstacles = [o for s in spec.steps for o in s.obstacles]
    if obstacles and len(result.points) in (2, 3):
        o = np.array(obstacles)
        kw = {"obstacles": o[:, :-1], "obstacle_radii": o[:, -1]}
    if avoid is not None:  # in the robot's base frame, which the scene's origin is
        o = avoid.obstacles
        kw = {"obstacles": o.centers, "obstacle_radii": o.radii}
    return kw


def _write(kind: str, output: str, result, joints, ros, where) -> None:
    """The composed trajectory (with a robot: its ``joints``) to ``output``; the first
    step's recording gives the defaults. ``where``: the library and the task."""
    from dmpctl.catalog import recorded_origin
    from dmpctl.cli.outputs import write_trajectory
    from dmpctl.core.primitive import Rollout

    lib, spec = where
    trajectory = kind == "yaml" or ros.message == "joint-trajectory"
    if trajectory and joints is result.trajectory and result.points != result.names:
        raise UsageError("a pose task's trajectory is not a joint trajectory: write it as .csv")
    origin = (None, None)
    if ros.needs_origin(kind):
        origin = recorded_origin(lib.get(spec.steps[0].primitive).meta)
    write_trajectory(kind, output, Rollout(joints, joints), ros, origin)
