"""A task (:mod:`dmpctl.tasks`) executed by a robot arm: ``compose --robot [--obstacle]``.

Every step of a task shares its dimensions, so a task is either in the arm's joints or
in its tool's pose:

* **joint-space steps** (the primitives' dimensions are the arm's joints): with
  obstacles (the robot's base frame) every step's rollout gets the links' avoidance
  term (:class:`dmpctl.robot.avoid.ArmAvoidance`, Maciejewski and Klein: the tool held
  on the path it takes without obstacles, the links cleared in its Jacobian's null
  space), added to the step's own coupling terms; the task is composed once more
  without it for the tool's deviation;
* **Cartesian steps** (a pose task): the tool's composed trajectory is executed by the
  joints by differential inverse kinematics (:func:`dmpctl.robot.ik.in_joint_space`),
  one path over the whole task, so each step's joints start where the previous step's
  ended; the first step's from the start configuration (``--start-joints``, default the
  model's neutral pose); with obstacles the links are kept clear in the null space.

The summary adds to the task's: the links' clearance (``link_clearance`` {min, link,
obstacle}, ``collision``; each step's own, while it runs, in its entry of ``steps``),
``ee_deviation`` (joint-space steps) or the inverse kinematics' tracking error
(``ik_error``: the largest position error, metres, and rotation error, radians, over the
task's samples), and the arm's limits judged.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dmpctl.core.primitive import Primitive
from dmpctl.core.trajectory import Trajectory

if TYPE_CHECKING:
    from dmpctl.jobs.avoid import Avoidance
    from dmpctl.robot.arm import Arm
    from dmpctl.tasks.model import Task
    from dmpctl.tasks.result import Composition


@dataclass(frozen=True)
class ArmTask:
    """A task on an arm.

    composition : the task as its primitives composed it (a pose task: the tool's pose)
    joints : the arm's joints (n_steps, n_joints) on the task's grid (joint-space steps:
        the composition's own trajectory)
    summary : what the task's summary gets besides the composition's (its own for a
        pose task: the tool's summary goes under ``tool``)
    in_joints : the steps were joint-space ones
    steps : with obstacles, per step the links' ``link_clearance`` ({min, link, obstacle})
        while it runs (from its first sample to its hand-over), else empty
    """

    composition: Composition
    joints: Trajectory
    summary: dict
    in_joints: bool
    steps: tuple[dict, ...] = ()


def compose_on_arm(
    task: Task,
    prims: Mapping[str, Primitive],
    arm: Arm,
    avoid: Avoidance | None = None,
    q0: np.ndarray | None = None,
) -> ArmTask:
    """``task`` composed (:func:`dmpctl.tasks.sequence.compose`) and executed by ``arm``
    around ``avoid``'s obstacles (None: none); ``q0``: a pose task's start configuration
    (None: the model's neutral pose). The arm's limits are judged by the caller."""
    from dmpctl.tasks.sequence import check_steps, compose

    links = None if avoid is None else avoid.for_arm(arm)
    names = check_steps(task, prims)
    if tuple(names) == tuple(arm.joints):
        if links is None:
            result = compose(task, prims)
            return ArmTask(result, result.trajectory, {}, True)
        result = compose(task, prims, every=links.terms())
        bare = compose(task, prims).trajectory
        summary = links.summary(result.trajectory.x, bare.x)
        steps = _step_clearances(result, links, result.trajectory)
        return ArmTask(result, result.trajectory, summary, True, steps)
    result = compose(task, prims)
    joints, summary = _through_ik(result, arm, q0, links)
    steps = () if links is None else _step_clearances(result, links, joints)
    return ArmTask(result, joints, summary, False, steps)


def _step_clearances(result: Composition, links, joints: Trajectory) -> tuple[dict, ...]:
    """Per step of ``result``: the links' clearance of ``joints`` while it runs."""
    from dmpctl.robot.avoid import clearance_summary

    t = joints.t
    out = []
    for step in result.steps:
        sel = (t >= step.t_start - 1e-12) & (t <= step.t_end + 1e-12)
        out.append(clearance_summary(links.columns(joints.x[sel][None]))["link_clearance"])
    return tuple(out)


def _through_ik(result: Composition, arm: Arm, q0, links) -> tuple[Trajectory, dict]:
    """The composed tool pose executed by ``arm``'s joints (inverse kinematics)."""
    from dmpctl.core.primitive import Rollout
    from dmpctl.errors import DataError
    from dmpctl.robot.ik import in_joint_space

    at = result.orientation_at
    if at is None:
        raise DataError(
            f"the task's dimensions ({', '.join(result.names)}) are neither the robot's "
            f"joints nor a pose"
        )
    traj = result.trajectory
    cols = [result.names.index(p) for p in result.points]
    path = Trajectory(traj.t, traj.x[:, cols], traj.v[:, cols], traj.a[:, cols], result.points)
    tool = Rollout(traj, path, orientation=traj.x[:, at : at + 4], orientation_at=at)
    joints, summary = in_joint_space(arm, tool, q0, links)
    return joints.traj, summary
