"""Discrete DMPs (Ijspeert/Schaal 2006 and Pastor 2009 forms): model, fit, exact rollout.

The kind ``discrete`` of the registry (:data:`KIND`). Modules, one concept each:
``options`` (the rollout options, none; numpy-free), ``responses`` (the kernels'
shared responses), ``rollout`` (the exact rollout, single and batched), ``quality``
(reproduction error), ``model`` (:class:`DMP`: the primitive, its interface and its
stored mapping), ``fit`` (learning), ``placement_problem`` and ``placement_opt``
(optimized kernel placement), ``kernel_search`` (the number of kernels for a
tolerance) and ``kind`` (:data:`KIND`). The public names below are imported on
first use, so that importing the package (or the model, to read a stored
primitive) stays cheap.

(The rollout functions are not among these names: ``rollout`` is a submodule;
``dmpctl.rollout`` and ``dmpctl.rollout_batch`` are they.)
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

_LAZY = {
    "DMP": "dmpctl.core.discrete.model",
    "MAPPING_VERSION": "dmpctl.core.discrete.model",
    "learn": "dmpctl.core.discrete.fit",
    "learn_auto": "dmpctl.core.discrete.kernel_search",
    "KIND": "dmpctl.core.discrete.kind",
    "ROLLOUT_OPTIONS": "dmpctl.core.discrete.options",
}

__all__ = list(_LAZY)

__getattr__, __dir__ = lazy_exports(globals(), _LAZY)
