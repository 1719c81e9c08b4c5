"""The discrete kind as the registry (:mod:`dmpctl.kinds`) knows it.

The fitting code is imported when a primitive is learned, not when the kind is
looked up to read a stored one.
"""

from __future__ import annotations

from collections.abc import Sequence

from dmpctl.core.canonical import DEFAULT_ALPHA
from dmpctl.core.defaults import DEFAULT_K, DEFAULT_OVERLAP
from dmpctl.core.demo import Demo
from dmpctl.core.discrete.model import DMP
from dmpctl.core.discrete.summary import batch_peaks
from dmpctl.core.primitive import Kind, LearnSettings
from dmpctl.errors import UsageError


def learn_kind(demos: Sequence[Demo], settings: LearnSettings) -> DMP:
    """The DMP learned from ``demos`` with ``settings`` (None: this kind's defaults).

    ``n_kernels = "auto"`` learns with the fewest kernels whose reproduction RMSE is
    within ``settings.tolerance`` (:func:`~dmpctl.core.discrete.kernel_search.learn_auto`),
    else with that many (:func:`~dmpctl.core.discrete.fit.learn`).
    """
    from dmpctl.core.discrete.fit import learn

    options = {
        "formulation": settings.formulation,
        "placement": settings.placement,
        "regression": settings.regression,
        "K": DEFAULT_K if settings.K is None else settings.K,
        "alpha": DEFAULT_ALPHA if settings.alpha is None else settings.alpha,
        "overlap": DEFAULT_OVERLAP if settings.overlap is None else settings.overlap,
    }
    if settings.n_kernels != "auto":
        return learn(demos, settings.n_kernels, **options)
    if settings.tolerance is None:
        raise UsageError("n_kernels = auto needs a tolerance")
    from dmpctl.core.discrete.kernel_search import learn_auto

    return learn_auto(demos, settings.tolerance, relative=settings.tolerance_relative, **options)


KIND = Kind(
    name="discrete",
    primitive=DMP,
    learn=learn_kind,
    settings=frozenset(
        {"tolerance", "formulation", "placement", "regression", "K", "alpha", "overlap"}
    ),
    matches=None,
    peaks=batch_peaks,
)
