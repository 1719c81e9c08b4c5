"""The runs of a ``generalize`` job: starts, goals, durations and what is judged.

A :class:`Sweep` is plain values (arrays, limits, a robot's description), so that a job's
parts travel to Dask workers as they are; :mod:`dmpctl.jobs.generalize` runs it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from dmpctl.core.batch import Limits
from dmpctl.core.primitive import BatchRequest, Primitive
from dmpctl.errors import DataError, UsageError
from dmpctl.jobs.avoid import Avoidance
from dmpctl.jobs.summary import Runs

if TYPE_CHECKING:
    from dmpctl.robot.arm import Arm
    from dmpctl.robot.ik import InJoints


@dataclass(frozen=True)
class Sweep:
    """The runs of a job: run i goes from ``starts[i]`` to ``goals[i]`` in ``durations[i]`` s.

    starts : (n_runs, n_points), or (1, n_points) for one start shared by every run, or
        None: the kind's own start (the learned one; a rhythmic primitive's on its cycle)
    goals : (n_runs, n_points) (a rhythmic primitive's goal is its anchor), or a
        :class:`~dmpctl.jobs.grid.GoalGrid` of as many rows
    durations : (n_runs,) seconds, or None: every run at the kind's own timing (the
        learned duration; a rhythmic primitive's cycles of its period)
    dt, options : as in :class:`~dmpctl.core.primitive.BatchRequest`, shared
    limits, fit_limits : judge every run against the limits; stretch those that break one
    avoid : obstacle avoidance (no fitting to limits with it: not an exact rescaling)
    chunk : runs integrated at once
    arm : a robot (:class:`dmpctl.robot.arm.Arm`) whose joints the dimensions are: its
        limits belong in ``limits`` (``arm.limits``); every run gets its end effector's
        final pose and path length (``dmpctl.robot.arm.EE_COLUMNS``)
    joints : a Cartesian primitive's runs executed by a robot's joints
        (:class:`dmpctl.robot.ik.InJoints`): every run gets the inverse kinematics'
        tracking error, the joints' limits judged (a run that breaks one is not within
        its limits) and, with its obstacles, the links' clearance
    """

    starts: np.ndarray | None
    goals: np.ndarray
    durations: np.ndarray | None
    limits: Limits
    dt: float | None = None
    options: Mapping = field(default_factory=dict)
    fit_limits: bool = False
    avoid: Avoidance | None = None
    chunk: int = 64
    arm: Arm | None = None
    joints: InJoints | None = None

    def __post_init__(self) -> None:
        if self.chunk < 1:
            raise UsageError(f"chunk must be at least 1, got {self.chunk}")
        if self.dt is not None and not (math.isfinite(self.dt) and self.dt > 0):
            raise UsageError(f"dt must be positive, got {self.dt!r}")
        if self.durations is not None:
            bad = ~(np.isfinite(self.durations) & (self.durations > 0))
            if bad.any():
                i = int(np.argmax(bad))
                raise DataError(
                    f"duration of run {i} must be positive, got {float(self.durations[i])!r}"
                )
        if self.avoid is not None and self.fit_limits:
            raise UsageError("fitting to the limits is not available with obstacles")
        if self.starts is not None and self.starts.shape[0] not in (1, self.goals.shape[0]):
            raise UsageError(
                f"{self.starts.shape[0]} starts for {self.goals.shape[0]} goals: "
                "give one start or one per goal"
            )

    @property
    def n_runs(self) -> int:
        return int(self.goals.shape[0])

    def run_names(self, prim: Primitive) -> tuple[str, ...]:
        """The dimensions of the trajectories written: the joints' when :attr:`joints`
        executes the runs, else the primitive's."""
        return tuple(prim.names) if self.joints is None else tuple(self.joints.arm.joints)

    def built(self) -> Sweep:
        """With the goals as an array (a :class:`~dmpctl.jobs.grid.GoalGrid` built, in the task)."""
        from dmpctl.jobs.grid import materialized

        return replace(self, goals=materialized(self.goals))

    def part(self, lo: int, hi: int) -> Sweep:
        """Runs ``lo ... hi - 1`` (a goal grid's part stays a grid)."""
        starts = self.starts
        if starts is not None and starts.shape[0] > 1:
            starts = starts[lo:hi]
        durations = None if self.durations is None else self.durations[lo:hi]
        return replace(self, starts=starts, goals=self.goals[lo:hi], durations=durations)

    def request(self, sel, couplings: tuple, runs: Runs | None = None) -> BatchRequest:
        """The batch of runs ``sel`` (indices or a slice; one timing). ``runs``: after fitting."""
        first = sel.start if isinstance(sel, slice) else int(sel[0])
        # fitting to limits changes the timing only
        starts, goals = self.starts, self.goals
        duration = None
        if self.durations is not None:
            duration = float((self.durations if runs is None else runs.duration)[first])
        if starts is not None and starts.shape[0] > 1:
            starts = starts[sel]
        return BatchRequest(
            starts=starts,
            goals=goals[sel],
            duration=duration,
            time_scale=1.0 if runs is None else float(runs.time_scale[first]),
            dt=self.dt,
            options=self.options,
            couplings=couplings,
        )
