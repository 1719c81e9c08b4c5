"""Coupling terms: extra accelerations added to the transformation system.

A coupling term is any callable ``term(x, v, t) -> array`` with ``x`` and ``v``
of shape (n_runs, n_dims) (position and scaled velocity ``v = tau dx/dt``) and
``t`` the time in seconds; it returns the term ``phi (n_runs, n_dims)`` in

    tau dv/dt = K (g - x) - D v + ... + phi(x, v)

(obstacle avoidance, joint limits, ...). ``tau dv/dt`` is ``tau^2`` times the
acceleration, so a term of 1 accelerates by ``1 / tau^2`` units per second squared.

Timing. Terms are built before anyone knows how long the rollout takes (a
pipeline builds them once for every kind and timing). The stepper binds them
to the rollout's time constant ``tau`` (seconds) once, before it integrates:
:func:`bind` replaces each term that has a method ``bind(tau) -> CouplingTerm``
by what that returns, and keeps a plain callable as it is. Obstacle fields use
it: a moving obstacle's velocity is per second, ``v`` is ``tau dx/dt``.

Scale. A term whose strength is relative to the movement (the potential field's
default lambda, :class:`dmpctl.core.coupling.avoidance.RelativeField`) has a method
``for_primitive(prim) -> CouplingTerm``, which the stepper calls with the primitive
it rolls out before it binds the term to tau.

One run. For a single run numpy's per-call overhead dominates the cost of a
field, so a term may also offer ``one_run(n_dims) -> OneRun | None``: the same
formula for one 3-D state in plain Python floats (a run of fewer dimensions
is embedded with zeros), or None where it has none. The stepper integrates a
single run in floats when every term offers one (:mod:`.stepper`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Protocol

import numpy as np


class CouplingTerm(Protocol):
    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray: ...


class OneRun(Protocol):
    """A term at one state ``y = (x0, x1, x2, v0, v1, v2)`` (floats), time t: phi (3 floats)."""

    def __call__(self, y: Sequence[float], t: float) -> tuple[float, float, float]: ...


def bind(terms: Iterable[CouplingTerm], tau: float, prim=None) -> tuple[CouplingTerm, ...]:
    """The terms of a rollout of ``prim`` with time constant ``tau`` seconds (see the
    module docstring): each term's ``for_primitive(prim)`` first, where it has one and
    ``prim`` is given, then its ``bind(tau)``."""
    out = []
    for term in terms:
        if prim is not None and hasattr(term, "for_primitive"):
            term = term.for_primitive(prim)
        out.append(term.bind(tau) if hasattr(term, "bind") else term)
    return tuple(out)


def total_coupling(terms, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray | float:
    """Sum of all coupling terms at one state (0.0 when there are none)."""
    out: np.ndarray | float = 0.0
    for term in terms:
        out = out + term(x, v, t)
    return out
