r"""Steering-angle obstacle avoidance of Hoffmann et al. (2009) as a coupling term.

.. math::

    \varphi = \gamma \sum_j R_j v \, \varphi_j \exp(-\beta \varphi_j)

with ``phi_j`` the angle between ``o_j - x`` and ``v`` and ``R_j`` the rotation by 90 degrees
about ``(o_j - x) x v`` (see :class:`SteeringAngle`). It is scale-free (linear in ``v``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from dmpctl.core.coupling import STEERING, PointTerm, point_field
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

    def compiled(self, n_dims: int | None = None) -> PointTerm:
        """The term's parameters for the compiled kernel (:func:`.kernels.steering_at`)."""
        obs = self.obstacles
        if n_dims is not None:
            obs.check_dims(n_dims)
        params = (self.gamma, self.beta, obs.tau_for(self.tau), 0.0)
        return PointTerm(STEERING, params, obs.centers, obs.velocities, obs.radii)

    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The coupling term ``phi = gamma sum_j R_j v phi_j exp(-beta phi_j)`` (n_runs, n_dims).

        At positions and scaled velocities ``x, v (n_runs, n_dims)``, time ``t`` seconds;
        computed by the compiled kernel :func:`dmpctl.core.coupling.kernels.steering_at`.
        """
        return point_field(self.compiled(), x, v, t)
