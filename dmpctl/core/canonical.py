"""The canonical system ``tau ds/dt = -alpha s``, in closed form.

The phase starts at s(0) = 1 and decays to s(tau) = exp(-alpha). It is evaluated
as ``s(t) = exp(-alpha t / tau)``, never integrated step by step, so the phase
carries no integration error.
"""

from __future__ import annotations

import numpy as np

#: Default phase constant. With the Pastor formulation a goal shift dg leaves
#: ``K dg s`` pulling the system back and the critically damped transformation
#: system lags its input; at t = tau the remaining error after a unit goal shift
#: is 2.5e-2 for s(tau) = 0.01 (alpha = 4.6), 8.6e-4 for alpha = 10 and 2.0e-4
#: for alpha = 15 (K = 156.25, D = 25, measured with a 1e-12 ODE solver). 15
#: keeps the final error well inside 1e-3 of the movement's extent for goal
#: shifts of up to several extents.
DEFAULT_ALPHA = 15.0


def phase(t: np.ndarray, tau: float, alpha: float = DEFAULT_ALPHA) -> np.ndarray:
    """Phase ``s(t) = exp(-alpha t / tau)``.

    Parameters
    ----------
    t : array, shape (n_steps,)
        Time since the movement started, in seconds.
    tau : float
        Time constant (the movement's duration), seconds.
    alpha : float
        Phase decay constant.

    Returns
    -------
    s : array, shape (n_steps,)
    """
    return np.exp(-alpha * np.asarray(t, dtype=float) / tau)


def phase_at_fraction(u: np.ndarray, alpha: float = DEFAULT_ALPHA) -> np.ndarray:
    """Phase at normalized time ``u = t / tau``: ``exp(-alpha u)``."""
    return np.exp(-alpha * np.asarray(u, dtype=float))
