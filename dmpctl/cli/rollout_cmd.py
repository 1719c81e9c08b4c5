"""``dmpctl rollout``: one primitive out as a trajectory."""

from __future__ import annotations

import click

from dmpctl.cli.options import (
    complete_primitives,
    echo_json,
    limit_options,
    load_stored,
    obstacle_options,
    trajectory_output_options,
)
from dmpctl.cli.robot_options import raise_if_broken, robot_trajectory_outputs
from dmpctl.cli.rollout_options import pop_kind_values, request_from, request_options
from dmpctl.cli.ros_options import ros_output_options


@click.command("rollout")
@click.argument("name", shell_complete=complete_primitives)
@request_options
@click.option(
    "--hold",
    type=float,
    default=0.0,
    metavar="S",
    help="Go on for S seconds after the movement's duration (at rest at the goal).",
)
@trajectory_output_options
@ros_output_options
@obstacle_options
@limit_options
@robot_trajectory_outputs(**{"obstacle_args.path": "the --obstacles file"})
def rollout(
    name,
    output,
    rrd,
    demo_path,
    ros_args,
    obstacle_args,
    limit_args,
    robot_args,
    ee_csv,
    as_json,
    library_path,
    hold,
    **kw,
):
    """Roll a primitive out to a new start, goal and duration.

    Without -o, --rrd or --json the trajectory goes to stdout as CSV (columns
    t, then <dim>, <dim>_vel, <dim>_acc per dimension). Exit code 3: the
    rollout broke a --max-vel/--max-acc limit (or a limit of its robot).

    \b
    Rhythmic primitives take --cycles or --duration, --amplitude, --anchor
    (or --goal: the centre of the oscillation), --period (or --tau);
    Cartesian ones a position --goal x,y,z and --goal-quat w,x,y,z, and write
    PoseStamped to .mcap. Limits apply to the position of a pose. Obstacles are
    for discrete primitives (joint or task space).

    \b
    For a robot: -o traj.mcap --message joint-trajectory writes one
    trajectory_msgs/JointTrajectory, -o goal.yaml a FollowJointTrajectory goal
    (ros2 action send_goal /<controller>/follow_joint_trajectory
    control_msgs/action/FollowJointTrajectory "$(cat goal.yaml)"); --topic,
    --frame and --stamp set up the .mcap (default: the recording's frame and start).

    \b
    Examples:
      dmpctl rollout arm_reach --goal panda_joint1=0.4 -o reach.csv
      dmpctl rollout s_1 --goal 0.03,0.02 --duration 2 --json
      dmpctl rollout arm_reach --tau 2 -o slow.mcap --rrd slow.rrd
      dmpctl rollout wiping --cycles 10 --amplitude 1.5 -o wipe.csv
      dmpctl rollout ee_pose --goal z=0.3 --goal-quat 0,1,0,0 -o pose.mcap
      dmpctl rollout s_1 --obstacle 0.01,0.01,r=0.004 --json
      dmpctl rollout arm_reach --hold 2 -o reach.csv     # 2 s at rest after the reach
      dmpctl rollout arm_reach -o reach.mcap --message joint-trajectory --stamp now
      dmpctl rollout arm_reach --goal panda_joint1=0.5 -o goal.yaml --max-points 50
      dmpctl rollout reach --robot panda --json --rrd reach.rrd --ee-csv ee.csv

    \b
    With a robot (--robot, or the one learn --robot stored) every joint is
    checked against its URDF position and velocity limits too, and --json
    gives the end effector's final pose (ee_final) and path length. With a
    robot, --obstacle is in its base frame and the links avoid it (the end
    effector kept on course in the null space of its Jacobian, Maciejewski
    and Klein 1985): --json gives link_clearance (min, link, obstacle) and
    ee_deviation; a run whose links enter an obstacle exits with code 3.
    A Cartesian primitive with --robot is executed by its joints (differential
    inverse kinematics from --start-joints, else the joints recorded with its
    demonstration, else a start it finds): the outputs are the joints', and
    --json gives the IK's largest errors (ik_error) and the links' clearance.
    """
    from dmpctl.cli.outputs import output_kind, write_trajectory
    from dmpctl.cli.ros_options import recorded_origin
    from dmpctl.jobs.rollout import roll, roll_in_joints

    kind = output_kind(output, ("csv", "mcap", "yaml"))
    ros = ros_args.for_output(kind)
    options = pop_kind_values(kw)
    prim, meta = load_stored(library_path, name)  # one read: the primitive and its robot
    limits = limit_args.limits(prim)
    avoid = obstacle_args.avoidance()
    request = request_from(prim, options=options, **kw)
    pose_arm = robot_args.pose_arm(prim.names, library_path, name, prim.point_names, meta)
    robot_args.check_start_used(pose_arm is not None)
    arm = pose_arm or robot_args.arm(library_path, name, prim.names, ee_csv, meta)
    fit = limit_args.fit_limits
    if pose_arm is None:
        done = roll(prim, request, limits=limits, fit_limits=fit, avoid=avoid, arm=arm, hold=hold)
    else:  # a pose executed by the robot's joints
        done = roll(prim, request, limits=limits, fit_limits=fit, hold=hold)
        q0 = robot_args.start(pose_arm, library_path, name, meta)
        done = roll_in_joints(done, pose_arm, q0, avoid)
    if kind is None and not rrd and not as_json and ee_csv != "-":
        kind, output = "csv", "-"  # the one output on stdout, unless --ee-csv - is
    if kind is not None:
        origin = recorded_origin(library_path, name) if ros.needs_origin(kind) else (None, None)
        write_trajectory(kind, output, done.rollout, ros, origin)
    if ee_csv:
        from dmpctl.robot.outputs import write_ee_csv

        write_ee_csv(ee_csv, arm, done.rollout.path.t, done.rollout.path.x)
    if rrd:
        _write_rrd(rrd, name, done.rollout, demo_path, avoid, arm)
    if as_json:
        echo_json({"name": name, "kind": prim.kind, **done.summary})
    raise_if_broken(name, done.summary, "the rollout")


def _write_rrd(path, name, r, demo_path, avoid, arm) -> None:
    from dmpctl.cli.outputs import load_demo
    from dmpctl.viz.rerun_log import write_rrd

    obstacles = None if avoid is None else avoid.obstacles
    write_rrd(
        path,
        [r.path],
        demo=load_demo(demo_path) if demo_path else None,
        labels=[name],
        poses=None if r.orientation is None else [(r.path.x, r.orientation)],
        obstacles=None if obstacles is None else obstacles.centers,
        obstacle_radii=None if obstacles is None else obstacles.radii,
        robot=None if arm is None else (arm, [r.path]),
    )
