r"""The dynamic potential field of Park et al. (2008) as a coupling term.

With ``a = x - o`` (obstacle to point), ``r = ||a||``, the distance to the surface
``p = max(r - R, eps)`` and the angle theta between the velocity and ``a``,
``cos theta = v.a / (||v|| r)`` (theta in [0, pi] in any dimension, so the field is the same
on both sides of an obstacle), the potential is

.. math::

    U(x, v) = \lambda (-\cos\theta)^\beta \frac{\|v\|}{p(x)}
    \quad (\pi/2 < \theta \le \pi), \qquad U = 0 \quad (\theta \le \pi/2),

and the coupling term is :math:`\varphi = -\nabla_x U` (see
:class:`DynamicPotentialField` for the derivation), summed over the obstacles.

Scale
-----
``U`` is homogeneous: scaling every length (positions, radii, ``eps``) by ``s`` scales the
field by ``1 / s`` at fixed ``lambda``, while the DMP's own terms scale by ``s``. The same
path shape at a scale ``s`` therefore needs ``lambda s^2``: ``lambda`` has units of length
squared. The defaults are chosen for scenes about one unit across (see ``bench/results.md``,
"Obstacle avoidance"); :func:`dmpctl.core.coupling.avoidance.relative_lambda` scales them to
a primitive's movement.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from dmpctl.core.coupling import PARK, PointTerm, point_field, states
from dmpctl.core.coupling.obstacles import Obstacles, as_obstacles, positive
from dmpctl.core.coupling.scale import movement_size
from dmpctl.core.defaults import DEFAULT_BETA, DEFAULT_LAM  # noqa: F401  (public here too)
from dmpctl.errors import UsageError

#: Distances to the surface are clipped at this value (in the units of the positions).
DEFAULT_EPS = 1e-6


@dataclass(frozen=True)
class DynamicPotentialField:
    r"""Dynamic potential field of Park et al. (2008) as a coupling term.

    Parameters
    ----------
    obstacles : Obstacles or array, shape (k, n_dims)
    lam : float
        lambda > 0, the strength (units of length squared; see the module docstring).
    beta : float
        beta >= 1, the angular exponent. Non-integer values are fine. Below 1 the field
        would be unbounded at theta = pi/2 (it grows like (-cos theta)^(beta - 1)) and is
        refused.
    tau : float, optional
        The rollout's duration in seconds; needed only for moving obstacles. A stepper
        sets it (:meth:`bind`).
    eps : float
        Distances to the surface are clipped at eps (units of the positions).
    relative : bool
        ``lam`` is relative to the movement's size L (:mod:`.scale`): the field of a
        rollout of a primitive uses ``lam L^2``, fixed when a stepper binds it to the
        primitive (:meth:`for_primitive`); until then it cannot be evaluated.

    Notes
    -----
    For one obstacle let ``a = x - o``, ``r = ||a||``, ``a^ = a / r``, ``v^ = v / ||v||``,
    ``c = cos theta = v^.a^``, ``w = -c`` and ``p = r - R``. On ``w > 0`` (heading towards the
    obstacle) ``U = lambda w^beta ||v|| / p``. The pieces::

        grad_x c = grad_a (v.a / (||v|| r)) = v / (||v|| r) - (v.a) a / (||v|| r^3)
                 = (v^ - c a^) / r                 (the part of v^ normal to a^, over r)
        grad_x p = a^

    and the product rule::

        grad_x U = lambda ||v|| [beta w^(beta-1) (-grad c) / p - w^beta grad p / p^2]
                 = lambda ||v|| w^(beta-1) / p [-beta (v^ - c a^) / r + c a^ / p]

    so

    .. math::

        \varphi = -\nabla_x U = \lambda \|v\| \frac{(-\cos\theta)^{\beta-1}}{p}
        \left[ \frac{\beta}{r} (\hat v - \cos\theta\, \hat a) - \frac{\cos\theta}{p} \hat a
        \right],

    which for a point obstacle (``r = p``) is the review's
    ``lambda (-cos)^(beta-1) ||v|| / p (beta grad cos theta - cos theta grad p / p)``.
    Its sign: ``-cos theta / p a^`` points away from the obstacle (``cos theta < 0``); the
    ``beta`` term is the part of ``v^`` perpendicular to ``a^``, turning the motion around
    the obstacle on the side it is already heading for. The exponent is ``beta - 1`` and it
    multiplies ``-cos theta`` (> 0 on the active region), never ``cos theta``: a non-integer
    ``beta`` never takes a power of a negative number. It is implemented as
    ``phi = q beta v / r + q w ||v|| (beta / r + 1 / p) a / r`` with
    ``q = lambda w^(beta-1) / p``, compiled (:mod:`dmpctl.core.coupling.kernels`).

    Singular points, all finite:

    * ``v = 0`` (or ``v`` equal to the obstacle's velocity): theta is undefined and
      ``U = 0`` for every x, so ``phi = 0``.
    * ``theta <= pi/2`` exactly (``v.a >= 0``): ``phi = 0``. For ``beta > 1`` the field is
      continuous there; for ``beta = 1`` it jumps from ``lambda beta ||v|| v^ / (p r)`` to 0
      (bounded, but RK4 then sees a step in the acceleration).
    * On or inside the surface (``r - R < eps``) the field is the one at ``p = eps``, with
      the same directions (``1 / r`` in the angular term is ``1 / max(r, eps)``): it keeps
      pushing outwards, bounded by about ``lambda ||v|| (beta + 1) / eps^2``. This is not
      the gradient of the clipped ``U`` (which is flat in r there), but it is continuous at
      the clip.
    * ``x`` at a center exactly (``r = 0``): the direction is undefined; ``phi = 0``.

    Moving obstacles use ``v - tau w_j`` in place of ``v`` (``w_j`` the obstacle's velocity
    per second) and ``o_j(t)``.
    """

    obstacles: Obstacles
    lam: float = DEFAULT_LAM
    beta: float = DEFAULT_BETA
    tau: float | None = None
    eps: float = DEFAULT_EPS
    relative: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", as_obstacles(self.obstacles))
        object.__setattr__(self, "lam", positive(self.lam, "lam"))
        beta = positive(self.beta, "beta")
        if beta < 1:
            raise UsageError(
                f"beta must be >= 1, got {beta!r} (below 1 the field is unbounded at theta = pi/2)"
            )
        object.__setattr__(self, "beta", beta)
        object.__setattr__(self, "tau", None if self.tau is None else positive(self.tau, "tau"))
        object.__setattr__(self, "eps", positive(self.eps, "eps"))

    def bind(self, tau: float) -> DynamicPotentialField:
        """The field of a rollout with time constant ``tau`` seconds."""
        return replace(self, tau=tau)

    def for_primitive(self, prim) -> DynamicPotentialField:
        """The field of a rollout of ``prim``: a relative lambda becomes ``lam L^2``."""
        if not self.relative:
            return self
        return replace(self, lam=self.lam * movement_size(prim) ** 2, relative=False)

    def _check_absolute(self) -> None:
        if self.relative:
            raise UsageError(
                "lam is relative to a movement's size: roll the field out with a "
                "primitive (for_primitive) or give an absolute lam"
            )

    def compiled(self, n_dims: int | None = None) -> PointTerm:
        """The field's parameters for the compiled kernel (:func:`.kernels.park_at`)."""
        self._check_absolute()
        obs = self.obstacles
        if n_dims is not None:
            obs.check_dims(n_dims)
        params = (self.lam, self.beta, self.eps, obs.tau_for(self.tau))
        return PointTerm(PARK, params, obs.centers, obs.velocities, obs.radii)

    def potential(self, x: np.ndarray, v: np.ndarray, t: float = 0.0) -> np.ndarray:
        """``U(x, v)`` summed over the obstacles, shape (n_runs,).

        Parameters
        ----------
        x, v : array, shape (n_runs, n_dims)
            Position and scaled velocity ``tau dx/dt``.
        t : float
            Time in seconds (for moving obstacles).
        """
        from dmpctl.core.coupling.kernels import park_potential

        term = self.compiled()
        x, v = states(x, v, self.obstacles.n_dims)
        return park_potential(x, v, float(t), term.centers, term.velocities, term.radii,
                              *term.params)  # fmt: skip

    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The coupling term ``phi = -grad_x U`` (n_runs, n_dims), summed over the obstacles.

        At positions and scaled velocities ``x, v (n_runs, n_dims)``, time ``t`` seconds;
        computed by the compiled kernel :func:`dmpctl.core.coupling.kernels.park_at`.
        """
        return point_field(self.compiled(), x, v, t)
