"""What a Cartesian DMP learns, and its stored mapping.

:class:`CartesianModel` holds the learned parameters: the internal 6-D discrete DMP over
position and rotation vector (:mod:`dmpctl.core.cartesian.coordinates`) and the
demonstration's start and goal orientations. The primitive interface built on it is
:class:`dmpctl.core.cartesian.primitive.CartesianDMP`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, Self

import numpy as np

from dmpctl.core.basis import Kernels
from dmpctl.core.cartesian.coordinates import (
    INTERNAL_NAMES,
    POSE_NAMES,
    POSITION_NAMES,
    rotation_state,
)
from dmpctl.core.discrete.model import DMP, mapping_version, read_gate, read_tail_weights
from dmpctl.core.formulation import FORMULATIONS
from dmpctl.core.mapping import MappingReader

#: As the discrete kind's (:func:`~dmpctl.core.discrete.model.mapping_version`): version 3
#: has tail signals (``tail_weights``), version 2 the gated forcing term (``gate``), version
#: 1 neither.
MAPPING_VERSION = 3
#: The keys a stored Cartesian primitive must have (``version``, ``placement`` and
#: ``regression`` have defaults).
REQUIRED = (
    "formulation weights centers widths K D alpha x0 goal v0 q0 q_goal omega0 tau dt names units"
).split()


@dataclass(frozen=True)
class CartesianModel:
    """The learned parameters of a Cartesian DMP: position and orientation on one phase.

    Parameters
    ----------
    dmp : DMP
        The internal 6-D discrete DMP over ``x, y, z`` and the rotation vector
        ``e = 2 log(q g*)`` (``rx, ry, rz``, rad). Its start and goal for e are
        ``2 log(q0 q_goal*)`` and 0, and its v0 for e is ``J_l(e0)^-1 omega0``.
    q0, q_goal : array, shape (4,)
        Start and goal orientation of the demonstration (w, x, y, z), with the signs of the
        continuous demonstration: ``q_goal q0*`` carries the learned winding.
    omega0 : array, shape (3,)
        Initial angular velocity of the demonstration, world frame, rad/s.
    units : tuple of str, length 7
        Units of ``x y z qw qx qy qz``.
    """

    dmp: DMP
    q0: np.ndarray
    q_goal: np.ndarray
    omega0: np.ndarray
    units: tuple[str, ...] = ("m", "m", "m", "", "", "", "")

    @property
    def names(self) -> tuple[str, ...]:
        """``x y z qw qx qy qz``: the pose coordinates (7, for 6 degrees of freedom)."""
        return POSE_NAMES

    @property
    def point_names(self) -> tuple[str, ...]:
        """``x y z``: what starts, goals, velocities and limits are given in."""
        return POSITION_NAMES

    @property
    def n_dims(self) -> int:
        """7: the pose coordinates x, y, z, qw, qx, qy, qz."""
        return len(POSE_NAMES)

    @property
    def n_kernels(self) -> int:
        return self.dmp.n_kernels

    @property
    def tau(self) -> float:
        """Duration of the demonstration, seconds (the time constant)."""
        return self.dmp.tau

    @property
    def duration(self) -> float:
        """Duration of the demonstration, seconds (= :attr:`tau`)."""
        return self.dmp.tau

    @property
    def dt(self) -> float:
        return self.dmp.dt

    @property
    def x0(self) -> np.ndarray:
        """Start position (3,)."""
        return self.dmp.x0[:3]

    @property
    def goal(self) -> np.ndarray:
        """Goal position (3,)."""
        return self.dmp.goal[:3]

    @property
    def v0(self) -> np.ndarray:
        """Initial linear velocity (3,), per second."""
        return self.dmp.v0[:3]

    @property
    def position(self) -> DMP:
        """The position part as a 3-D :class:`DMP` (same kernels, phase and tau)."""
        d = self.dmp
        return replace(
            d,
            weights=d.weights[:, :3],
            pastor_weights=None if d.pastor_weights is None else d.pastor_weights[:3],
            tail_weights=None if d.tail_weights is None else d.tail_weights[:, :3],
            x0=d.x0[:3],
            goal=d.goal[:3],
            v0=d.v0[:3],
            names=POSITION_NAMES,
            units=self.units[:3],
        )

    def to_mapping(self) -> dict:
        """Plain arrays, numbers and strings: what the HDF5 library stores.

        ``weights`` is (n_kernels, 6): columns x, y, z, rx, ry, rz (position and rotation
        vector relative to the goal). ``x0, goal, v0`` are the position's (3,);
        ``q0, q_goal`` (4,) and ``omega0`` (3,) the orientation's.
        """
        d = self.dmp
        out = {
            "version": mapping_version(d.gate),
            "formulation": d.formulation,
            "weights": np.array(d.weights, dtype=float),
            "centers": np.array(d.kernels.centers, dtype=float),
            "widths": np.array(d.kernels.widths, dtype=float),
            "placement": d.kernels.placement,
            "K": float(d.K),
            "D": float(d.D),
            "alpha": float(d.alpha),
            "x0": np.array(d.x0[:3], dtype=float),
            "goal": np.array(d.goal[:3], dtype=float),
            "v0": np.array(d.v0[:3], dtype=float),
            "q0": np.array(self.q0, dtype=float),
            "q_goal": np.array(self.q_goal, dtype=float),
            "omega0": np.array(self.omega0, dtype=float),
            "tau": float(d.tau),
            "dt": float(d.dt),
            "names": POSE_NAMES,
            "units": tuple(self.units),
            "regression": d.regression,
        }
        return {**out, **d.gate_fields()}

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any], where: str = "") -> Self:
        """Rebuild from :meth:`to_mapping`'s output; DataError names what is wrong."""
        r = MappingReader(m, "cartesian", where)
        r.require(REQUIRED)
        gate = read_gate(r)
        w = r.array("weights", (None, 6))
        n_k = w.shape[0]
        wp = None if gate == "phase" else r.array("pastor_weights", (6,))
        centers, widths = r.array("centers", (n_k,)), r.array("widths", (n_k,), positive=True)
        x0, goal, v0 = (r.array(k, (3,)) for k in ("x0", "goal", "v0"))
        q0, q_goal = r.array("q0", (4,)), r.array("q_goal", (4,))
        omega0 = r.array("omega0", (3,))
        for key, q in (("q0", q0), ("q_goal", q_goal)):
            if abs(np.linalg.norm(q) - 1.0) > 1e-6:
                raise r.fail(f"{key} must be a unit quaternion")
        names = r.names("names", len(POSE_NAMES))
        if names != POSE_NAMES:
            raise r.fail(f"names must be {' '.join(POSE_NAMES)}, got {' '.join(names)}")
        units = r.names("units", len(POSE_NAMES))
        x6, goal6, v6 = internal_vectors((x0, goal, v0), (q0, q_goal, omega0))
        dmp = DMP(
            weights=w,
            kernels=Kernels(centers, widths, r.text("placement", default="")),
            formulation=r.text("formulation", sorted(FORMULATIONS)),
            K=r.number("K"),
            D=r.number("D"),
            alpha=r.number("alpha"),
            x0=x6,
            goal=goal6,
            v0=v6,
            tau=r.number("tau"),
            dt=r.number("dt"),
            names=INTERNAL_NAMES,
            units=units[:3] + ("rad",) * 3,
            regression=r.text("regression", default="ridge"),
            gate=gate,
            pastor_weights=wp,
            tail_weights=read_tail_weights(r, gate, 6),
        )
        return cls(dmp, q0, q_goal, omega0, units)


def internal_vectors(position, orientation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start, goal and initial rate (6,) of the internal DMP.

    ``position = (x0, goal, v0)`` (3,) each are the position's; ``orientation = (q0,
    q_goal, omega0)`` gives the rotation vector's start ``e0 = 2 log(q0 q_goal*)``, its
    goal 0 and its initial rate ``J_l(e0)^-1 omega0``.
    """
    x0, goal, v0 = position
    q0, q_goal, omega0 = orientation
    e0, de0 = rotation_state(q0, omega0, q_goal)
    return np.concatenate([x0, e0]), np.concatenate([goal, np.zeros(3)]), np.concatenate([v0, de0])
