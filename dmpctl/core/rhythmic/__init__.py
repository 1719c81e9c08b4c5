"""Rhythmic (periodic) DMPs after Ijspeert et al. (2013), sec. 2.1.2.

Canonical system and phase: a phase oscillator

    tau dphi/dt = 1,      phi(t) = phi_0 + t / tau,      tau = T / (2 pi),

so the phase advances by 2 pi per period T (seconds). ``phi_0 = 0`` is the phase of the
(first) demonstration's first sample.

Forcing term: von Mises kernels ``psi_i(phi) = exp(h_i (cos(phi - c_i) - 1))`` with centers
``c_i = 2 pi i / N`` equally spaced on [0, 2 pi) and

    f(phi) = sum_i w_i psi_i(phi) / sum_i psi_i(phi).

Transformation system (Ijspeert 2013, eq. 10 with alpha_z beta_z = K, alpha_z = D), per
dimension, with the anchor g (the centre of the oscillation) and the amplitude r:

    tau dv/dt = K (g - x) - D v + r f(phi),      tau dx/dt = v.

In the phase ``u = t / tau`` this is the linear system ``x'' = -K (x - g) - D x' + r f``
driven by a known 2 pi-periodic input, so it has exactly one periodic solution, the limit
cycle ``x*(phi) = g + r L(phi)``, and every other solution converges to it (the homogeneous
part decays like ``exp(-D u / 2)``: for the default D = 25 by a factor 1e-34 per cycle). It
follows exactly that

* a new amplitude scales the oscillation about the anchor: ``x* - g`` is proportional to r;
* a new period stretches it in time: ``x*(t)`` depends on t only through ``t / tau``;
* a new anchor shifts it.

Learning (:func:`learn_rhythmic`): the period T comes from :func:`estimate_period` unless
given; the anchor g is the mean over whole cycles, the learned amplitude
``r0 = sqrt(2) rms(y - g)`` per dimension (the amplitude of a sinusoid; 1 for a dimension
that does not move). The limit cycle is linear in the weights, ``L = sum_i w_i R_i`` with
``R_i`` the periodic response to the i-th normalized basis function, so the weights are the
least-squares fit of ``R w`` to ``(y - g) / r0`` at the phases ``2 pi (t - t_0) / T`` of
every sample of every cycle of every demonstration: a fit in position space, with no
numerical derivatives (the classical fit of ``f_target = (tau^2 y'' + D tau y' + K (y - g))
/ r0`` by locally weighted regression is available as ``regression="lwr"``). Rollouts take
the amplitude as a factor of r0, so 1 is the demonstrated size.

Rollout (:func:`rollout_rhythmic`), exact up to interpolation at ~1e-13: the limit cycle L
and its derivatives are computed once per primitive in the Fourier domain,
``L_k = F_k / (K - k^2 + i D k)`` from f on 2048 or more phases per period (f is smooth, so
its spectrum vanishes far below that), and read at the rollout's phases by quintic Hermite
interpolation; a start off the limit cycle adds the exact homogeneous response
``exp(A u) (z_0 - z*(phi_0))`` (:func:`dmpctl.core.lti.expm_2x2`). Without a start state the
rollout starts on the limit cycle. The cost is a few operations per output sample, whatever
the kernels.

Conventions: times in seconds, phases in radians, amplitudes as factors of the learned r0.
The primitive's arrays must not be modified in place (the limit-cycle table is cached on it).

Modules, one concept each: ``defaults`` and ``options`` (constants and rollout options,
numpy-free), ``kernels`` (the von Mises basis), ``fourier`` (Fourier series and phase
alignment), ``period`` (period estimation), ``measure`` (a demonstration's period, anchor
and amplitude), ``periodic`` (periodic responses and their interpolation), ``system`` (the
parameters and the limit cycle), ``rollout`` (the exact rollout), ``requests`` (the
primitive interface's requests), ``quality`` (reproduction error), ``model``
(:class:`RhythmicDMP`: the primitive and its stored mapping), ``fit`` (learning) and
``kind`` (``KIND``, the registry's entry). The public names below are imported on first
use, so that importing the package stays cheap.
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

#: module (absolute, or a submodule of this package) -> the names it exports here
_EXPORTS = {
    "defaults": (
        "TWO_PI DEFAULT_KERNELS DEFAULT_RHYTHMIC_OVERLAP MIN_CORRELATION MIN_CYCLES REGRESSIONS"
    ),
    "dmpctl.core.defaults": "DEFAULT_K DEFAULT_RIDGE",
    "kernels": "VonMisesKernels place_von_mises",
    "period": "estimate_period nsdf",
    "system": "RhythmicSystem",
    "rollout": "rollout_rhythmic rollout_rhythmic_batch",
    "quality": "demo_phase rhythmic_reproduction_error",
    "model": "RhythmicDMP MAPPING_VERSION",
    "fit": "learn_rhythmic EDGE",
    "kind": "KIND",
    "options": "ROLLOUT_OPTIONS",
}


__getattr__, __dir__, __all__ = lazy_exports(globals(), _EXPORTS)
