"""The interface every primitive kind implements, and the requests it answers.

A kind (discrete, rhythmic, Cartesian, ...) is a package under ``dmpctl.core``
whose primitive class satisfies :class:`Primitive`; the registry
(:mod:`dmpctl.kinds`) maps a stored kind name to it. Pipelines (learn, rollout,
generalize, compose, inspect) talk to a primitive only through this interface
and never ask which kind they hold.

Names. ``names`` are the columns of the primitive's trajectories (a pose:
``x y z qw qx qy qz``, so ``n_dims == len(names)`` always). ``point_names`` are
the coordinates that a start, a goal, a start velocity, a velocity limit and an
obstacle are given in (a pose: ``x y z``; the other kinds: ``names``).
``duration`` is the learned duration of the movement in seconds (a rhythmic
primitive: its demonstration, ``cycles * period``).

Requests are typed and parsed once, at the edge (numbers, not strings).
Kind-specific parameters travel in ``options`` and each kind validates its own
(:attr:`Primitive.rollout_options` lists them), refusing the others.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from dmpctl.core.options import RolloutOption
from dmpctl.core.trajectory import BatchTrajectory, Trajectory

__all__ = [
    "BatchRequest",
    "BatchRollout",
    "Kind",
    "LearnSettings",
    "Primitive",
    "Rollout",
    "RolloutOption",
    "RolloutRequest",
    "State",
    "WeightedKernels",
    "check_options",
    "state_at",
]


@dataclass(frozen=True)
class State:
    """Where a movement is at one instant, in the primitive's columns (``names``).

    x, v : array, shape (n_dims,)
        Position and velocity (per second). For a pose, the quaternion's columns
        hold q (w, x, y, z) and dq/dt.
    """

    x: np.ndarray
    v: np.ndarray


@dataclass(frozen=True)
class RolloutRequest:
    """One rollout.

    Parameters
    ----------
    start, goal, v0 : array, shape (n_points,), optional
        In ``point_names`` (None: the learned start and goal; no v0: the learned
        start velocity rescaled to the timing, or rest).
    state : State, optional
        Start from this full state instead (a task's hand-over); excludes
        ``start`` and ``v0``.
    duration : float, optional
        Seconds of the movement (None: learned duration times ``time_scale``).
    time_scale : float
        Factor on the learned timing: 2 is twice as slow (a rhythmic period too).
    dt : float, optional
        Output step in seconds (None: the learned one).
    t_end : float, optional
        Roll out until this time; past the movement the system keeps running
        (a discrete one rests at its goal).
    grid : array, shape (n_steps,), optional
        Sample exactly at these times (uniform, from 0): a task's shared grid.
        Overrides ``dt`` and ``t_end``.
    options : mapping
        Kind-specific parameters, see :attr:`Primitive.rollout_options`.
    couplings : tuple of CouplingTerm
        Terms added to the transformation system (:mod:`dmpctl.core.coupling`:
        obstacle fields, ...), acting on the point coordinates. A kind that
        cannot take them raises UsageError.
    """

    start: np.ndarray | None = None
    goal: np.ndarray | None = None
    v0: np.ndarray | None = None
    state: State | None = None
    duration: float | None = None
    time_scale: float = 1.0
    dt: float | None = None
    t_end: float | None = None
    grid: np.ndarray | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    couplings: tuple[Any, ...] = ()

    def stretched(self, factor: float) -> RolloutRequest:
        """The same request ``factor`` times slower (what fitting to limits needs).

        Both the timing (``time_scale``: a rhythmic period too) and a given
        ``duration`` stretch.
        """
        duration = None if self.duration is None else self.duration * factor
        return replace(self, duration=duration, time_scale=self.time_scale * factor)


@dataclass(frozen=True)
class BatchRequest:
    """Many rollouts on one time grid: per-run starts and goals, shared timing.

    starts, goals : array, shape (n_runs, n_points) or (n_points,), optional
        In ``point_names`` (a rhythmic primitive's goal is its anchor).
    duration, time_scale, dt, t_end, options, couplings
        As in :class:`RolloutRequest`, shared by every run (coupling terms see
        every run's state at once, arrays of shape (n_runs, n_points)).
    """

    starts: np.ndarray | None = None
    goals: np.ndarray | None = None
    duration: float | None = None
    time_scale: float = 1.0
    dt: float | None = None
    t_end: float | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    couplings: tuple[Any, ...] = ()

    def stretched(self, factor: float) -> BatchRequest:
        """The same request ``factor`` times slower (see :meth:`RolloutRequest.stretched`)."""
        duration = None if self.duration is None else self.duration * factor
        return replace(self, duration=duration, time_scale=self.time_scale * factor)


@dataclass(frozen=True)
class Rollout:
    """A rollout and what a summary says about it.

    traj : Trajectory
        Every column (``names``): what CSV output holds.
    path : Trajectory
        The point coordinates (``point_names``): what limits, clearances and
        Rerun paths use (the same object as ``traj`` when they coincide).
    goal : array (n_points,) or None
        The goal it was aimed at (None: a rhythmic movement has none).
    orientation : array (n_steps, 4) or None
        Unit quaternions (w, x, y, z) of a pose, for pose outputs.
    info : mapping
        Kind-specific summary entries (e.g. ``final_angle_error``, ``period``).
    orientation_at : int or None
        The first of the four columns of ``traj`` that hold ``orientation`` (a
        task keeps their sign continuous and renormalizes them when blending).
    """

    traj: Trajectory
    path: Trajectory
    goal: np.ndarray | None = None
    orientation: np.ndarray | None = None
    info: Mapping[str, Any] = field(default_factory=dict)
    orientation_at: int | None = None

    @property
    def orientation_columns(self) -> slice | None:
        """The columns of ``traj`` that hold the orientation, or None."""
        at = self.orientation_at
        return None if at is None else slice(at, at + 4)


@dataclass(frozen=True)
class BatchRollout:
    """Many rollouts: as :class:`Rollout` with a leading run axis.

    traj, path : BatchTrajectory
    goals : array (n_runs, n_points) or None
    orientation : array (n_runs, n_steps, 4) or None
    info : mapping of str to array (n_runs,)
        Kind-specific per-run summary columns (e.g. ``final_angle_error``).
    """

    traj: BatchTrajectory
    path: BatchTrajectory
    goals: np.ndarray | None = None
    orientation: np.ndarray | None = None
    info: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_runs(self) -> int:
        return self.traj.n_runs


@runtime_checkable
class Primitive(Protocol):
    """What every primitive kind implements (frozen dataclasses, pure methods).

    ``quality(demo)`` reproduces a demonstration at its own start, goal and
    timing and returns its errors: at least ``rmse``, ``max_error`` and
    ``final_error`` (keys ending in ``rmse`` pool over demos as root mean
    squares, the others as maxima). ``listing()`` gives the fields a library
    listing shows besides the record's own (at least ``duration``).
    ``handover(traj, k)`` is the state a task's next step starts from when
    this primitive's rollout ``traj`` hands over at sample ``k``.
    ``movement_duration(request)`` is how long, in seconds, the movement that
    ``request`` asks for lasts (past it the system keeps running until
    ``t_end`` or the end of ``grid``): its ``duration`` if given, else the
    kind's own timing (a discrete one: ``time_scale`` times the learned
    duration; a rhythmic one: its cycles times its period, options included).
    A task lays its steps out by it before it rolls them out.
    """

    kind: ClassVar[str]
    #: The kind-specific rollout parameters (``RolloutRequest.options`` keys).
    rollout_options: ClassVar[tuple[RolloutOption, ...]]

    @property
    def names(self) -> tuple[str, ...]: ...
    @property
    def point_names(self) -> tuple[str, ...]: ...
    @property
    def units(self) -> tuple[str, ...]: ...
    @property
    def n_dims(self) -> int: ...
    @property
    def n_kernels(self) -> int: ...
    @property
    def x0(self) -> np.ndarray: ...
    @property
    def goal(self) -> np.ndarray: ...
    @property
    def duration(self) -> float: ...
    @property
    def dt(self) -> float: ...

    def rollout(self, request: RolloutRequest) -> Rollout: ...
    def movement_duration(self, request: RolloutRequest) -> float: ...
    def rollout_batch(self, request: BatchRequest) -> BatchRollout: ...
    def handover(self, traj: Trajectory, k: int) -> State: ...
    def quality(self, demo) -> dict[str, float]: ...
    def listing(self) -> dict[str, Any]: ...
    def to_mapping(self) -> dict: ...
    @classmethod
    def from_mapping(cls, m: Mapping[str, Any], where: str = "") -> Primitive: ...


class WeightedKernels:
    """``n_dims`` and ``n_kernels`` of a primitive whose ``weights`` are (n_kernels, n_dims)."""

    weights: np.ndarray

    @property
    def n_dims(self) -> int:
        return self.weights.shape[1]

    @property
    def n_kernels(self) -> int:
        return self.weights.shape[0]


def state_at(traj: Trajectory, k: int) -> State:
    """The state of ``traj`` at sample ``k`` (copies): the hand-over of most kinds."""
    return State(np.array(traj.x[k], dtype=float), np.array(traj.v[k], dtype=float))


def check_options(prim: Primitive, options: Mapping[str, Any]) -> None:
    """Refuse options that ``prim``'s kind does not take (UsageError names them)."""
    from dmpctl.errors import UsageError

    known = {o.name for o in prim.rollout_options}
    unknown = [k for k, v in options.items() if v is not None and k not in known]
    if unknown:
        raise UsageError(f"{unknown[0]} does not apply to {prim.kind} primitives")


@dataclass(frozen=True)
class LearnSettings:
    """What a kind's ``learn`` needs besides the demonstrations (None: the kind's default).

    n_kernels : int or "auto"
        ``auto``: the fewest kernels whose reproduction RMSE is within
        ``tolerance`` (absolute, or relative to the movement's extent).
    formulation, placement, regression, K, alpha, overlap, period
        As each kind documents; a kind refuses the settings it does not take
        (:attr:`Kind.settings`).
    """

    n_kernels: int | str = 50
    tolerance: float | None = None
    tolerance_relative: bool = False
    formulation: str = "pastor"
    placement: str = "time"
    regression: str = "ridge"
    K: float | None = None
    alpha: float | None = None
    overlap: float | None = None
    period: float | None = None

    #: Values that mean "not asked for", per field (what a kind that ignores the field accepts).
    DEFAULTS: ClassVar[dict[str, Any]] = {
        "tolerance": None,
        "formulation": "pastor",
        "placement": "time",
        "regression": "ridge",
        "K": None,
        "alpha": None,
        "overlap": None,
        "period": None,
    }

    def asked(self) -> list[str]:
        """The settings (besides ``n_kernels``) given a value other than their default."""
        return [k for k, d in self.DEFAULTS.items() if getattr(self, k) != d]


@dataclass(frozen=True)
class Kind:
    """A primitive kind as the registry (:mod:`dmpctl.kinds`) knows it.

    name : str
        The stored kind name.
    primitive : type
        The class implementing :class:`Primitive` (``from_mapping`` rebuilds one).
    learn : callable(demos, LearnSettings) -> Primitive
    settings : frozenset of str
        The :class:`LearnSettings` fields this kind takes besides ``n_kernels``.
    matches : callable(demos) -> bool, optional
        For ``kind = auto``: whether these demonstrations are this kind's
        (None: learned only when asked for).
    peaks : callable(primitive, BatchRequest, chunk) -> dict or None, optional
        A fast path for summaries: per run ``start``, ``vel``, ``acc`` (the
        :func:`dmpctl.core.batch.envelope` of the velocity and acceleration over
        the point coordinates) and ``final_error``, the same bits as rolling
        every run out on the request's grid, or None when
        the request needs the rollout (``chunk``: runs computed at once).
        Without it, summaries roll out.
    fit_score : callable(primitive, start, goal) -> dict or None, optional
        How well the primitive fits a new start (or None) and goal (both
        ``(n_points,)``), for ranking a library: ``score`` (0: as demonstrated,
        larger: less known) and entries of the kind's own. Without it
        (:func:`dmpctl.jobs.select.distance_score`): the distance from the
        demonstrated start and goal over the movement's extent.
    """

    name: str
    primitive: type
    learn: Any
    settings: frozenset[str]
    matches: Any = None
    peaks: Any = None
    fit_score: Any = None
