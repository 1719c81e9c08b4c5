"""What composing a task gives: one trajectory, per-step results and the hand-overs."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dmpctl.core.batch import Envelope, envelope, max_oversampling
from dmpctl.core.trajectory import Trajectory


@dataclass(frozen=True)
class StepResult:
    """What one step did (times in seconds from the task's start).

    ``start`` is over the trajectory's columns (``names``), ``goal`` over the point
    coordinates (None for a movement without a goal, a rhythmic one); ``info`` holds
    the kind's own summary entries of the step's rollout (a rhythmic one: ``period``
    and ``anchor``; a pose: ``final_angle_error``, ...).
    """

    index: int  # 0-based
    primitive: str
    t_start: float  # its rollout starts (the hand-over into it)
    t_move_end: float  # t_start + duration
    t_end: float  # the next step takes over (or the task ends)
    duration: float
    start: np.ndarray
    goal: np.ndarray | None
    final_error: float | None  # max |x(t_end) - goal| over the point coordinates
    min_clearance: float | None = None  # to the step's obstacles' surfaces
    info: Mapping[str, Any] = field(default_factory=dict)

    def to_json(self, names: Sequence[str], point_names: Sequence[str]) -> dict[str, Any]:
        goal = (
            None if self.goal is None else dict(zip(point_names, self.goal.tolist(), strict=True))
        )
        out = {
            "step": self.index + 1,
            "primitive": self.primitive,
            "t_start": self.t_start,
            "t_move_end": self.t_move_end,
            "t_end": self.t_end,
            "duration": self.duration,
            "start": dict(zip(names, self.start.tolist(), strict=True)),
            "goal": goal,
            "final_error": self.final_error,
        }
        if self.min_clearance is not None:
            out["min_clearance"] = self.min_clearance
        out.update(self.info)
        return out


@dataclass(frozen=True)
class Boundary:
    """The hand-over from step ``after`` to the next (1-based), and its jumps.

    Jumps are the largest absolute difference over the dimensions between the
    states on either side (position, velocity per s, acceleration per s^2).
    """

    after: int
    t: float
    blend: float
    jump_pos: float
    jump_vel: float
    jump_acc: float

    def to_json(self) -> dict[str, Any]:
        return {
            "after_step": self.after,
            "t": self.t,
            "blend": self.blend,
            "jump_pos": self.jump_pos,
            "jump_vel": self.jump_vel,
            "jump_acc": self.jump_acc,
        }


@dataclass(frozen=True)
class Composition:
    """A task rolled out: one continuous trajectory, per-step results, boundaries.

    ``point_names`` are the coordinates goals are given in (default: the
    trajectory's names; a pose: x, y, z).
    """

    trajectory: Trajectory
    steps: tuple[StepResult, ...]
    boundaries: tuple[Boundary, ...]
    blend: float
    dt: float
    point_names: tuple[str, ...] = ()
    #: the samples where each step's rollout starts (the acceleration may jump there)
    starts: tuple[int, ...] = ()
    #: the same task composed on a grid m times finer (for the peaks), or None
    refined: Callable[[int], Composition] | None = field(default=None, repr=False, compare=False)
    #: a step has coupling terms: its peaks are refined at most as a coupled rollout's
    coupled: bool = False
    #: the first of the four columns holding a pose's orientation (w, x, y, z), or None
    orientation_at: int | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return self.trajectory.names

    @property
    def points(self) -> tuple[str, ...]:
        """The point coordinates (``point_names``, or the names)."""
        return self.point_names or self.names

    def max_jumps(self) -> dict[str, float]:
        """The largest jump over all boundaries (0 when there is one step)."""
        b = self.boundaries
        return {
            "position": max((x.jump_pos for x in b), default=0.0),
            "velocity": max((x.jump_vel for x in b), default=0.0),
            "acceleration": max((x.jump_acc for x in b), default=0.0),
        }

    def envelopes(self) -> tuple[Envelope, Envelope]:
        """The envelopes of v and a (n_dims,) between the samples, each step's rollout on
        its own up to the hand-over (:func:`dmpctl.core.batch.envelope`)."""
        traj = self.trajectory
        return envelope(traj.v, breaks=self.starts), envelope(traj.a, breaks=self.starts)

    def continuous_peaks(self) -> tuple[np.ndarray, np.ndarray]:
        """Peak |v| and |a| (n_dims,) of the continuous trajectory: the task composed
        again on grids refined until the envelopes are within
        :data:`~dmpctl.core.batch.PEAK_RTOL` of the samples (as a rollout's peaks)."""
        ev, ea = self.envelopes()
        m, cap = 1, max_oversampling(self.trajectory.n_steps, self.coupled)
        while self.refined is not None and m < cap:
            need = int(max(ev.oversampling(), ea.oversampling()))
            if need <= 1:
                break
            m = min(m * need, cap)
            ev, ea = self.refined(m).envelopes()
        return ev.peak, ea.peak

    def summary(self, name: str | None = None) -> dict[str, Any]:
        """A JSON-ready summary (like ``dmpctl rollout --json``, plus steps and boundaries).

        ``goal`` and ``final_error`` are the last step's (None after a rhythmic one).
        """
        traj, names, points = self.trajectory, self.names, self.points
        last = self.steps[-1]
        goal = final = None
        if last.goal is not None:
            end = traj.x[-1, [names.index(p) for p in points]]
            goal = dict(zip(points, last.goal.tolist(), strict=True))
            final = float(np.abs(end - last.goal).max())
        pv, pa = self.continuous_peaks()
        return {
            "task": name,
            "duration": float(traj.t[-1]),
            "dt": self.dt,
            "n_steps": int(traj.n_steps),
            "blend": self.blend,
            "start": dict(zip(names, traj.x[0].tolist(), strict=True)),
            "end": dict(zip(names, traj.x[-1].tolist(), strict=True)),
            "goal": goal,
            "final_error": final,
            "peak_vel": dict(zip(names, pv.tolist(), strict=True)),
            "peak_acc": dict(zip(names, pa.tolist(), strict=True)),
            "steps": [s.to_json(names, points) for s in self.steps],
            "boundaries": [b.to_json() for b in self.boundaries],
            "max_jump": self.max_jumps(),
        }
