"""Rows that make a gated DMP's reproduction end at rest at its goal.

A rollout without coupling terms is linear in the weights
(:mod:`dmpctl.core.discrete.responses`): at the end of the movement, u = 1,

    x(1) = base_x + sum_i w_i gain R_i(1),     v(1) = base_v + sum_i w_i gain dR_i(1)

where ``R_i`` is the response to the regressor ``phi_i = q psi_i / sum psi``, ``gain``
the forcing term's coefficient in the formulation (K for ``pastor``, ``g - x0`` for
``ijspeert``) and ``base`` the response to the rest of the input (the goal and Pastor
terms, the start and the initial velocity). Fitting the forcing target alone leaves the
reproduction's end state a little off, set by how well the kernels follow the target's
last samples (the demonstration's deceleration into its goal); with a gate that switches
the forcing term off at u = 1 a velocity left at tau carries the rollout past the goal and
back (the Pastor signal's own weight w_p has its response ``R_p`` in the last column of
the rows). For each demonstration that ends at rest (slower than :data:`REST_FRACTION` of
its peak speed at its last sample, where finite differences leave some of the
deceleration), two rows per dimension, ``x(1) = g`` and ``v(1) = 0``, weighted by
:data:`END_WEIGHT` against the samples, are added to the least-squares problem, so that
the rollout comes to rest at the goal at tau and stays there. A movement cut while still
moving gets none: a forcing term that is 0 at tau cannot end it moving, and holding its
end state costs its fit far more than it gains (measured: 1.2e-4 against 3.8e-6 rad).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dmpctl.core.basis import Kernels, kernel_width_in_time
from dmpctl.core.discrete import responses as kr
from dmpctl.core.formulation import formulation as get_formulation

#: Weight of an end-state row against one sample row of the forcing target (squared:
#: 1e10 samples' worth): the end state is met to about 1e-9 of the extent (bench_fidelity.py).
END_WEIGHT = 1e5
#: A demonstration ends at rest when its last sample is slower than this fraction of its
#: peak speed (the segmenter cuts movements at 2%, :mod:`dmpctl.tasks.segment`).
REST_FRACTION = 0.05


def ends_at_rest(v: np.ndarray) -> bool:
    """Whether a demonstration of velocities ``v (n, d)`` ends at rest."""
    speed = np.linalg.norm(v, axis=1)
    return bool(speed[-1] <= REST_FRACTION * speed.max())


def end_rows(
    kernels: Kernels,
    samples: Sequence,
    *,
    formulation: str,
    K: float,
    D: float,
    alpha: float,
    gate: str,
) -> tuple[np.ndarray, np.ndarray] | None:
    """``A (2 m, N + 1)`` and targets ``B (2 m, d)`` for the m of ``samples``
    (:class:`~dmpctl.core.discrete.fit.FitSample`) that end at rest, in units of the
    forcing target, unweighted: ``A w = B`` is their reproduction ending at ``(g, 0)``;
    None if none does."""
    samples = [x for x in samples if x.at_rest]
    if not samples:
        return None
    width = kernel_width_in_time(kernels, alpha)
    n = int(min(max(2001, np.ceil(4.0 / width) + 1), 200_001))
    h = 1.0 / (n - 1)
    # Only u = 1 is needed: decimated to its two ends, the responses are small enough to
    # be cached, so fits with the same kernels (learn --each, kernel searches) reuse them.
    R = kr.get(kernels, K, D, alpha, h, n, n - 1, gate)
    end_x, end_v = R.stacked[0, -1], R.stacked[1, -1]  # (N + 4,) at u = 1
    N = kernels.n_kernels
    system = get_formulation(formulation, K)
    (a1, a_s, a_f), (b1, b_s, b_f), (c1, c_s, c_f) = system.goal, system.start, system.free
    rows, targets = [], []
    for x in samples:
        g, x0, v0 = x.goal, x.x0, x.tau * x.v0
        gain = g * a_f + x0 * b_f + c_f
        # Where the forcing term drives nothing its targets are 0 (Formulation.forcing_target).
        ok = np.any(x.f_target != 0.0, axis=0) & (gain != 0.0)
        safe = np.where(ok, gain, 1.0)
        for end, goal in ((end_x, g), (end_v, np.zeros_like(g))):
            base = (g * a1 + x0 * b1 + c1) * end[N] + (g * a_s + x0 * b_s + c_s) * end[N + 1]
            base = base + x0 * end[N + 2] + v0 * end[N + 3]
            rows.append(end[: N + 2][np.r_[:N, N + 1]])  # the kernels', then p's
            targets.append(np.where(ok, (goal - base) / safe, 0.0))
    return np.array(rows), np.array(targets)
