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

Compiled. A term may also offer ``compiled(n_dims)``: its parameters as arrays for
the compiled rollout (:mod:`.compiled`), a :class:`PointTerm` for a field on the point
the primitive moves (:mod:`.park`, :mod:`.steering`; evaluated by :mod:`.kernels`).
The stepper integrates a whole rollout compiled when every term offers one; the terms'
``__call__`` runs the same kernels, so the online stepper computes the same field.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dmpctl.core.coupling.obstacles import PARK, STEERING  # noqa: F401 (public here)
from dmpctl.errors import UsageError


class CouplingTerm(Protocol):
    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray: ...


@dataclass(frozen=True)
class PointTerm:
    """One point-field term for the compiled path: kind (:data:`PARK` or
    :data:`STEERING`), params (4,) (:func:`.kernels.point_fields`), centers and velocities
    (k, n_dims), radii (k,)."""

    kind: int
    params: tuple[float, float, float, float]
    centers: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray


def point_table(terms: Sequence[PointTerm], n_dims: int) -> tuple:
    """The table :func:`.kernels.point_fields` takes, for ``terms`` (possibly none)."""
    sizes = [t.centers.shape[0] for t in terms]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)

    def stacked(parts: list, shape: tuple) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate(parts) if parts else np.zeros(shape))

    return (
        starts,
        np.array([t.kind for t in terms], dtype=np.int64),
        np.array([t.params for t in terms], dtype=float).reshape(len(terms), 4),
        stacked([t.centers for t in terms], (0, n_dims)),
        stacked([t.velocities for t in terms], (0, n_dims)),
        stacked([t.radii for t in terms], (0,)),
    )


def point_field(term: PointTerm, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
    """phi (R, n_dims) of ``term`` at positions and scaled velocities ``x, v (R, n_dims)``,
    time ``t`` seconds: the compiled kernel (:func:`.kernels.point_fields`), run by run."""
    from dmpctl.core.coupling.kernels import point_fields_batch

    x, v = states(x, v, term.centers.shape[1])
    return point_fields_batch(x, v, float(t), kernel_arrays(point_table([term], x.shape[1])))


def kernel_arrays(tree):
    """``tree`` (arrays in nested tuples) with every array C-contiguous and writable: one
    type per dtype and rank for the compiled kernels (a read-only array would be another
    type, and another compilation)."""
    if isinstance(tree, tuple):
        return tuple(kernel_arrays(a) for a in tree)
    if isinstance(tree, np.ndarray) and tree.flags.c_contiguous and tree.flags.writeable:
        return tree  # what np.require returns, without its cost (a rollout passes ~50 arrays)
    return np.require(tree, requirements=["C", "W"])


def states(x, v, n_dims: int) -> tuple[np.ndarray, np.ndarray]:
    """``x, v`` as C-contiguous float arrays (R, n_dims); UsageError for other shapes."""
    x = np.ascontiguousarray(x, dtype=float)
    v = np.ascontiguousarray(v, dtype=float)
    if x.ndim != 2 or v.shape != x.shape:
        raise UsageError(
            f"x and v must both have shape (n_runs, n_dims), got {x.shape} and {v.shape}"
        )
    if x.shape[1] != n_dims:
        raise UsageError(f"obstacles have {n_dims} dimensions, the motion has {x.shape[1]}")
    return x, v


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
