"""A Cartesian run executed by a robot's joints is broken when the joints miss the pose
(dmpctl.jobs.arm_rows.judge_arm): its within_limits says so, and it is counted once."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from dmpctl.jobs.arm_rows import judge_arm, tally_arm
from dmpctl.jobs.generalize import Part
from dmpctl.jobs.summary import empty_runs
from dmpctl.robot.ik import REACH


def test_a_run_whose_joints_miss_the_pose_is_not_within_the_limits():
    runs = empty_runs(4, 3)
    runs.extra = {
        "joints_within_limits": np.array([1.0, 0.0, 1.0, 1.0]),
        # run 1 misses and breaks a joint limit, run 2 misses by position, 3 by rotation
        "ik_max_position_error": np.array([1e-4, 1e-4, 0.2, REACH[0]]),
        "ik_max_rotation_error": np.array([1e-3, 0.5, 1e-3, 2 * REACH[1]]),
        "collision": np.array([0.0, 0.0, 1.0, 0.0]),
        "link_clearance_link": np.array(["", "", "l2", ""], dtype=object),
    }
    judge_arm(SimpleNamespace(joints=object()), runs)
    assert runs.within_limits.tolist() == [True, False, False, False]
    part = Part(0, runs.n_runs, runs.broken)
    tally_arm(runs, 10, part)
    assert part.broken == 3  # each broken run once: run 2 misses and collides
    assert part.first_break == "run 12: link l2 enters an obstacle"
    assert part.maxima["ik_max_position_error"] == (0.2, 12)
    assert part.maxima["ik_max_rotation_error"] == (0.5, 11)
