"""Coupling terms: extra accelerations added to the transformation system.

A coupling term is any callable ``term(x, v, t) -> array`` with ``x`` and ``v``
of shape (n_runs, n_dims) (position and scaled velocity ``v = tau dx/dt``) and
``t`` the time in seconds; it returns the term ``phi (n_runs, n_dims)`` in

    tau dv/dt = K (g - x) - D v + ... + phi(x, v)

(obstacle avoidance, joint limits, ...). ``tau dv/dt`` is ``tau^2`` times the
acceleration, so a term of 1 accelerates by ``1 / tau^2`` units per second squared.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class CouplingTerm(Protocol):
    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray: ...


def total_coupling(terms, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray | float:
    """Sum of all coupling terms at one state (0.0 when there are none)."""
    out: np.ndarray | float = 0.0
    for term in terms:
        out = out + term(x, v, t)
    return out
