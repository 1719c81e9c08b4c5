"""The size of a primitive's movement, which the potential field's lambda is relative to.

``lambda`` of the dynamic potential field (:mod:`.park`) has units of length squared: the
same path shape at a scale ``s`` needs ``lambda s^2``. The command line, task files and
the default of :func:`dmpctl.core.coupling.avoidance.avoidance` give it relative to the
movement's size L, as ``lambda L^2``, so that one default suits centimetre strokes and
metre reaches alike.
"""

from __future__ import annotations

import numpy as np

from dmpctl.core.defaults import DEFAULT_LAM
from dmpctl.core.primitive import RolloutRequest


def movement_size(prim) -> float:
    """Bounding-box diagonal of a primitive's learned movement (its default rollout), or 1.

    ``prim`` is any :class:`dmpctl.core.primitive.Primitive`; the size is that of its
    path (the point coordinates). lambda of the potential field has units of length^2;
    the command line and task files give it relative to this size, so that one default
    suits centimetre strokes and metre reaches alike (see :func:`relative_lambda`).
    """
    x = prim.rollout(RolloutRequest()).path.x
    return float(np.linalg.norm(np.ptp(x, axis=0))) or 1.0


def relative_lambda(prim, lam: float | None = None) -> float:
    """``lam * L^2`` with L = :func:`movement_size` (``lam`` defaults to DEFAULT_LAM)."""
    return (DEFAULT_LAM if lam is None else lam) * movement_size(prim) ** 2
