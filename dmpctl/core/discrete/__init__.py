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

#: module (absolute, or a submodule of this package) -> the names it exports here
_EXPORTS = {
    "model": "DMP MAPPING_VERSION",
    "fit": "learn",
    "kernel_search": "learn_auto",
    "kind": "KIND",
    "options": "ROLLOUT_OPTIONS",
}


__getattr__, __dir__, __all__ = lazy_exports(globals(), _EXPORTS)
