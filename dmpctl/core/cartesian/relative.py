"""Goal-relative orientation: the demonstrated turn rotated and scaled onto a new one.

The orientation system of a Cartesian DMP (:mod:`dmpctl.core.cartesian`) runs on the
rotation vector ``e = 2 log(q g*)`` from ``e0 = 2 log(q0 g*)`` to 0, and with the Pastor
formulation it is linear in ``(e0, f)``:

    tau dv/dt = -K e - D v + K e0 p(u) + K f(u),        tau de/dt = v

So for any 3 x 3 matrix S, the start ``S e0``, the forcing term ``S f`` and the initial
rate ``S de0`` give exactly ``S e(t)``. With ``S = (|e0'| / |e0|) R``, R the smallest
rotation taking the direction of the learned ``e0`` to that of a new ``e0'``, the new
rollout is the demonstrated turn rotated onto the new start-goal axis and scaled to the
new angle (``orientation = "relative"``): a goal 17 degrees from the start gets a
17-degree turn of the demonstrated shape, where the forcing term as learned
(``"absolute"``) replays the demonstrated turn's rotation-vector excursion (for a
200-degree demonstration, a swing of 140 degrees and back). The forcing term's weights
are mapped (``w_e -> w_e S^T``); the rollout stays exact.

Relative needs a learned turn to rotate: below :data:`MIN_TURN` (and for the ijspeert
formulation, whose forcing term is scaled per component by ``-e0``) the rollout is the
absolute one. The default, :data:`DEFAULT_ORIENTATION`, was chosen by
bench/bench_fidelity.py on turns of 10 to 180 degrees about the demonstrated axis and two
perpendicular ones (bench/results.md, "Fidelity").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dmpctl.errors import UsageError

ORIENTATIONS = ("relative", "absolute")
DEFAULT_ORIENTATION = "relative"
#: The smallest learned turn (rad) that a relative rollout rotates and scales.
MIN_TURN = 1e-3


def check_orientation(orientation: str | None, dmp) -> str:
    """The mode to use for the internal DMP ``dmp``: ``orientation``, or None for the
    default (:data:`DEFAULT_ORIENTATION`; ``absolute`` for the ijspeert formulation and
    for primitives of mapping version 1, which roll out as they always did)."""
    formulation = dmp.formulation
    if orientation is None:
        if formulation != "pastor" or dmp.gate == "phase":
            return "absolute"
        return DEFAULT_ORIENTATION
    if orientation not in ORIENTATIONS:
        raise UsageError(f"unknown orientation {orientation!r} (known: {', '.join(ORIENTATIONS)})")
    if orientation == "relative" and formulation != "pastor":
        raise UsageError(
            f"orientation relative needs the pastor formulation (this primitive's is {formulation})"
        )
    return orientation


def turn_map(e_from: np.ndarray, e_to: np.ndarray) -> np.ndarray:
    """``S (..., 3, 3)`` with ``S e_from = e_to``: a scaled smallest rotation.

    ``e_from, e_to (..., 3)``; ``|e_from| > 0``. ``R = I + [v]x + [v]x^2 / (1 + c)`` with
    ``v = a x b``, ``c = a . b`` for the unit vectors a, b; opposite directions turn by pi
    about an axis perpendicular to a.
    """
    n_from = np.linalg.norm(e_from, axis=-1, keepdims=True)
    n_to = np.linalg.norm(e_to, axis=-1, keepdims=True)
    a = e_from / n_from
    b = np.where(n_to > 0, e_to / np.where(n_to > 0, n_to, 1.0), a)
    v = np.cross(a, b)
    c = (a * b).sum(axis=-1)[..., None, None]
    vx = np.zeros(v.shape + (3,))
    vx[..., 0, 1], vx[..., 0, 2], vx[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    vx -= np.swapaxes(vx, -1, -2)
    eye = np.broadcast_to(np.eye(3), vx.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        R = eye + vx + vx @ vx / (1.0 + c)
    # Opposite directions: pi about the axis of a's smallest component crossed with a.
    pick = np.eye(3)[np.argmin(np.abs(a), axis=-1)]
    n = np.cross(a, pick)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    flip = 2.0 * n[..., :, None] * n[..., None, :] - eye
    R = np.where(c < -1.0 + 1e-12, flip, R)
    return (n_to / n_from)[..., None] * R


def relative_dmp(dmp, S: np.ndarray):
    """The internal 6-D DMP ``dmp`` with its rotation-vector forcing term mapped by ``S``."""
    w = np.array(dmp.weights)
    w[:, 3:] = w[:, 3:] @ S.T
    wp = dmp.pastor_weights
    if wp is not None:
        wp = np.concatenate([wp[:3], S @ wp[3:]])
    wt = dmp.tail_weights
    if wt is not None:
        wt = np.array(wt)
        wt[:, 3:] = wt[:, 3:] @ S.T
    return replace(dmp, weights=w, pastor_weights=wp, tail_weights=wt)
