"""The two discrete transformation systems, as tables over one input basis.

In normalized time ``u = t / tau`` with the scaled velocity ``v = tau dx/dt``,
both formulations read ``dv/du = -K x - D v + F(u)`` and ``dx/du = v``, with
an input that is linear in the goal g, the start x0 and the forcing term f:

* ``ijspeert`` (Schaal 2006, review eq. 1):
  ``tau dv/dt = K (g - x) - D v + (g - x0) f(s)``
  so ``F = g (K + f) - x0 f``.
* ``pastor`` (Pastor et al. 2009, review eq. 5):
  ``tau dv/dt = K (g - x) - D v - K (g - x0) s + K f(s)``
  so ``F = g (K - K s) + x0 K s + K f``.

Each formulation is written as coefficients of the basis ``(1, s, f)`` for the
goal, the start and the free part. The exact integrator superposes responses
to these three signals; the step integrator and the fitting evaluate the same
table, so the two can never disagree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.columns import column_max_abs
from dmpctl.errors import UsageError


@dataclass(frozen=True)
class Formulation:
    """Coefficients of ``(1, s, f)`` in ``F = g.(goal) + x0.(start) + (free)``, for a given K."""

    name: str
    goal: tuple[float, float, float]
    start: tuple[float, float, float]
    free: tuple[float, float, float]

    def input(self, s, f, x0, g) -> np.ndarray:
        """``F(u)``; s broadcasts against f (..., n_dims), x0 and g (..., n_dims)."""
        a1, a_s, a_f = self.goal
        b1, b_s, b_f = self.start
        c1, c_s, c_f = self.free
        return (
            g * (a1 + a_s * s + a_f * f) + x0 * (b1 + b_s * s + b_f * f) + (c1 + c_s * s + c_f * f)
        )

    def forcing_target(self, x, v, dv, s, x0, g, K: float, D: float) -> np.ndarray:
        """``f_target`` so that the system reproduces x, v, dv/du exactly (review, eq. 4).

        Parameters
        ----------
        x, v, dv : array, shape (n_steps, n_dims)
            Position, scaled velocity ``tau dx/dt`` and ``dv/du = tau^2 d2x/dt2``.
        s : array, shape (n_steps,)
        x0, g : array, shape (n_dims,)

        Returns
        -------
        f_target : array, shape (n_steps, n_dims)
            0 in dimensions where the forcing term has no effect (ijspeert with g == x0).
        """
        # needed - F(f = 0): the part of the input the forcing term must supply.
        a1, a_s, a_f = self.goal
        b1, b_s, b_f = self.start
        c1, c_s, _ = self.free
        out = K * x
        out += dv
        out += D * v
        out -= g * a1 + x0 * b1 + c1
        out -= np.multiply.outer(s, g * a_s + x0 * b_s + c_s)
        gain = g * a_f + x0 * b_f + self.free[2]
        if gain.shape != out.shape[1:]:
            gain = np.broadcast_to(gain, out.shape[1:])
        # A gain that cancels to rounding level (ijspeert with g == x0) drives nothing.
        size = column_max_abs(x)
        scale = abs(a_f) * (np.abs(g) + size) + abs(b_f) * (np.abs(x0) + size) + abs(self.free[2])
        ok = np.abs(gain) > 1e-9 * scale
        if ok.all():
            out /= gain
        else:
            out[:, ok] /= gain[ok]
            out[:, ~ok] = 0.0
        return out


def pastor(K: float) -> Formulation:
    return Formulation("pastor", goal=(K, -K, 0.0), start=(0.0, K, 0.0), free=(0.0, 0.0, K))


def ijspeert(K: float) -> Formulation:
    return Formulation("ijspeert", goal=(K, 0.0, 1.0), start=(0.0, 0.0, -1.0), free=(0.0, 0.0, 0.0))


FORMULATIONS = {"pastor": pastor, "ijspeert": ijspeert}


def formulation(name: str, K: float) -> Formulation:
    """The formulation called ``name`` with stiffness K."""
    try:
        return FORMULATIONS[name](K)
    except KeyError:
        known = ", ".join(sorted(FORMULATIONS))
        raise UsageError(f"unknown formulation {name!r} (known: {known})") from None
