"""Obstacle avoidance asked of a job: the obstacles, the method, and its parameters."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.primitive import Primitive


@dataclass(frozen=True)
class Avoidance:
    """Steer around ``obstacles`` (:class:`dmpctl.core.coupling.obstacles.Obstacles`).

    ``method`` is ``park`` (dynamic potential field) or ``steering``; ``lam``
    (park) is relative to the movement's size L, the field using ``lam L^2``
    (lambda has units of length squared), so that one default suits
    centimetre strokes and metre reaches; ``beta``, ``gamma``: None takes the
    method's default. ``margin`` (metres) is for a robot's links (:meth:`for_arm`).
    """

    obstacles: object
    method: str = "park"
    lam: float | None = None
    beta: float | None = None
    gamma: float | None = None
    margin: float | None = None

    def for_arm(self, arm):
        """The avoidance of ``arm``'s links (:class:`dmpctl.robot.avoid.ArmAvoidance`):
        a joint-space primitive with a robot, the obstacles in its base frame."""
        from dmpctl.robot.avoid import ArmAvoidance

        return ArmAvoidance(arm, self.obstacles, margin=self.margin)

    def field_lambda(self, prim: Primitive) -> float | None:
        """The potential field's absolute lambda for ``prim`` (None for steering)."""
        if self.method != "park":
            return None
        from dmpctl.core.coupling.avoidance import relative_lambda

        return relative_lambda(prim, self.lam)

    def terms(self, prim: Primitive) -> tuple:
        """The coupling terms that steer ``prim`` around the obstacles."""
        from dmpctl.core.coupling.avoidance import avoidance

        self.obstacles.check_dims(len(prim.point_names))
        lam = self.field_lambda(prim)
        term = avoidance(self.obstacles, self.method, lam=lam, beta=self.beta, gamma=self.gamma)
        return (term,)

    def min_clearance(self, x: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Smallest distance to an obstacle's surface per run, x (n_runs, n_steps, n_points)."""
        from dmpctl.core.coupling.obstacles import min_clearance

        return min_clearance(x, self.obstacles, t)

    def report(self, prim: Primitive, request, r) -> dict:
        """What a rollout's summary says of the avoidance: ``min_clearance`` of rollout
        ``r`` (of ``request`` with :meth:`terms` added) and :meth:`info`."""
        return {"min_clearance": float(self.min_clearance(r.path.x[None], r.path.t)[0])} | (
            self.info(prim)
        )

    def info(self, prim: Primitive) -> dict:
        """What a summary reports about the avoidance."""
        out: dict = {"avoidance": self.method}
        if self.method == "park":
            out["lambda"] = self.field_lambda(prim)
        return out
