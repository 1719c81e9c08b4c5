"""The hand-over between two steps of a task: at once, or cross-faded over a window.

States are stacked as ``(3, n, n_dims)``: position, velocity (per s), acceleration
(per s^2) at n samples of step ``h``.

Without blending the new step takes over at its first sample. With a window of
``nb`` samples (``B = nb h`` seconds) the two rollouts are cross-faded with the
quintic smoothstep ``w(r) = 10 r^3 - 15 r^4 + 6 r^5`` (w, w' and w'' are 0 at
r = 0 and w = 1, w' = w'' = 0 at r = 1)::

    x = (1 - w) x_old + w x_new
    v = (1 - w) v_old + w v_new + w' (x_new - x_old)
    a = (1 - w) a_old + w a_new + 2 w' (v_new - v_old) + w'' (x_new - x_old)

so that the written v and a are the exact derivatives of the written x.

Orientation. The cross-fade ``p`` of two unit quaternions is not unit; it is
renormalized, ``q = p / n`` with ``n = |p|``, and its derivatives follow from
``q n = p``::

    n'  = q . p'                       q'  = (p' - q n') / n
    n'' = (|p'|^2 + p . p'' - n'^2) / n    q'' = (p'' - 2 q' n' - q n'') / n

(at the window's edges p is unit and q = p, q' = p', q'' = p'' up to rounding).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Jumps:
    """The largest absolute differences over the dimensions between one-sided states."""

    position: float
    velocity: float
    acceleration: float


def smoothstep(r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic smoothstep ``w(r)`` and its first two derivatives in r, for r in [0, 1]."""
    r = np.clip(r, 0.0, 1.0)
    w = r * r * r * (10.0 + r * (-15.0 + 6.0 * r))
    dw = 30.0 * r * r * (1.0 - r) ** 2
    ddw = 60.0 * r * (1.0 - r) * (1.0 - 2.0 * r)
    return w, dw, ddw


def jumps(*pairs: tuple[np.ndarray, np.ndarray]) -> Jumps:
    """The largest jumps between the states of each pair ``(a, b)``, each (3, n_dims)."""
    return Jumps(*(max(float(np.abs(a[k] - b[k]).max()) for a, b in pairs) for k in range(3)))


def crossfade(old: np.ndarray, new: np.ndarray, h: float, quat: slice | None) -> np.ndarray:
    """The cross-fade (3, nb + 1, n_dims) of ``old`` into ``new``, both (3, nb + 1, n_dims).

    ``quat`` selects the four columns (w, x, y, z) of a unit quaternion, renormalized
    after the cross-fade (module docstring); None if there is none.
    """
    nb = old.shape[1] - 1
    B = nb * h
    w, dw, ddw = smoothstep(np.arange(nb + 1) / nb)
    w, dw, ddw = w[:, None], (dw / B)[:, None], (ddw / (B * B))[:, None]
    (Xp, Vp, Ap), (Xn, Vn, An) = old, new
    dx, dv = Xn - Xp, Vn - Vp
    out = np.empty_like(new)
    out[0] = (1.0 - w) * Xp + w * Xn
    out[1] = (1.0 - w) * Vp + w * Vn + dw * dx
    out[2] = (1.0 - w) * Ap + w * An + 2.0 * dw * dv + ddw * dx
    if quat is not None:
        out[:, :, quat] = renormalized(out[:, :, quat])
    return out


def renormalized(p: np.ndarray) -> np.ndarray:
    """Unit quaternions and their first two time derivatives from ``p`` (3, n, 4), which
    holds non-unit quaternions and their derivatives (module docstring)."""
    x, v, a = p
    n = np.linalg.norm(x, axis=1)[:, None]
    q = x / n
    dn = (q * v).sum(axis=1)[:, None]
    dq = (v - q * dn) / n
    ddn = ((v * v).sum(axis=1)[:, None] + (x * a).sum(axis=1)[:, None] - dn * dn) / n
    ddq = (a - 2.0 * dq * dn - q * ddn) / n
    return np.stack([q, dq, ddq])
