r"""Steering-angle obstacle avoidance of Hoffmann et al. (2009) as a coupling term.

.. math::

    \varphi = \gamma \sum_j R_j v \, \varphi_j \exp(-\beta \varphi_j)

with ``phi_j`` the angle between ``o_j - x`` and ``v`` and ``R_j`` the rotation by 90 degrees
about ``(o_j - x) x v`` (see :class:`SteeringAngle`). It is scale-free (linear in ``v``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from dmpctl.core.coupling import OneRun
from dmpctl.core.coupling.obstacles import Obstacles, as_obstacles, positive
from dmpctl.core.defaults import DEFAULT_GAMMA, DEFAULT_STEER_BETA  # noqa: F401
from dmpctl.errors import UsageError


@dataclass(frozen=True)
class SteeringAngle:
    r"""Steering-angle obstacle avoidance of Hoffmann et al. (2009) as a coupling term.

    .. math::

        \varphi = \gamma \sum_j R_j v \, \varphi_j \exp(-\beta \varphi_j)

    Parameters
    ----------
    obstacles : Obstacles or array, shape (k, n_dims), n_dims 2 or 3
    gamma : float
        Strength (default 1000).
    beta : float
        Angular decay (default 20 / pi).
    tau : float, optional
        The rollout's duration in seconds; needed only for moving obstacles. A stepper
        sets it (:meth:`bind`).

    Notes
    -----
    ``phi_j in [0, pi]`` is the angle between ``b = o_j - x`` (point to obstacle center) and
    the scaled velocity ``v`` (Hoffmann et al. use ``v = tau dx/dt``, as here;
    movement_primitives passes ``dx/dt``, which is the same as ``gamma / tau`` here), computed
    as ``atan2(||b x v||, b.v)``. ``R_j v`` is ``v`` rotated by 90 degrees about
    ``r = b x v``:

    * 3-D: ``R v = r^ x v = ((b x v) x v) / ||b x v||`` (Rodrigues' formula with
      ``r^ . v = 0``);
    * 2-D: ``r`` is along the normal of the plane with the sign of the planar cross product
      ``z = b_1 v_2 - b_2 v_1``, and ``R v = sign(z) (-v_2, v_1)``.

    Both equal ``(v (b.v) - b ||v||^2) / ||b x v||``: the vector of length ``||v||``
    perpendicular to ``v`` in the plane of ``b`` and ``v``, pointing away from the obstacle.
    The radius plays no part (the method is defined for point obstacles; the center is
    used), and the field does not decay with distance.

    Undefined where ``b x v = 0``: at ``v = 0`` (the field is 0, as ``R v`` is), with ``v``
    parallel to ``b`` (heading straight at the center: ``phi_j = 0``, the field is 0 and
    continuous), antiparallel (moving straight away: ``phi_j = pi``, the direction is
    undefined; 0 is returned instead of a vector of length
    ``gamma ||v|| pi exp(-beta pi)``, 6.5e-6 ||v|| with the defaults) and at the center
    (``b = 0``: 0). Moving obstacles use ``v - tau w_j`` and ``o_j(t)``.
    """

    obstacles: Obstacles
    gamma: float = DEFAULT_GAMMA
    beta: float = DEFAULT_STEER_BETA
    tau: float | None = None

    def __post_init__(self) -> None:
        obs = as_obstacles(self.obstacles)
        if obs.n_dims not in (2, 3):
            raise UsageError(
                f"the steering-angle method works in 2-D and 3-D, the obstacles have "
                f"{obs.n_dims} dimensions"
            )
        object.__setattr__(self, "obstacles", obs)
        object.__setattr__(self, "gamma", positive(self.gamma, "gamma"))
        object.__setattr__(self, "beta", positive(self.beta, "beta"))
        object.__setattr__(self, "tau", None if self.tau is None else positive(self.tau, "tau"))

    def bind(self, tau: float) -> SteeringAngle:
        """The term of a rollout with time constant ``tau`` seconds."""
        return replace(self, tau=tau)

    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The coupling term ``phi = gamma sum_j R_j v phi_j exp(-beta phi_j)`` (n_runs, n_dims).

        At positions and scaled velocities ``x, v (n_runs, n_dims)``, time ``t`` seconds.
        """
        a, vr = self.obstacles.slabs(x, v, t, self.tau)
        # With b = o - x = -a: b.v = -(a.v) and b x v = -(a x v), so that
        # R v = r^ x v = ((b x v) x v) / ||b x v|| = -((a x v) x v) / ||a x v||.
        av = a[0] * vr[0]
        for i in range(1, len(a)):
            av += a[i] * vr[i]
        if len(a) == 2:
            z = a[0] * vr[1] - a[1] * vr[0]  # planar a x v; b x v = -z
            cross_n = np.abs(z)
            ang = np.arctan2(cross_n, -av)
            m = np.exp(-self.beta * ang)
            m *= ang
            m *= self.gamma
            m *= np.sign(z)  # sign(b x v) (-v_2, v_1) = sign(z) (v_2, -v_1)
            out = np.empty((x.shape[0], 2))
            out[:, 0] = (m * vr[1]).sum(axis=0)
            out[:, 1] = -(m * vr[0]).sum(axis=0)
            return out
        c0 = a[1] * vr[2] - a[2] * vr[1]
        c1 = a[2] * vr[0] - a[0] * vr[2]
        c2 = a[0] * vr[1] - a[1] * vr[0]
        cross_n = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        ang = np.arctan2(cross_n, -av)
        m = np.exp(-self.beta * ang)
        m *= ang
        m *= -self.gamma
        m /= np.where(cross_n > 0.0, cross_n, np.inf)  # 0 where b x v = 0
        out = np.empty((x.shape[0], 3))
        out[:, 0] = (m * (c1 * vr[2] - c2 * vr[1])).sum(axis=0)
        out[:, 1] = (m * (c2 * vr[0] - c0 * vr[2])).sum(axis=0)
        out[:, 2] = (m * (c0 * vr[1] - c1 * vr[0])).sum(axis=0)
        return out

    def one_run(self, n_dims: int) -> OneRun | None:
        """:meth:`__call__` at one state in plain floats (None if an obstacle moves).

        The same operations in the same order, on ``y = (x0, x1, x2, v0, v1, v2)`` (z = 0
        for a 2-D run, which gets the planar formula); the obstacles where ``b x v = 0``
        are skipped, which adds the same zeros.
        """
        self.obstacles.check_dims(n_dims)
        if self.obstacles.moving:
            return None
        rows = self.obstacles.rows3()
        gamma, nbeta, ngamma = self.gamma, -self.beta, -self.gamma
        sqrt, atan2, exp = math.sqrt, math.atan2, math.exp

        def planar(y: Sequence[float], t: float) -> tuple[float, float, float]:
            x0, x1, _, v0, v1, _ = y
            s0 = s1 = 0.0
            for o0, o1, _, _ in rows:
                a0 = x0 - o0
                a1 = x1 - o1
                z = a0 * v1 - a1 * v0
                if z == 0.0:
                    continue
                ang = atan2(abs(z), -(a0 * v0 + a1 * v1))
                m = math.copysign(exp(nbeta * ang) * ang * gamma, z)
                s0 += m * v1
                s1 += m * v0
            return s0, -s1, 0.0

        def spatial(y: Sequence[float], t: float) -> tuple[float, float, float]:
            x0, x1, x2, v0, v1, v2 = y
            s0 = s1 = s2 = 0.0
            for o0, o1, o2, _ in rows:
                a0 = x0 - o0
                a1 = x1 - o1
                a2 = x2 - o2
                c0 = a1 * v2 - a2 * v1
                c1 = a2 * v0 - a0 * v2
                c2 = a0 * v1 - a1 * v0
                cross_n = sqrt(c0 * c0 + c1 * c1 + c2 * c2)
                if cross_n == 0.0:
                    continue
                ang = atan2(cross_n, -(a0 * v0 + a1 * v1 + a2 * v2))
                m = exp(nbeta * ang) * ang * ngamma / cross_n
                s0 += m * (c1 * v2 - c2 * v1)
                s1 += m * (c2 * v0 - c0 * v2)
                s2 += m * (c0 * v1 - c1 * v0)
            return s0, s1, s2

        return planar if n_dims == 2 else spatial
