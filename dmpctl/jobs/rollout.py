"""One rollout as ``dmpctl rollout`` runs it: avoidance, limits, the summary."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from dmpctl.core.batch import Limits
from dmpctl.core.caps import WAIT
from dmpctl.core.primitive import Primitive, Rollout, RolloutRequest
from dmpctl.errors import DmpctlWarning, UsageError
from dmpctl.jobs.avoid import Avoidance
from dmpctl.jobs.summary import continuous_peaks, rollout_summary, scale_for_limits

if TYPE_CHECKING:
    from dmpctl.robot.arm import Arm


@dataclass(frozen=True)
class Rolled:
    """A rollout and its summary (what ``rollout --json`` prints, without name and kind)."""

    rollout: Rollout
    summary: dict


def limits_for(prim: Primitive, max_vel=None, max_acc=None) -> Limits:
    """Velocity and acceleration limits over ``prim``'s point coordinates (one value or each)."""
    return Limits.from_values(len(prim.point_names), max_vel, max_acc)


def roll(
    prim: Primitive,
    request: RolloutRequest,
    *,
    limits: Limits | None = None,
    fit_limits: bool = False,
    avoid: Avoidance | None = None,
    hold: float = 0.0,
    arm: Arm | None = None,
) -> Rolled:
    """Roll ``prim`` out as ``request`` asks, around obstacles and within limits.

    Limits are judged on the peaks of the continuous trajectory
    (:func:`~dmpctl.jobs.summary.continuous_peaks`). With ``fit_limits`` a rollout
    that breaks a limit is stretched in time to the shortest timing within them
    (a given start velocity cannot be stretched); with obstacles the stretched
    rollout is not an exact rescaling, so its summary is measured again. With a robot
    ``arm`` its joint limits are added to ``limits`` (a position limit cannot be
    fitted) and the summary gives the end effector's final pose and path length.

    ``hold``: seconds the rollout goes on after the movement's duration (as a task
    step's hold: a discrete movement rests at its goal, a rhythmic one oscillates
    on), after any stretch; the limits hold over the whole rollout, and the
    summary's ``final_error`` is at its end.
    """
    limits = limits or limits_for(prim)
    if not (math.isfinite(hold) and hold >= 0):
        raise UsageError(f"hold must be zero or positive, got {hold!r}")
    if hold and request.t_end is not None:
        raise UsageError("give hold or t_end, not both")
    if arm is not None:
        limits = arm.limits(limits)
    if avoid is not None and arm is not None:
        if fit_limits:
            raise UsageError("fitting to the limits is not available with a robot's obstacles")
        avoid = avoid.for_arm(arm)  # the links steered, the obstacles in the robot's base frame
    rolled = _measured(prim, request, limits, avoid, hold)
    broken = {b["limit"] for b in rolled.summary.get("limits_broken", ())}
    if fit_limits and limits.active and broken & {"velocity", "acceleration"}:
        if request.v0 is not None:
            raise UsageError("fitting to the limits cannot stretch a given start velocity")
        factor = scale_for_limits(limits, rolled.summary)
        rolled = _measured(prim, request.stretched(factor), limits, avoid, hold)
    if arm is not None:
        rolled.summary.update(arm.summary(rolled.rollout.path.x, limits))
    return rolled


def roll_in_joints(rolled: Rolled, arm: Arm, q0=None, avoid: Avoidance | None = None) -> Rolled:
    """A Cartesian rollout executed by ``arm``'s joints from ``q0`` (None: neutral), the
    links clear of ``avoid``'s obstacles (:func:`dmpctl.robot.ik.in_joint_space`)."""
    from dmpctl.robot.ik import in_joint_space

    links = None if avoid is None else avoid.for_arm(arm)
    joints, summary = in_joint_space(arm, rolled.rollout, q0, links)
    if q0 is not None:
        _warn_start_jump(arm, np.asarray(q0, dtype=float), joints.path.x[0])
    return Rolled(joints, {**summary, "tool": rolled.summary})


def _warn_start_jump(arm: Arm, q0: np.ndarray, first: np.ndarray) -> None:
    """Warn when the IK's first sample is not ``q0``: those joints do not put the tool at
    the rollout's start pose, and a controller would jump between them at t = 0."""
    jump = np.abs(first - q0)
    k = int(np.argmax(jump))
    if jump[k] > 1e-4:  # radians (metres for a prismatic joint): what a controller notices
        warnings.warn(
            f"the joints start {jump[k]:.3g} rad from the start joints ({arm.joints[k]}): "
            "they do not put the tool at the rollout's start pose; give the tool's start "
            "(--start, --start-quat) as the pose of those joints",
            DmpctlWarning,
            stacklevel=2,
        )


def _measured(prim, request: RolloutRequest, limits: Limits, avoid, hold: float) -> Rolled:
    """``request`` rolled out (``avoid``'s coupling terms added) and summarized, its peaks
    those of the continuous trajectory; ``avoid`` (:class:`~dmpctl.jobs.avoid.Avoidance`
    or a robot's :class:`~dmpctl.robot.avoid.ArmAvoidance`) reports on the rollout."""
    T = float(prim.movement_duration(request))
    if hold:
        WAIT.check(hold, "hold", UsageError)
        request = replace(request, t_end=T + hold)
    coupled = request
    if avoid is not None:
        coupled = replace(request, couplings=request.couplings + avoid.terms(prim))
    r = prim.rollout(coupled)
    pv, pa, _ = continuous_peaks(prim, coupled, r)
    summary = rollout_summary(prim, r, limits, (pv, pa))
    if hold:  # the movement's duration, then the time at rest after it
        summary = {**summary, "duration": T, "hold": float(r.path.t[-1]) - T}
    if avoid is not None:
        summary.update(avoid.report(prim, request, r))
    return Rolled(r, summary)
