"""What a robot adds to a ``generalize`` job's rows (:mod:`dmpctl.jobs.generalize`).

* a joint-space primitive's robot (``Sweep.arm``): the end effector's final pose and path
  length (:data:`dmpctl.robot.arm.EE_COLUMNS`), and with obstacles the links' clearance
  and the tool's deviation from the unperturbed run
  (:meth:`dmpctl.robot.avoid.ArmAvoidance.columns`);
* a Cartesian primitive executed by a robot's joints (``Sweep.joints``,
  :class:`dmpctl.robot.ik.InJoints`): the inverse kinematics' tracking error, the joints'
  limits judged and, with obstacles, the links' clearance.

A run whose links enter an obstacle (``collision``) counts among the runs that break a
limit, as does one whose joints break a joint limit (its ``within_limits`` is false) and
one whose joints miss the tool's pose by more than :data:`dmpctl.robot.ik.REACH`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from dmpctl.core.primitive import BatchRequest, BatchRollout, Primitive
from dmpctl.jobs.summary import Runs


def set_columns(runs: Runs, sel, columns: Mapping[str, np.ndarray]) -> None:
    """Rows ``sel`` of the extra columns ``columns`` (names: dtype object, else numbers)."""
    for key, values in columns.items():
        default = np.full(runs.n_runs, "" if values.dtype == object else np.nan, values.dtype)
        runs.extra.setdefault(key, default)[sel] = values


def fill_arm(prim: Primitive, sweep, runs: Runs, sel, request: BatchRequest, b: BatchRollout):
    """The robot's columns of rows ``sel`` (rolled out as ``b`` from ``request``); the
    joints executing ``b`` (``sweep.joints``), else None."""
    if sweep.arm is not None and sweep.avoid is not None:
        bare = prim.rollout_batch(replace(request, couplings=())).path.x
        set_columns(runs, sel, sweep.avoid.for_arm(sweep.arm).columns(b.path.x, bare))
    if sweep.arm is not None:
        set_columns(runs, sel, sweep.arm.columns(b.path.x))
    if sweep.joints is None:
        return None
    joints, columns, why = sweep.joints.columns(b)
    set_columns(runs, sel, columns)
    runs.breaks.update({int(sel[i]): text for i, text in why.items()})
    return joints


def judge_arm(sweep, runs: Runs) -> None:
    """After the limits are judged: a run whose joints break a limit is not within them."""
    if sweep.joints is not None:
        runs.within_limits &= runs.extra["joints_within_limits"] > 0


def tally_arm(runs: Runs, first_run: int, part: Any) -> None:
    """Add to ``part`` (a :class:`~dmpctl.jobs.generalize.Part` of runs from ``first_run``)
    the runs whose links enter an obstacle or whose joints miss the tool's pose (and, if it
    has none yet, the first of them in words) and the largest tracking errors
    (:data:`dmpctl.robot.ik.IK_COLUMNS`)."""
    counted = runs.within_limits.copy()  # a run broken anyway is not counted again
    if "collision" in runs.extra:
        hit = runs.extra["collision"] > 0
        part.broken += int((hit & counted).sum())
        counted &= ~hit
        if hit.any() and part.first_break is None:
            i = int(np.argmax(hit))
            link = runs.extra["link_clearance_link"][i]
            part.first_break = f"run {first_run + i}: link {link} enters an obstacle"
    if "ik_max_position_error" in runs.extra and runs.n_runs:
        from dmpctl.robot.ik import IK_COLUMNS, REACH

        pos, rot = (runs.extra[key] for key in IK_COLUMNS)
        missed = (pos > REACH[0]) | (rot > REACH[1])
        part.broken += int((missed & counted).sum())
        if missed.any() and part.first_break is None:
            i = int(np.argmax(missed))
            part.first_break = (
                f"run {first_run + i}: the joints miss the tool's pose by {pos[i]:.3g} m, "
                f"{rot[i]:.3g} rad"
            )
        for key in IK_COLUMNS:
            i = int(np.argmax(runs.extra[key]))
            part.maxima[key] = (float(runs.extra[key][i]), first_run + i)
