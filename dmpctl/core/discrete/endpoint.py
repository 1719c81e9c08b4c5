"""Rows that make a gated DMP's reproduction end at rest at its goal.

A rollout without coupling terms is linear in the weights
(:mod:`dmpctl.core.discrete.responses`): at the end of the movement, u = 1,

    x(1) = base_x + gain sum_i w_i R_i(1),     v(1) = base_v + gain sum_i w_i dR_i(1)

where ``R_i`` is the response to the regressor ``phi_i`` (the kernels' ``q psi_i / sum
psi``, the tail signals' ``q u^k``, the Pastor signal p), ``gain`` the forcing term's
coefficient in the formulation (K for ``pastor``, ``g - x0`` for ``ijspeert``) and
``base`` the response to the rest of the input (the goal and Pastor terms, the start and
the initial velocity). Fitting the forcing target alone leaves the reproduction's end
state a little off, set by how well the regressors follow the target's last samples (the
demonstration's deceleration into its goal); with a gate that switches the forcing term
off at u = 1 a velocity left at tau carries the rollout past the goal and back. For each
demonstration that ends at rest (slower than :data:`REST_FRACTION` of its peak speed at
its last sample, where finite differences leave some of the deceleration), two rows per
dimension, ``x(1) = g`` and ``v(1) = 0``, weighted by :data:`END_WEIGHT` against the
samples, are added to the least-squares problem, so that the rollout comes to rest at the
goal at tau and stays there. A movement cut while still moving gets none: a forcing term
that is 0 at tau cannot end it moving, and holding its end state costs its fit far more
than it gains (measured: 1.2e-4 against 3.8e-6 rad).

The end state is a fixed linear functional of the input on the grid (:func:`end_weights`):
the exact rollout (:mod:`dmpctl.core.lti`) steps ``z_{k+1} = Phi z_k + G (F_k, F'_k,
F_{k+1}, F'_{k+1})``, so ``z(1) = Phi^{n-1} z_0 + sum_j (a_j F_j + b_j F'_j)``. With the
derivatives F'_j as fourth-order differences of the values, ``z(1) = Phi^{n-1} z_0 + C F``
for weights ``C (2, n)`` that depend only on K, D and n: the rows are one small product
with the regressors the fit evaluates anyway, no responses to integrate. (The weights
``b_j`` are ``O(h^2)``, the differences' errors ``O(h^4)`` times the input's fifth
derivative; a tail signal u^24 has a large one, hence fourth order, not second:
tests/test_core_gate.py checks the end state against exact stepping.)
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from dmpctl.core import lti
from dmpctl.core.columns import column_any
from dmpctl.core.formulation import formulation as get_formulation

#: Weight of an end-state row against one sample row of the forcing target (squared:
#: 1e10 samples' worth): the end state is met to about 1e-9 of the extent (bench_fidelity.py).
END_WEIGHT = 1e5
#: A demonstration ends at rest when its last sample is slower than this fraction of its
#: peak speed (the segmenter cuts movements at 2%, :mod:`dmpctl.tasks.segment`).
REST_FRACTION = 0.05


def ends_at_rest(v: np.ndarray) -> bool:
    """Whether a demonstration of velocities ``v (n, d)`` ends at rest."""
    speed2 = np.einsum("ij,ij->i", v, v)  # squared speeds
    return bool(speed2[-1] <= REST_FRACTION**2 * speed2.max())


#: Fourth-order one-sided differences: ``12 h F'_0`` and ``12 h F'_1`` from ``F_0..F_4``
#: (mirrored, with the opposite sign, at the other end).
_END_STENCIL = np.array([-25.0, 48.0, -36.0, 16.0, -3.0])
_NEXT_STENCIL = np.array([-3.0, -10.0, 18.0, -6.0, 1.0])


@lru_cache(maxsize=64)
def end_weights(K: float, D: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``C (2, n)`` and ``Phi^{n-1} (2, 2)``: ``(x(1), dx/du(1)) = Phi^{n-1} z_0 + C F`` for
    an input sampled at ``u_j = j / (n - 1)`` (module docstring); read-only, ``n >= 5``."""
    h = 1.0 / (n - 1)
    G = lti.hermite_step(K, D, h)  # (2, 4): F_k, F'_k, F_{k+1}, F'_{k+1}
    # Step k is propagated by Phi^(n-2-k) to the end: node j gets G0, G1 through step j
    # (j <= n-2) and G2, G3 through step j-1 (j >= 1).
    P = lti.expm_2x2(K, D, h * np.arange(n - 2, -1, -1.0))  # Phi^(n-2-k), k = 0..n-2
    PG = P @ G  # (n - 1, 2, 4)
    a = np.zeros((n, 2))
    b = np.zeros((n, 2))
    a[:-1] += PG[:, :, 0]
    b[:-1] += PG[:, :, 1]
    a[1:] += PG[:, :, 2]
    b[1:] += PG[:, :, 3]
    # F'_j: fourth-order differences, central inside and skewed at the two nodes of each end.
    b /= 12.0 * h
    C = a
    for shift, weight in ((-2, 1.0), (-1, -8.0), (1, 8.0), (2, -1.0)):
        C[2 + shift : n - 2 + shift] += weight * b[2:-2]
    for j, stencil in ((0, _END_STENCIL), (1, _NEXT_STENCIL)):
        C[:5] += b[j, None] * stencil[:, None]
        C[-5:] -= b[-1 - j, None] * stencil[::-1, None]
    C = np.ascontiguousarray(C.T)
    end = lti.expm_2x2(K, D, np.ones(1))[0]  # Phi^(n-1) = exp(A)
    C.setflags(write=False)
    end.setflags(write=False)
    return C, end


def end_rows(
    phi: np.ndarray, p: np.ndarray, x, *, formulation: str, K: float, D: float
) -> tuple[np.ndarray, np.ndarray]:
    """``A (2, c)`` and targets ``B (2, d)``, unweighted, for the demonstration ``x`` (a
    :class:`~dmpctl.core.discrete.fit.FitSample` that ends at rest), in units of the
    forcing target: ``A w = B`` is its reproduction ending at ``(g, 0)``.

    ``phi (n, c)``: the regressors (their columns in the fit's order) and ``p (n,)`` the
    Pastor signal, on the uniform grid ``u_j = j / (n - 1)``, fine enough for the exact
    rollout's steps (a quarter of the narrowest kernel's width).
    """
    C, end = end_weights(float(K), float(D), phi.shape[0])
    A = C @ phi
    one, pastor = C.sum(axis=1), C @ p  # the responses to 1 and p at u = 1
    system = get_formulation(formulation, K)
    (a1, a_s, a_f), (b1, b_s, b_f), (c1, c_s, c_f) = system.goal, system.start, system.free
    g, x0, v0 = x.goal, x.x0, x.tau * x.v0
    gain = g * a_f + x0 * b_f + c_f
    # Where the forcing term drives nothing its targets are 0 (Formulation.forcing_target).
    driven = getattr(x, "driven", None)
    driven = column_any(x.f_target) if driven is None else driven
    ok = driven & (gain != 0.0)
    safe = np.where(ok, gain, 1.0)
    B = np.empty((2, g.shape[0]))
    for r, goal in enumerate((g, np.zeros_like(g))):
        base = (g * a1 + x0 * b1 + c1) * one[r] + (g * a_s + x0 * b_s + c_s) * pastor[r]
        base = base + x0 * end[r, 0] + v0 * end[r, 1]
        B[r] = np.where(ok, (goal - base) / safe, 0.0)
    return A, B
