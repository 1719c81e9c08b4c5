"""Pose demonstrations: their columns, continuous quaternions and internal coordinates."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core import quaternion as Q
from dmpctl.core.cartesian.coordinates import INTERNAL_NAMES, MAX_TURN, POSE_NAMES
from dmpctl.core.demo import Demo
from dmpctl.errors import DataError


def is_pose(demos: Sequence[Demo]) -> bool:
    """Whether every demonstration has exactly the dimensions ``x y z qw qx qy qz``."""
    return all(sorted(d.names) == sorted(POSE_NAMES) for d in demos)


def pose_columns(demo: Demo) -> list[int]:
    """Indices of ``x y z qw qx qy qz`` in ``demo.names``; DataError if any is missing."""
    missing = [n for n in POSE_NAMES if n not in demo.names]
    if missing:
        where = f"{demo.source}: " if demo.source else ""
        raise DataError(
            f"{where}a Cartesian demonstration needs the dimensions {' '.join(POSE_NAMES)} "
            f"(missing {' '.join(missing)}; got {' '.join(demo.names)})"
        )
    return [demo.names.index(n) for n in POSE_NAMES]


@dataclass(frozen=True)
class PoseDemo:
    """A demonstration as positions ``(n, 3)`` and unit quaternions ``q (n, 4)``, continuous
    in sign, at times ``t (n,)``; ``units`` of x y z qw qx qy qz."""

    t: np.ndarray
    position: np.ndarray
    q: np.ndarray
    source: str
    units: tuple[str, ...]


def pose_demo(demo: Demo, reference: np.ndarray | None) -> PoseDemo:
    """``demo``'s pose, quaternions normalized and made continuous (the first in the
    hemisphere of ``reference`` (4,) when given)."""
    idx = pose_columns(demo)
    y = demo.y[:, idx]
    q = Q.qnormalize(y[:, 3:], "orientation", demo.source)
    q = Q.make_continuous(q, reference)
    units = tuple(demo.units[i] for i in idx)
    return PoseDemo(demo.t, y[:, :3], q, demo.source, units)


def rotation_demo(p: PoseDemo) -> tuple[Demo, np.ndarray]:
    """The 6-D demo (position, e = 2 log(q g*)) and its initial angular velocity (3,).

    ``g`` is the demo's last orientation; DataError if the orientation turns more than
    :data:`~dmpctl.core.cartesian.coordinates.MAX_TURN` away from it.
    """
    g = p.q[-1]
    e = Q.to_rotation_vector(Q.qmul(p.q, Q.qconj(g)))
    turn = np.sqrt((e * e).sum(axis=1))
    if turn.max() > MAX_TURN:
        k = int(np.argmax(turn))
        where = f"{p.source}: " if p.source else ""
        raise DataError(
            f"{where}the orientation turns {np.degrees(turn[k]):.1f} degrees away from the goal "
            f"orientation (sample {k}); at most {np.degrees(MAX_TURN):.0f} degrees are supported"
        )
    t = p.t - p.t[0]
    de0 = np.gradient(e, t, axis=0, edge_order=2)[0]
    omega0 = Q.angular_velocity(e[0], de0)
    units = p.units[:3] + ("rad",) * 3
    demo = Demo(p.t, np.hstack([p.position, e]), INTERNAL_NAMES, units, source=p.source)
    return demo, omega0
