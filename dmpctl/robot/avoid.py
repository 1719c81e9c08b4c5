"""Obstacles for a robot's links, as a job asks for them: the term, the clearances.

A joint-space primitive with a robot (:class:`dmpctl.robot.arm.Arm`) is steered by
:class:`dmpctl.core.coupling.links.LinkAvoidance` (Maciejewski and Klein 1985: the end
effector on course, the links cleared in its Jacobian's null space) around obstacles given
in the robot's base frame. The margin defaults to
:data:`dmpctl.robot.links.MARGIN_FRACTION` of the robot's size.

A run's link clearance is the smallest distance, over its samples, of any control point's
sphere (:func:`dmpctl.robot.links.link_points`) to any obstacle's surface, with the link
and the obstacle where it is reached; below 0 the run collides. Its end-effector deviation
is the largest distance between its end effector and the unperturbed rollout's at the same
time.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from dmpctl.core.coupling.links import ArmGeometry, LinkAvoidance, ToolField
from dmpctl.robot.arm import Arm

#: What :attr:`ArmAvoidance.mode` may be: link avoidance, the end-effector-only baseline.
MODES = ("links", "tool")


@dataclass(frozen=True)
class ArmAvoidance:
    """Steer ``arm`` around ``obstacles`` (3-D, the robot's base frame).

    margin : metres (None: the default of the robot's size); mode : ``links`` (the
    coupling above) or ``tool`` (:class:`dmpctl.core.coupling.links.ToolField`, the Park
    field on the end effector, with ``lam`` absolute, m^2); lam: None, the field's default
    scaled to the robot's size.
    """

    arm: Arm
    obstacles: object
    margin: float | None = None
    mode: str = "links"
    lam: float | None = None

    @cached_property
    def geometry(self) -> ArmGeometry:
        from dmpctl.robot.links import arm_geometry

        return arm_geometry(self.arm)

    @cached_property
    def margin_used(self) -> float:
        from dmpctl.robot.links import default_margin

        return default_margin(self.arm) if self.margin is None else float(self.margin)

    def terms(self, prim=None) -> tuple:
        """The coupling term (``prim`` is not needed: the arm's joints are its dimensions)."""
        if self.mode == "tool":
            from dmpctl.core.coupling.park import DEFAULT_LAM, DynamicPotentialField
            from dmpctl.robot.links import robot_size

            lam = DEFAULT_LAM * robot_size(self.arm) ** 2 if self.lam is None else self.lam
            return (ToolField(self.geometry, DynamicPotentialField(self.obstacles, lam=lam)),)
        return (LinkAvoidance(self.geometry, self.obstacles, self.margin_used),)

    def clearances(self, x: np.ndarray) -> np.ndarray:
        """(n_runs, n_steps, m_points, k) distances of the points' spheres to the surfaces
        for configurations ``x (n_runs, n_steps, n_joints)``."""
        R, n, d = x.shape
        c = self.geometry.clearances(x.reshape(-1, d), self.term_obstacles)
        return c.reshape(R, n, *c.shape[1:])

    @cached_property
    def term_obstacles(self):
        from dmpctl.core.coupling.obstacles import as_obstacles

        return as_obstacles(self.obstacles)

    def link_clearance(self, x: np.ndarray) -> tuple[np.ndarray, list[str], np.ndarray]:
        """Per run of ``x (n_runs, n_steps, n_joints)``: the minimum clearance (n_runs,),
        the link where it is reached and the obstacle's index (n_runs,)."""
        c = self.clearances(x)
        R = c.shape[0]
        flat = c.reshape(R, -1)
        at = flat.argmin(axis=1)
        m, k = c.shape[2], c.shape[3]
        point, obstacle = (at // k) % m, at % k
        links = [self.geometry.link_names[self.geometry.point_links[p]] for p in point]
        return flat[np.arange(R), at], links, obstacle

    def min_clearance(self, x: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
        """The minimum link clearance per run (n_runs,) (``t`` unused: static obstacles)."""
        return self.link_clearance(x)[0]

    def ee_deviation(self, x: np.ndarray, x_unperturbed: np.ndarray) -> np.ndarray:
        """Largest end-effector distance (n_runs,) between runs ``x`` and the unperturbed
        ones ``x_unperturbed``, both (n_runs, n_steps, n_joints), sample by sample."""
        p = self.arm.poses(x)[0]
        p0 = self.arm.poses(x_unperturbed)[0]
        return np.linalg.norm(p - p0, axis=-1).max(axis=-1)

    def columns(self, x: np.ndarray, x_unperturbed: np.ndarray | None = None) -> dict:
        """Summary columns of runs ``x (n_runs, n_steps, n_joints)``: ``link_clearance``,
        ``link_clearance_link`` (names, dtype object), ``link_clearance_obstacle``,
        ``ee_deviation`` (from the unperturbed runs ``x_unperturbed``, when given) and
        ``collision`` (1.0 where the clearance is below 0, else 0.0), each (n_runs,)."""
        c, links, obstacle = self.link_clearance(x)
        out = {
            "link_clearance": c,
            "link_clearance_link": np.array(links, dtype=object),
            "link_clearance_obstacle": obstacle.astype(float),
        }
        if x_unperturbed is not None:
            out["ee_deviation"] = self.ee_deviation(x, x_unperturbed)
        out["collision"] = (c < 0).astype(float)
        return out

    def report(self, prim, request, r) -> dict:
        """:meth:`summary` of rollout ``r`` of ``prim``, the unperturbed one ``request``
        rolled out without the term (``r``: with it)."""
        return self.summary(r.path.x, prim.rollout(request).path.x)

    def summary(self, x: np.ndarray, x_unperturbed: np.ndarray) -> dict:
        """``link_clearance`` ({min, link, obstacle}), ``ee_deviation``, ``collision`` and
        the avoidance's parameters, of one run ``x (n_steps, n_joints)``."""
        col = self.columns(x[None], x_unperturbed[None])
        return {
            **clearance_summary(col),
            "ee_deviation": float(col["ee_deviation"][0]),
            "avoidance": self.mode,
            "margin": self.margin_used,
        }


def clearance_summary(columns: dict[str, np.ndarray], run: int = 0) -> dict:
    """``link_clearance`` ({min, link, obstacle}) and ``collision`` of run ``run`` of
    summary ``columns`` (:meth:`ArmAvoidance.columns`), as ``--json`` gives them."""
    return {
        "link_clearance": {
            "min": float(columns["link_clearance"][run]),
            "link": str(columns["link_clearance_link"][run]),
            "obstacle": int(columns["link_clearance_obstacle"][run]),
        },
        "collision": bool(columns["collision"][run] > 0),
    }
