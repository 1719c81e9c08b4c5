"""Obstacle avoidance by name: the field of a method, and its strength for a primitive.

Two methods, both coupling terms (:mod:`dmpctl.core.coupling`), vectorized across runs
and obstacles: ``park``, the dynamic potential field of Park et al. 2008
(:mod:`.park`), and ``steering``, the steering angle of Hoffmann et al. 2009
(:mod:`.steering`).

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

from dmpctl.core.coupling.park import DEFAULT_BETA, DEFAULT_LAM, DynamicPotentialField
from dmpctl.core.coupling.scale import movement_size, relative_lambda  # noqa: F401 (public here)
from dmpctl.core.coupling.steering import DEFAULT_GAMMA, DEFAULT_STEER_BETA, SteeringAngle
from dmpctl.errors import UsageError

METHODS = ("park", "steering")


def avoidance(
    obstacles,
    method: str = "park",
    *,
    lam: float | None = None,
    beta: float | None = None,
    gamma: float | None = None,
) -> DynamicPotentialField | SteeringAngle:
    """The coupling term of ``method`` (``park`` or ``steering``) for ``obstacles``.

    Parameters
    ----------
    obstacles : Obstacles or array, shape (k, n_dims)
    method : {"park", "steering"}
    lam, beta, gamma : float, optional
        The method's parameters; None takes its default. ``lam`` belongs to ``park`` and
        ``gamma`` to ``steering``; giving the other method's parameter is a UsageError.
        A given ``lam`` is absolute (units of length squared); without it the field's
        lambda is ``DEFAULT_LAM`` relative to the movement's size, ``DEFAULT_LAM L^2``
        (``DynamicPotentialField(relative=True)``, :func:`relative_lambda`), as on the
        command line.

    The term needs no timing: a stepper binds it to the rollout's duration (and a
    relative field to the primitive it rolls out).
    """
    if method not in METHODS:
        raise UsageError(f"unknown avoidance method {method!r} (known: {', '.join(METHODS)})")
    other, name, value = ("steering", "gamma", gamma) if method == "park" else ("park", "lam", lam)
    if value is not None:
        raise UsageError(f"{name} is a parameter of the {other} method, not of {method}")
    if method == "park":
        beta = DEFAULT_BETA if beta is None else beta
        if lam is None:  # relative to the movement's size, bound by the stepper
            return DynamicPotentialField(obstacles, lam=DEFAULT_LAM, beta=beta, relative=True)
        return DynamicPotentialField(obstacles, lam=lam, beta=beta)
    gamma = DEFAULT_GAMMA if gamma is None else gamma
    return SteeringAngle(obstacles, gamma=gamma, beta=DEFAULT_STEER_BETA if beta is None else beta)
