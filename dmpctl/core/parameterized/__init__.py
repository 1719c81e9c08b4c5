"""Primitives parameterized by their task (Ude et al. 2010): one DMP per demonstration.

The kind ``parameterized`` of the registry (:data:`KIND`). Modules: ``options``
(the rollout option ``query``; numpy-free), ``regression`` (query -> parameters:
a Gaussian process on a linear trend, or locally weighted regression),
``model`` (:class:`ParameterizedDMP`: the primitive, its interface and its
stored mapping) and ``kind`` (:data:`KIND`).
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

_EXPORTS = {
    "model": "ParameterizedDMP Prediction MAPPING_VERSION outputs_of",
    "regression": "GaussianProcess LocallyWeighted Posterior standardize choose_bandwidth",
    "kind": "KIND",
    "options": "ROLLOUT_OPTIONS",
}

__getattr__, __dir__, __all__ = lazy_exports(globals(), _EXPORTS)
