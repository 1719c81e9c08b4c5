"""Spherical obstacles, possibly moving, and a path's clearance from them.

:class:`Obstacles` holds k spheres: centers ``c_j``, radii ``R_j >= 0`` (0 is a point)
and velocities ``w_j`` (per second) of moving obstacles, at ``o_j(t) = c_j + w_j t``.
The fields that steer around them are coupling terms (:mod:`dmpctl.core.coupling`):
:mod:`.park` (dynamic potential field, Park et al. 2008) and :mod:`.steering`
(steering angle, Hoffmann et al. 2009); :mod:`.avoidance` picks one by name. Both see a
moving obstacle through the relative scaled velocity ``v - tau w_j``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from dmpctl.core.validation import check_parameter
from dmpctl.errors import DataError, UsageError

#: Kinds of point fields around obstacles (:class:`dmpctl.core.coupling.PointTerm`): the
#: potential field (:mod:`.park`) and the steering angle (:mod:`.steering`).
PARK, STEERING = 0, 1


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

    def tau_for(self, tau: float | None) -> float:
        """The ``tau`` a field compares the obstacles' velocities with: ``tau`` (seconds),
        or 0.0 for static obstacles without one; UsageError for moving ones without."""
        if tau is not None:
            return float(tau)
        if self._moving:
            raise UsageError(
                "moving obstacles need tau (the rollout's duration in seconds) to compare "
                "their velocity with the scaled velocity v = tau dx/dt"
            )
        return 0.0


def _check_finite_rows(a: np.ndarray, what: str) -> None:
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argwhere(bad)[0][0])
        raise DataError(f"{what} contain NaN or inf (first at obstacle {i})")


def as_obstacles(obstacles) -> Obstacles:
    """``obstacles`` as :class:`Obstacles` (an array (k, n_dims) is k point obstacles)."""
    if isinstance(obstacles, Obstacles):
        return obstacles
    return Obstacles(obstacles)


#: A field parameter as a finite float > 0 (UsageError naming it otherwise); the fields'
#: modules (park, steering) take it from here.
positive = check_parameter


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
    obstacles = as_obstacles(obstacles)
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
