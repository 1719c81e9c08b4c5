"""The rhythmic kind as the registry (:mod:`dmpctl.kinds`) knows it."""

from __future__ import annotations

from collections.abc import Sequence

from dmpctl.core.demo import Demo
from dmpctl.core.primitive import Kind, LearnSettings
from dmpctl.core.rhythmic.fit import learn_rhythmic
from dmpctl.core.rhythmic.model import RhythmicDMP
from dmpctl.errors import UsageError


def learn(demos: Sequence[Demo], settings: LearnSettings) -> RhythmicDMP:
    """:func:`~dmpctl.core.rhythmic.fit.learn_rhythmic` with ``settings`` (K and overlap
    not given: the rhythmic defaults)."""
    if settings.n_kernels == "auto":
        raise UsageError(
            "automatic kernel counts (n_kernels = auto) are for discrete primitives, "
            "not rhythmic ones"
        )
    given = {"K": settings.K, "overlap": settings.overlap}
    return learn_rhythmic(
        demos,
        settings.n_kernels,
        period=settings.period,
        regression=settings.regression,
        **{k: v for k, v in given.items() if v is not None},
    )


KIND = Kind(
    name="rhythmic",
    primitive=RhythmicDMP,
    learn=learn,
    settings=frozenset({"period", "K", "overlap", "regression"}),
    matches=None,
)
