r"""Obstacle avoidance coupling terms: dynamic potential fields and steering angles.

Both are coupling terms (:mod:`dmpctl.core.coupling`): callables ``term(x, v, t)`` with the
position ``x`` and the scaled velocity ``v = tau dx/dt``, both (n_runs, n_dims), and ``t`` in
seconds, returning ``phi (n_runs, n_dims)`` that is added to ``tau dv/dt``. They are
vectorized across runs and obstacles (no Python loop over either).

Obstacles
---------
:class:`Obstacles` holds k spheres: centers ``c_j``, radii ``R_j >= 0`` (0 is a point) and
velocities ``w_j`` (per second) of moving obstacles, at ``o_j(t) = c_j + w_j t``. Both fields
see a moving obstacle through the relative scaled velocity ``v - tau w_j``; ``tau`` (the
rollout's duration, seconds) is therefore a parameter of the terms when an obstacle moves.

Dynamic potential field (Park et al. 2008)
-------------------------------------------
With ``a = x - o`` (obstacle to point), ``r = ||a||``, the distance to the surface
``p = max(r - R, eps)`` and the angle theta between the velocity and ``a``,
``cos theta = v.a / (||v|| r)`` (theta in [0, pi] in any dimension, so the field is the same
on both sides of an obstacle), the potential is

.. math::

    U(x, v) = \lambda (-\cos\theta)^\beta \frac{\|v\|}{p(x)}
    \quad (\pi/2 < \theta \le \pi), \qquad U = 0 \quad (\theta \le \pi/2),

and the coupling term is :math:`\varphi = -\nabla_x U` (see
:class:`DynamicPotentialField` for the derivation), summed over the obstacles.

Steering angle (Hoffmann et al. 2009)
-------------------------------------
:math:`\varphi = \gamma R v \, \varphi_a \exp(-\beta \varphi_a)`, with ``phi_a`` the angle
between ``o - x`` and ``v`` and ``R`` the rotation by 90 degrees about
``(o - x) x v`` (see :class:`SteeringAngle`).

Scale
-----
``U`` is homogeneous: scaling every length (positions, radii, ``eps``) by ``s`` scales the
field by ``1 / s`` at fixed ``lambda``, while the DMP's own terms scale by ``s``. The same
path shape at a scale ``s`` therefore needs ``lambda s^2``: ``lambda`` has units of length
squared. The defaults are chosen for scenes about one unit across (see ``bench/results.md``,
"Obstacle avoidance"). The steering angle is scale-free (it is linear in ``v``).

Limitations
-----------
* Neither field guarantees that an obstacle is never entered: both are accelerations that
  the DMP's own terms can overcome (bench/results.md gives the clearances measured).
* A motion aimed exactly at a point obstacle's center along a straight line is an unstable
  equilibrium of both: the part of the field that steers sideways vanishes by symmetry. The
  potential field then only brakes, and the motion stops in front of the obstacle without
  reaching its goal; the steering angle is zero on that line and passes through it. Any
  asymmetry (1e-9 of the extent is enough in tests) breaks the tie.
* A goal within a few percent of the extent of an obstacle's surface is reached slowly:
  the field brakes every approach, and the motion settles in a slowly decaying oscillation.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from dmpctl.errors import DataError, UsageError

#: Default lambda of the dynamic potential field (units of length squared, for scenes about
#: one unit across; use ``lambda s^2`` at a scale s). Chosen with ``DEFAULT_BETA`` by
#: ``bench/bench_obstacles.py`` over a grid of (lambda, beta) on 60 scenes (2-D and 3-D
#: demos through obstacles of radius 0 to 0.15, on either side): the admissible point
#: (clearance >= 2% and goal error at 2 T <= 1e-3 of the extent on every scene) with the
#: most clearance per unit of path deviation. There: worst clearance 4.8% of the extent,
#: median path deviation 15.5%; see bench/results.md, "Obstacle avoidance".
DEFAULT_LAM = 1.0
#: Default beta of the dynamic potential field (see ``DEFAULT_LAM``). Above 1 the field is
#: continuous where the motion stops approaching an obstacle (theta = pi/2).
DEFAULT_BETA = 1.5
#: Distances to the surface are clipped at this value (in the units of the positions).
DEFAULT_EPS = 1e-6
#: Defaults of the steering-angle method (Hoffmann et al. 2009).
DEFAULT_GAMMA = 1000.0
DEFAULT_STEER_BETA = 20.0 / math.pi

METHODS = ("park", "steering")
SPEC_HELP = "x,y[,z][,r=R]"
CSV_HELP = "x,y[,z][,r][,vx,vy[,vz]]"


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Obstacles:
    """k spherical obstacles in n_dims dimensions, possibly moving at constant velocity.

    Parameters
    ----------
    centers : array, shape (k, n_dims)
        Positions at ``t = 0``; a vector (n_dims,) is one obstacle.
    radii : array, shape (k,), optional
        Radii ``>= 0`` (default 0: point obstacles). Distances are measured to the surface.
    velocities : array, shape (k, n_dims), optional
        Velocities per second (default 0). The position at time t (seconds) is
        ``centers + velocities * t``.

    Raises
    ------
    DataError
        For wrong shapes, NaN or inf, negative radii or no obstacle at all.
    """

    centers: np.ndarray
    radii: np.ndarray | None = None
    velocities: np.ndarray | None = None
    _cT: np.ndarray = field(init=False, repr=False, compare=False)
    _wT: np.ndarray = field(init=False, repr=False, compare=False)
    _rad: np.ndarray = field(init=False, repr=False, compare=False)
    _moving: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        c = np.asarray(self.centers, dtype=float)
        if c.ndim == 1:
            c = c[None, :]
        if c.ndim != 2 or c.shape[1] < 1:
            shape = np.shape(self.centers)
            raise DataError(f"obstacle centers must have shape (n_obstacles, n_dims), got {shape}")
        k, d = c.shape
        if k == 0:
            raise DataError("no obstacles: centers has shape (0, n_dims)")
        _check_finite_rows(c, "obstacle centers")
        if self.radii is None:
            r = np.zeros(k)
        else:
            r = np.asarray(self.radii, dtype=float)
            if r.ndim == 0:
                r = np.full(k, float(r))
            if r.shape != (k,):
                raise DataError(f"obstacle radii must have shape ({k},), got {r.shape}")
            _check_finite_rows(r[:, None], "obstacle radii")
            if (r < 0).any():
                i = int(np.argmax(r < 0))
                raise DataError(f"obstacle radius must be >= 0, got {float(r[i])!r} (obstacle {i})")
        if self.velocities is None:
            w = np.zeros((k, d))
        else:
            w = np.asarray(self.velocities, dtype=float)
            if w.ndim == 1 and k == 1:
                w = w[None, :]
            if w.shape != (k, d):
                raise DataError(f"obstacle velocities must have shape ({k}, {d}), got {w.shape}")
            _check_finite_rows(w, "obstacle velocities")
        object.__setattr__(self, "centers", _readonly(c))
        object.__setattr__(self, "radii", _readonly(r))
        object.__setattr__(self, "velocities", _readonly(w))
        # Component-major copies for the fields: (n_dims, k, 1).
        object.__setattr__(self, "_cT", _readonly(c.T[:, :, None]))
        object.__setattr__(self, "_wT", _readonly(w.T[:, :, None]))
        object.__setattr__(self, "_rad", _readonly(r[:, None]))
        object.__setattr__(self, "_moving", bool(np.any(w)))

    @property
    def n_obstacles(self) -> int:
        return self.centers.shape[0]

    @property
    def n_dims(self) -> int:
        return self.centers.shape[1]

    @property
    def moving(self) -> bool:
        """True if any obstacle has a nonzero velocity."""
        return self._moving

    def positions(self, t: float) -> np.ndarray:
        """Centers at time ``t`` seconds, shape (k, n_dims)."""
        return self.centers + self.velocities * float(t)

    def check_dims(self, n_dims: int) -> None:
        """Raise UsageError unless the obstacles have ``n_dims`` dimensions."""
        if n_dims != self.n_dims:
            raise UsageError(f"obstacles have {self.n_dims} dimensions, the motion has {n_dims}")

    @classmethod
    def stack(cls, parts: Sequence[Obstacles]) -> Obstacles:
        """All obstacles of ``parts`` (same n_dims) as one :class:`Obstacles`."""
        if not parts:
            raise DataError("no obstacles: nothing to stack")
        d = parts[0].n_dims
        for p in parts[1:]:
            if p.n_dims != d:
                raise UsageError(f"obstacles with {p.n_dims} and {d} dimensions cannot be mixed")
        return cls(
            np.concatenate([p.centers for p in parts]),
            np.concatenate([p.radii for p in parts]),
            np.concatenate([p.velocities for p in parts]),
        )

    def _slabs(self, x: np.ndarray, v: np.ndarray, t: float, tau: float | None):
        """Per-dimension slabs of ``a = x - o(t)`` (k, R) and of the relative velocity.

        The velocity slabs are (R,) for static obstacles and (k, R) for moving ones.
        """
        x = np.asarray(x, dtype=float)
        v = np.asarray(v, dtype=float)
        if x.ndim != 2 or v.shape != x.shape:
            raise UsageError(
                f"x and v must both have shape (n_runs, n_dims), got {x.shape} and {v.shape}"
            )
        d = self.n_dims
        if x.shape[1] != d:
            self.check_dims(x.shape[1])
        xT, vT, cT = x.T, v.T, self._cT
        if not self._moving:
            return [xT[i] - cT[i] for i in range(d)], [vT[i] for i in range(d)]
        if tau is None:
            raise UsageError(
                "moving obstacles need tau (the rollout's duration in seconds) to compare "
                "their velocity with the scaled velocity v = tau dx/dt"
            )
        wT = self._wT
        a = [xT[i] - (cT[i] + wT[i] * t) for i in range(d)]
        return a, [vT[i] - tau * wT[i] for i in range(d)]


def _check_finite_rows(a: np.ndarray, what: str) -> None:
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argwhere(bad)[0][0])
        raise DataError(f"{what} contain NaN or inf (first at obstacle {i})")


def _as_obstacles(obstacles) -> Obstacles:
    if isinstance(obstacles, Obstacles):
        return obstacles
    return Obstacles(obstacles)


def _check_tau(tau: float | None) -> float | None:
    if tau is None:
        return None
    t = float(tau)
    if not math.isfinite(t) or t <= 0:
        raise UsageError(f"tau must be positive, got {t!r}")
    return t


def _positive(value: float, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise UsageError(f"{what} must be positive, got {v!r}")
    return v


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
        The rollout's duration in seconds; needed only for moving obstacles.
    eps : float
        Distances to the surface are clipped at eps (units of the positions).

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
    ``q = lambda w^(beta-1) / p``.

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", _as_obstacles(self.obstacles))
        object.__setattr__(self, "lam", _positive(self.lam, "lam"))
        beta = _positive(self.beta, "beta")
        if beta < 1:
            raise UsageError(
                f"beta must be >= 1, got {beta!r} (below 1 the field is unbounded at theta = pi/2)"
            )
        object.__setattr__(self, "beta", beta)
        object.__setattr__(self, "tau", _check_tau(self.tau))
        object.__setattr__(self, "eps", _positive(self.eps, "eps"))

    def _terms(self, x, v, t):
        """Slabs a, vr (see :meth:`Obstacles._slabs`) and r, ||v||, w, p, all (k, R)."""
        a, vr = self.obstacles._slabs(x, v, t, self.tau)
        r2 = a[0] * a[0]
        av = a[0] * vr[0]
        vn2 = vr[0] * vr[0]
        for i in range(1, len(a)):
            r2 += a[i] * a[i]
            av += a[i] * vr[i]
            vn2 = vn2 + vr[i] * vr[i]
        r = np.sqrt(r2, out=r2)
        vn = np.sqrt(vn2)
        # w = -cos theta on the active region (v.a < 0), else 0. Where r ||v|| = 0,
        # v.a = 0 as well, and w = 0 / 1.
        den = r * vn
        den += den == 0.0
        np.negative(av, out=av)
        np.maximum(av, 0.0, out=av)
        w = np.divide(av, den, out=av)
        p = r - self.obstacles._rad
        np.maximum(p, self.eps, out=p)
        return a, vr, r, vn, w, p

    def potential(self, x: np.ndarray, v: np.ndarray, t: float = 0.0) -> np.ndarray:
        """``U(x, v)`` summed over the obstacles, shape (n_runs,).

        Parameters
        ----------
        x, v : array, shape (n_runs, n_dims)
            Position and scaled velocity ``tau dx/dt``.
        t : float
            Time in seconds (for moving obstacles).
        """
        _, _, _, vn, w, p = self._terms(x, v, t)
        return (self.lam * w**self.beta * vn / p).sum(axis=0)

    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The coupling term ``phi = -grad_x U``.

        Parameters
        ----------
        x, v : array, shape (n_runs, n_dims)
            Positions and scaled velocities ``tau dx/dt``.
        t : float
            Time in seconds (where moving obstacles are).

        Returns
        -------
        phi : array, shape (n_runs, n_dims)
            Added to ``tau dv/dt``, summed over the obstacles.
        """
        a, vr, r, vn, w, p = self._terms(x, v, t)
        beta = self.beta
        # q = lambda w^(beta-1) / p (w = 0 off the active region, and beta - 1 >= 0)
        if beta == 2.0:
            q = w * self.lam
        elif beta == 1.0:
            q = (w > 0.0) * self.lam
        else:
            q = w ** (beta - 1.0)
            q *= self.lam
        q /= p
        rc = np.maximum(r, self.eps)
        cv = q * beta
        cv /= rc  # coefficient of vr: q beta / r
        ca = q / p
        ca += cv
        ca *= w
        ca *= vn
        r[r == 0.0] = 1.0
        ca /= r  # coefficient of a: q w ||v|| (beta / r + 1 / p) / r
        d = len(a)
        out = np.empty((x.shape[0], d))
        static = vr[0].ndim == 1
        if static:
            cvs = cv.sum(axis=0)
        for i in range(d):
            col = (ca * a[i]).sum(axis=0)
            col += cvs * vr[i] if static else (cv * vr[i]).sum(axis=0)
            out[:, i] = col
        return out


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
        The rollout's duration in seconds; needed only for moving obstacles.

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
        obs = _as_obstacles(self.obstacles)
        if obs.n_dims not in (2, 3):
            raise UsageError(
                f"the steering-angle method works in 2-D and 3-D, the obstacles have "
                f"{obs.n_dims} dimensions"
            )
        object.__setattr__(self, "obstacles", obs)
        object.__setattr__(self, "gamma", _positive(self.gamma, "gamma"))
        object.__setattr__(self, "beta", _positive(self.beta, "beta"))
        object.__setattr__(self, "tau", _check_tau(self.tau))

    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The coupling term ``phi = gamma sum_j R_j v phi_j exp(-beta phi_j)``.

        Parameters
        ----------
        x, v : array, shape (n_runs, n_dims)
            Positions and scaled velocities ``tau dx/dt``.
        t : float
            Time in seconds (where moving obstacles are).

        Returns
        -------
        phi : array, shape (n_runs, n_dims)
            Added to ``tau dv/dt``, summed over the obstacles.
        """
        a, vr = self.obstacles._slabs(x, v, t, self.tau)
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


def movement_size(dmp) -> float:
    """Bounding-box diagonal of a primitive's learned movement (its default rollout).

    lambda of the potential field has units of length^2; the command line and
    task files give it relative to this size, so that one default suits
    centimetre strokes and metre reaches alike (see :func:`relative_lambda`).
    """
    from dmpctl.core.discrete.rollout import rollout

    x = rollout(dmp).x
    return float(np.linalg.norm(np.ptp(x, axis=0))) or 1.0


def relative_lambda(dmp, lam: float | None = None) -> float:
    """``lam * L^2`` with L = :func:`movement_size` (``lam`` defaults to DEFAULT_LAM)."""
    return (DEFAULT_LAM if lam is None else lam) * movement_size(dmp) ** 2


def avoidance(
    obstacles,
    method: str = "park",
    *,
    tau: float | None = None,
    lam: float | None = None,
    beta: float | None = None,
    gamma: float | None = None,
) -> DynamicPotentialField | SteeringAngle:
    """The coupling term of ``method`` (``park`` or ``steering``) for ``obstacles``.

    Parameters
    ----------
    obstacles : Obstacles or array, shape (k, n_dims)
    method : {"park", "steering"}
    tau : float, optional
        The rollout's duration, seconds (needed for moving obstacles).
    lam, beta, gamma : float, optional
        The method's parameters; None takes its default. ``lam`` belongs to ``park`` and
        ``gamma`` to ``steering``; giving the other method's parameter is a UsageError.
    """
    if method == "park":
        if gamma is not None:
            raise UsageError("gamma is a parameter of the steering method, not of park")
        return DynamicPotentialField(
            obstacles,
            lam=DEFAULT_LAM if lam is None else lam,
            beta=DEFAULT_BETA if beta is None else beta,
            tau=tau,
        )
    if method == "steering":
        if lam is not None:
            raise UsageError("lam is a parameter of the park method, not of steering")
        return SteeringAngle(
            obstacles,
            gamma=DEFAULT_GAMMA if gamma is None else gamma,
            beta=DEFAULT_STEER_BETA if beta is None else beta,
            tau=tau,
        )
    raise UsageError(f"unknown avoidance method {method!r} (known: {', '.join(METHODS)})")


def rollout_avoiding(
    dmp,
    obstacles,
    method: str = "park",
    *,
    lam: float | None = None,
    beta: float | None = None,
    gamma: float | None = None,
    couplings: Sequence = (),
    **kwargs,
):
    """:func:`dmpctl.core.coupling.stepper.rollout_coupled` with obstacle avoidance.

    The term's ``tau`` is the rollout's duration (``kwargs["duration"]``, default the
    primitive's), so moving obstacles work without further arguments. A single run
    (after broadcasting starts, goals and initial velocities) in 2-D or 3-D with static
    obstacles and no further couplings is integrated by :func:`_rk4_single`, the same RK4
    scheme in plain Python floats (numpy's per-call overhead dominates for one run);
    everything else by ``rollout_coupled``, vectorized across runs.

    Parameters
    ----------
    dmp : DMP
    obstacles : Obstacles or array, shape (k, n_dims)
    method, lam, beta, gamma
        See :func:`avoidance`.
    couplings : sequence of CouplingTerm
        Further terms, added after the avoidance term.
    **kwargs
        ``x0, goals, v0, duration, dt, t_end, goal_alpha`` of ``rollout_coupled``.

    Returns
    -------
    BatchTrajectory
        x, v, a of shape (n_runs, n_steps, n_dims).
    """
    from dmpctl.core.coupling.stepper import DMPStepper, rollout_coupled

    obstacles = _as_obstacles(obstacles)
    obstacles.check_dims(dmp.n_dims)
    duration = kwargs.get("duration")
    tau = dmp.tau if duration is None else duration
    term = avoidance(obstacles, method, tau=tau, lam=lam, beta=beta, gamma=gamma)
    unknown = set(kwargs) - {"x0", "goals", "v0", "duration", "dt", "t_end", "goal_alpha"}
    if not couplings and not unknown and not obstacles.moving and obstacles.n_dims in (2, 3):
        st = DMPStepper(
            dmp,
            x0=kwargs.get("x0"),
            goal=kwargs.get("goals"),
            v0=kwargs.get("v0"),
            duration=duration,
            goal_alpha=kwargs.get("goal_alpha"),
        )
        if st.n_runs == 1:
            return _rk4_single(dmp, st, term, kwargs.get("dt"), kwargs.get("t_end"))
    return rollout_coupled(dmp, couplings=(term, *couplings), **kwargs)


def _park3(x0, x1, x2, v0, v1, v2, obs, lam, beta, eps):
    """:class:`DynamicPotentialField` at one state in plain floats (static obstacles, 3-D)."""
    o0 = o1 = o2 = 0.0
    vn = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if vn == 0.0:
        return o0, o1, o2
    bm1 = beta - 1.0
    for c0, c1, c2, rad in obs:
        a0 = x0 - c0
        a1 = x1 - c1
        a2 = x2 - c2
        av = a0 * v0 + a1 * v1 + a2 * v2
        if av >= 0.0:
            continue
        r = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        w = -av / (r * vn)
        p = r - rad
        if p < eps:
            p = eps
        rc = r if r > eps else eps
        q = lam * w**bm1 / p
        cv = q * beta / rc
        ca = (cv + q / p) * w * vn / r
        o0 += cv * v0 + ca * a0
        o1 += cv * v1 + ca * a1
        o2 += cv * v2 + ca * a2
    return o0, o1, o2


def _steer3(x0, x1, x2, v0, v1, v2, obs, gamma, beta, eps):
    """:class:`SteeringAngle` at one state in plain floats (static obstacles, 3-D)."""
    o0 = o1 = o2 = 0.0
    for c0, c1, c2, _ in obs:
        b0 = c0 - x0
        b1 = c1 - x1
        b2 = c2 - x2
        r0 = b1 * v2 - b2 * v1
        r1 = b2 * v0 - b0 * v2
        r2 = b0 * v1 - b1 * v0
        cn = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if cn == 0.0:
            continue
        ang = math.atan2(cn, b0 * v0 + b1 * v1 + b2 * v2)
        r0 /= cn
        r1 /= cn
        r2 /= cn
        m = gamma * ang * math.exp(-beta * ang)
        o0 += m * (r1 * v2 - r2 * v1)
        o1 += m * (r2 * v0 - r0 * v2)
        o2 += m * (r0 * v1 - r1 * v0)
    return o0, o1, o2


def _rk4_single(dmp, st, term, dt, t_end):
    """One run of :func:`dmpctl.core.coupling.stepper._rk4_fixed_goal` in plain Python floats.

    The same scheme, stage for stage (F exact at the stage times, the first stage reused
    as the sample's acceleration), for static obstacles in 2-D (embedded in 3-D with
    z = 0, which leaves every z component exactly 0) or 3-D.
    """
    from dmpctl.core.discrete.rollout import time_grid
    from dmpctl.core.trajectory import BatchTrajectory
    from dmpctl.core.validation import check_positive

    dt = dmp.dt if dt is None else check_positive(dt, "dt")
    tau = st.tau
    t = time_grid(tau, dt, t_end)
    n, d = t.shape[0], dmp.n_dims
    h = (t[1] - t[0]) / tau
    hh, h6 = 0.5 * h, h / 6.0
    K, D = float(dmp.K), float(dmp.D)
    u = np.arange(n) * h
    sysf = dmp.system

    def inputs(uu):
        s = np.exp(-dmp.alpha * uu)
        F = sysf.input(s[:, None], dmp.forcing(s), st.x0[0], st.g[0])
        return np.pad(F, ((0, 0), (0, 3 - d))).tolist()

    Fg, Fm = inputs(u), inputs(u[:-1] + 0.5 * h)
    obs = [
        (*(float(c) for c in np.pad(ctr, (0, 3 - d))), float(r))
        for ctr, r in zip(term.obstacles.centers, term.obstacles.radii, strict=True)
    ]
    if isinstance(term, DynamicPotentialField):
        field_fn, p1, p2, p3 = _park3, term.lam, term.beta, term.eps
    else:
        field_fn, p1, p2, p3 = _steer3, term.gamma, term.beta, 0.0
    x0, x1, x2 = np.pad(st.x[0], (0, 3 - d)).tolist()
    v0, v1, v2 = np.pad(st.v[0], (0, 3 - d)).tolist()
    e0, e1, e2 = Fg[0]
    p0, q1, q2 = field_fn(x0, x1, x2, v0, v1, v2, obs, p1, p2, p3)
    a0 = e0 - K * x0 - D * v0 + p0
    a1 = e1 - K * x1 - D * v1 + q1
    a2 = e2 - K * x2 - D * v2 + q2
    out = [(x0, x1, x2, v0, v1, v2, a0, a1, a2)]
    append = out.append
    for k in range(n - 1):
        m0, m1, m2 = Fm[k]
        e0, e1, e2 = Fg[k + 1]
        y0, y1, y2 = x0 + hh * v0, x1 + hh * v1, x2 + hh * v2
        w0, w1, w2 = v0 + hh * a0, v1 + hh * a1, v2 + hh * a2
        p0, q1, q2 = field_fn(y0, y1, y2, w0, w1, w2, obs, p1, p2, p3)
        b0 = m0 - K * y0 - D * w0 + p0
        b1 = m1 - K * y1 - D * w1 + q1
        b2 = m2 - K * y2 - D * w2 + q2
        sx0, sx1, sx2, sv0, sv1, sv2 = w0, w1, w2, b0, b1, b2
        y0, y1, y2 = x0 + hh * w0, x1 + hh * w1, x2 + hh * w2
        w0, w1, w2 = v0 + hh * b0, v1 + hh * b1, v2 + hh * b2
        p0, q1, q2 = field_fn(y0, y1, y2, w0, w1, w2, obs, p1, p2, p3)
        b0 = m0 - K * y0 - D * w0 + p0
        b1 = m1 - K * y1 - D * w1 + q1
        b2 = m2 - K * y2 - D * w2 + q2
        sx0, sx1, sx2 = sx0 + w0, sx1 + w1, sx2 + w2
        sv0, sv1, sv2 = sv0 + b0, sv1 + b1, sv2 + b2
        y0, y1, y2 = x0 + h * w0, x1 + h * w1, x2 + h * w2
        w0, w1, w2 = v0 + h * b0, v1 + h * b1, v2 + h * b2
        p0, q1, q2 = field_fn(y0, y1, y2, w0, w1, w2, obs, p1, p2, p3)
        b0 = e0 - K * y0 - D * w0 + p0
        b1 = e1 - K * y1 - D * w1 + q1
        b2 = e2 - K * y2 - D * w2 + q2
        x0 += h6 * (v0 + 2.0 * sx0 + w0)
        x1 += h6 * (v1 + 2.0 * sx1 + w1)
        x2 += h6 * (v2 + 2.0 * sx2 + w2)
        v0 += h6 * (a0 + 2.0 * sv0 + b0)
        v1 += h6 * (a1 + 2.0 * sv1 + b1)
        v2 += h6 * (a2 + 2.0 * sv2 + b2)
        p0, q1, q2 = field_fn(x0, x1, x2, v0, v1, v2, obs, p1, p2, p3)
        a0 = e0 - K * x0 - D * v0 + p0
        a1 = e1 - K * x1 - D * v1 + q1
        a2 = e2 - K * x2 - D * v2 + q2
        append((x0, x1, x2, v0, v1, v2, a0, a1, a2))
    S = np.array(out)
    X = S[None, :, 0:d]
    V = S[None, :, 3 : 3 + d] / tau
    A = S[None, :, 6 : 6 + d] / (tau * tau)
    return BatchTrajectory(t, np.ascontiguousarray(X), V, A, dmp.names)


def clearance(x: np.ndarray, obstacles, t: np.ndarray) -> np.ndarray:
    """Distance to the nearest obstacle surface at every sample, shape (n_runs, n_steps).

    Parameters
    ----------
    x : array, shape (n_runs, n_steps, n_dims) or (n_steps, n_dims)
    obstacles : Obstacles or array, shape (k, n_dims)
    t : array, shape (n_steps,)
        Sample times in seconds (moving obstacles are at ``c + w t``).

    Returns
    -------
    array, shape (n_runs, n_steps) (or (n_steps,) for a 2-D ``x``)
        ``min_j ||x - o_j(t)|| - R_j``: negative inside an obstacle.
    """
    obstacles = _as_obstacles(obstacles)
    x = np.asarray(x, dtype=float)
    single = x.ndim == 2
    if single:
        x = x[None]
    if x.ndim != 3:
        raise UsageError(f"x must have shape (n_runs, n_steps, n_dims), got {x.shape}")
    obstacles.check_dims(x.shape[2])
    t = np.asarray(t, dtype=float)
    if t.shape != (x.shape[1],):
        raise UsageError(f"t must have shape ({x.shape[1]},), got {t.shape}")
    out = np.full(x.shape[:2], np.inf)
    for c, r, w in zip(obstacles.centers, obstacles.radii, obstacles.velocities, strict=True):
        d2 = np.zeros(x.shape[:2])
        for i in range(x.shape[2]):
            diff = x[:, :, i] - (c[i] + w[i] * t)
            d2 += diff * diff
        np.minimum(out, np.sqrt(d2) - r, out=out)
    return out[0] if single else out


def min_clearance(x: np.ndarray, obstacles, t: np.ndarray) -> np.ndarray:
    """Minimum over time and obstacles of the distance to the surface, shape (n_runs,).

    Parameters
    ----------
    x : array, shape (n_runs, n_steps, n_dims) or (n_steps, n_dims)
    obstacles : Obstacles or array, shape (k, n_dims)
    t : array, shape (n_steps,)
        Sample times, seconds.

    Returns
    -------
    array, shape (n_runs,) (a 0-d array for a 2-D ``x``)
        Negative if a run enters an obstacle.
    """
    return clearance(x, obstacles, t).min(axis=-1)


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def parse_obstacle(text: str) -> tuple[np.ndarray, float]:
    """Parse a CLI obstacle ``x,y[,z][,r=R]`` into ``(center (2,) or (3,), radius)``.

    Raises
    ------
    UsageError
        With the offending text, e.g. ``obstacle '1,a': 'a' is not a number
        (expected x,y[,z][,r=R])``.
    """
    where = f"obstacle {text!r}"
    parts = [p.strip() for p in str(text).split(",")]
    if not text.strip():
        raise UsageError(f"{where}: empty (expected {SPEC_HELP})")
    radius = 0.0
    coords: list[float] = []
    for i, part in enumerate(parts):
        if part.lower().startswith("r="):
            if i != len(parts) - 1:
                raise UsageError(f"{where}: r=R must come last (expected {SPEC_HELP})")
            value = _number(part[2:])
            if value is None:
                raise UsageError(f"{where}: radius {part[2:]!r} is not a number")
            if not math.isfinite(value) or value < 0:
                raise UsageError(f"{where}: radius must be >= 0 and finite, got {part[2:]!r}")
            radius = value
            continue
        if not part:
            raise UsageError(f"{where}: empty coordinate {i + 1} (expected {SPEC_HELP})")
        value = _number(part)
        if value is None:
            raise UsageError(f"{where}: {part!r} is not a number (expected {SPEC_HELP})")
        if not math.isfinite(value):
            raise UsageError(f"{where}: coordinate {i + 1} must be finite, got {part!r}")
        coords.append(value)
    if len(coords) not in (2, 3):
        raise UsageError(
            f"{where}: {len(coords)} coordinate{'s' if len(coords) != 1 else ''}; "
            f"expected 2 or 3 ({SPEC_HELP})"
        )
    return np.array(coords), radius


def parse_obstacles(texts: Sequence[str]) -> Obstacles:
    """Several CLI obstacle strings (see :func:`parse_obstacle`) as one :class:`Obstacles`."""
    if not texts:
        raise UsageError("no obstacles given")
    parsed = [parse_obstacle(t) for t in texts]
    d = parsed[0][0].shape[0]
    for text, (c, _) in zip(texts, parsed, strict=True):
        if c.shape[0] != d:
            raise UsageError(
                f"obstacle {text!r} has {c.shape[0]} coordinates, obstacle {texts[0]!r} has {d}"
            )
    return Obstacles(np.array([c for c, _ in parsed]), np.array([r for _, r in parsed]))


_CSV_COLUMNS = ("x", "y", "z", "r", "vx", "vy", "vz")


def read_obstacles_csv(path: str | os.PathLike) -> Obstacles:
    """Read obstacles from a CSV file with the header ``x,y[,z][,r][,vx,vy[,vz]]``.

    Columns may come in any order; ``r`` defaults to 0 and the velocities (per second)
    to 0. Blank lines are skipped.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    Obstacles

    Raises
    ------
    DataError
        Naming the file and line, e.g. ``obs.csv, line 3, column 'r': radius must be >= 0,
        got '-1'``.
    """
    name = os.fspath(path)
    try:
        with open(name, newline="", encoding="utf-8-sig") as fh:
            rows = [(i + 1, row) for i, row in enumerate(csv.reader(fh))]
    except OSError as exc:
        raise DataError(f"{name}: cannot read obstacles file: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise DataError(f"{name}: not a CSV text file: {exc}") from None
    rows = [(n, row) for n, row in rows if any(cell.strip() for cell in row)]
    if not rows:
        raise DataError(f"{name}: empty obstacles file (expected a header {CSV_HELP})")
    hline, header = rows[0]
    cols = [c.strip().lower() for c in header]
    where = f"{name}, line {hline}"
    for c in cols:
        if c not in _CSV_COLUMNS:
            raise DataError(f"{where}: unknown column {c!r} (expected {CSV_HELP})")
    for c in cols:
        if cols.count(c) > 1:
            raise DataError(f"{where}: duplicate column {c!r}")
    for c in ("x", "y"):
        if c not in cols:
            raise DataError(f"{where}: missing column {c!r} (expected {CSV_HELP})")
    pos = ["x", "y"] + (["z"] if "z" in cols else [])
    vel_cols = [c for c in ("vx", "vy", "vz") if c in cols]
    want_vel = ["vx", "vy", "vz"][: len(pos)]
    if vel_cols and vel_cols != want_vel:
        raise DataError(
            f"{where}: velocity columns must be {','.join(want_vel)} for "
            f"{len(pos)}-D obstacles, got {','.join(vel_cols)}"
        )
    idx = {c: cols.index(c) for c in cols}
    centers, radii, vels = [], [], []
    for n, row in rows[1:]:
        if len(row) != len(cols):
            raise DataError(
                f"{name}, line {n}: {len(row)} values, expected {len(cols)} ({','.join(cols)})"
            )
        vals = {}
        for c in cols:
            cell = row[idx[c]].strip()
            value = _number(cell)
            if value is None:
                raise DataError(f"{name}, line {n}, column {c!r}: {cell!r} is not a number")
            if not math.isfinite(value):
                raise DataError(
                    f"{name}, line {n}, column {c!r}: value must be finite, got {cell!r}"
                )
            vals[c] = value
        if vals.get("r", 0.0) < 0:
            raise DataError(
                f"{name}, line {n}, column 'r': radius must be >= 0, got {row[idx['r']].strip()!r}"
            )
        centers.append([vals[c] for c in pos])
        radii.append(vals.get("r", 0.0))
        vels.append([vals[c] for c in want_vel] if vel_cols else [0.0] * len(pos))
    if not centers:
        raise DataError(f"{name}: no obstacles (only a header)")
    return Obstacles(np.array(centers), np.array(radii), np.array(vels))
