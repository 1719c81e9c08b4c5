"""Learning a Cartesian DMP from pose demonstrations.

Position and rotation vector ``e = 2 log(q g*)`` are learned together as one 6-D discrete
DMP (:func:`dmpctl.core.discrete.fit.learn`); start and goal orientations are the demos'
means.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from dmpctl.core import quaternion as Q
from dmpctl.core.canonical import DEFAULT_ALPHA
from dmpctl.core.cartesian.demo import PoseDemo, pose_demo, rotation_demo
from dmpctl.core.cartesian.model import internal_vectors
from dmpctl.core.cartesian.primitive import CartesianDMP
from dmpctl.core.defaults import (
    DEFAULT_CARTESIAN_K,  # noqa: F401  (public here too)
    DEFAULT_OVERLAP,
)
from dmpctl.core.demo import Demo
from dmpctl.core.discrete.fit import DEFAULT_RIDGE, learn
from dmpctl.core.primitive import LearnSettings
from dmpctl.errors import UsageError


def _mean_quaternion(qs: np.ndarray) -> np.ndarray:
    """Normalized sum of quaternions (n, 4) whose signs agree: a mean for nearby ones."""
    return Q.qnormalize(qs.sum(axis=0))


def learn_cartesian(
    demos: Demo | Sequence[Demo],
    n_kernels: int = 50,
    *,
    formulation: str = "pastor",
    placement: str = "time",
    regression: str = "ridge",
    K: float = DEFAULT_CARTESIAN_K,
    D: float | None = None,
    alpha: float = DEFAULT_ALPHA,
    overlap: float = DEFAULT_OVERLAP,
    ridge: float = DEFAULT_RIDGE,
) -> CartesianDMP:
    """Learn a Cartesian DMP from pose demonstrations.

    Each demonstration's quaternions are normalized and made continuous in sign (the first
    demo's first quaternion keeps its sign; later demos start in its hemisphere), the goal
    is its last orientation ``g``, and ``e(t) = 2 log(q(t) g*)`` is learned together with the
    position as one 6-D discrete DMP (:func:`dmpctl.core.discrete.fit.learn`: shared kernels, phase
    and duration; see :mod:`dmpctl.core.cartesian` for the equations).

    Parameters
    ----------
    demos : Demo or sequence of Demo
        Each with the dimensions ``x y z qw qx qy qz`` (any order; as read by
        :func:`dmpctl.io.read_demos` from CSV or from PoseStamped / PoseInFrame MCAP topics).
    n_kernels : int
        Kernels per dimension (shared by position and orientation).
    formulation, placement, regression, D, alpha, overlap, ridge
        As in :func:`dmpctl.core.discrete.fit.learn`.
    K : float
        Stiffness, default :data:`DEFAULT_CARTESIAN_K` (400; see there why not 156.25).

    Returns
    -------
    CartesianDMP
        Start/goal position and orientation, and initial velocities, are the demos' means.
    """
    demos = [demos] if isinstance(demos, Demo) else list(demos)
    if not demos:
        raise UsageError("no demonstrations to learn from")
    poses: list[PoseDemo] = []
    for d in demos:
        poses.append(pose_demo(d, poses[0].q[0] if poses else None))
    rot = [rotation_demo(p) for p in poses]
    dmp6 = learn(
        [r[0] for r in rot],
        n_kernels,
        formulation=formulation,
        placement=placement,
        regression=regression,
        K=K,
        D=D,
        alpha=alpha,
        overlap=overlap,
        ridge=ridge,
    )
    q0 = _mean_quaternion(np.array([p.q[0] for p in poses]))
    # Goals in the hemisphere of the first demo's goal, so their winding is averaged.
    goals = np.array([p.q[-1] for p in poses])
    goals *= np.where(goals @ goals[0] < 0, -1.0, 1.0)[:, None]
    q_goal = _mean_quaternion(goals)
    omega0 = np.mean([r[1] for r in rot], axis=0)
    units = poses[0].units[:3] + ("",) * 4
    x0, goal, v0 = internal_vectors((dmp6.x0[:3], dmp6.goal[:3], dmp6.v0[:3]), (q0, q_goal, omega0))
    dmp = replace(dmp6, x0=x0, goal=goal, v0=v0)
    return CartesianDMP(dmp, q0, q_goal, omega0, units)


def learn_kind(demos: Sequence[Demo], settings: LearnSettings) -> CartesianDMP:
    """:func:`learn_cartesian` with the registry's settings (None: the Cartesian default)."""
    if settings.n_kernels == "auto":
        raise UsageError(
            "automatic kernel counts (n_kernels = auto) are for discrete primitives, "
            "not cartesian ones"
        )
    given = {"K": settings.K, "alpha": settings.alpha, "overlap": settings.overlap}
    return learn_cartesian(
        demos,
        settings.n_kernels,
        formulation=settings.formulation,
        placement=settings.placement,
        regression=settings.regression,
        **{k: v for k, v in given.items() if v is not None},
    )
