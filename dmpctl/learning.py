"""The learn pipeline as a library: files in, library records out.

``dmpctl learn`` is a thin wrapper around these functions, and the parallel
runner (:mod:`dmpctl.parallel`) sends :func:`learn_file` to workers: each
returns records, only the caller writes the library.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from dmpctl.core.basis import DEFAULT_OVERLAP
from dmpctl.core.canonical import DEFAULT_ALPHA
from dmpctl.core.demo import Demo
from dmpctl.core.fit import DEFAULT_K
from dmpctl.errors import UsageError


@dataclass(frozen=True)
class LearnOptions:
    """Everything that decides what ``learn`` stores, besides the demonstrations.

    ``read`` holds the keyword arguments of :func:`dmpctl.io.read_demos`;
    ``take`` the 1-based indices of the demonstrations to keep from each file
    (None: all); ``dt``, ``smooth``, ``trim`` the preprocessing.
    """

    n_kernels: int = 50
    formulation: str = "pastor"
    placement: str = "time"
    regression: str = "ridge"
    K: float = DEFAULT_K
    alpha: float = DEFAULT_ALPHA
    overlap: float = DEFAULT_OVERLAP
    dt: float | None = None
    smooth: int | None = None
    trim: bool = False
    take: tuple[int, ...] | None = None
    read: Mapping[str, Any] = field(default_factory=dict)

    def record_options(self) -> dict:
        """The options as stored in a primitive's provenance (unset ones left out)."""
        out = {k: v for k, v in asdict(self).items() if k != "read"}
        out.update({k: v for k, v in self.read.items() if v not in (None, False)})
        return {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in out.items() if v is not None
        }


def read_file(path, opts: LearnOptions) -> list[Demo]:
    """The demonstrations of one file, selected (``take``) and preprocessed."""
    from dmpctl.io import prepare, read_demos

    demos = read_demos(path, **opts.read)
    if opts.take is not None:
        bad = [k for k in opts.take if not 1 <= k <= len(demos)]
        if bad:
            raise UsageError(
                f"{path}: --take {bad[0]}: the file holds {len(demos)} demonstration"
                f"{'s' if len(demos) != 1 else ''}"
            )
        demos = [demos[k - 1] for k in opts.take]
    resample = opts.dt is not None or opts.smooth is not None
    return [
        prepare(d, resample=resample, dt=opts.dt, smooth_window=opts.smooth, trim=opts.trim)
        for d in demos
    ]


def fit(demos: Sequence[Demo], opts: LearnOptions):
    """The primitive learned from ``demos`` with ``opts``."""
    from dmpctl.core.fit import learn

    return learn(
        demos,
        opts.n_kernels,
        formulation=opts.formulation,
        placement=opts.placement,
        regression=opts.regression,
        K=opts.K,
        alpha=opts.alpha,
        overlap=opts.overlap,
    )


def fit_quality(prim, demos: Sequence[Demo]) -> dict:
    """Reproduction errors over all demos: RMSE pooled over samples, worst max and final."""
    from dmpctl.core.quality import reproduction_error

    quality = [reproduction_error(prim, d) for d in demos]
    n = np.array([d.n_steps for d in demos])
    rmse = float(np.sqrt(np.sum(n * np.array([q.rmse for q in quality]) ** 2) / n.sum()))
    return {
        "rmse": rmse,
        "max_error": max(q.max_error for q in quality),
        "final_error": max(q.final_error for q in quality),
        "n_demos": len(demos),
    }


@dataclass(frozen=True)
class Learned:
    """One learned primitive: its library record and what ``learn`` reports about it."""

    name: str
    primitive: Any
    record: Any
    report: dict


def learned(
    name: str,
    demos: Sequence[Demo],
    opts: LearnOptions,
    *,
    tags=(),
    created="",
    extra_meta: Mapping[str, Any] | None = None,
    options: Mapping[str, Any] | None = None,
) -> Learned:
    """Fit, measure and wrap one primitive as a library record.

    ``options`` replaces ``opts.record_options()`` in the provenance (callers
    that add options of their own, such as segmentation).
    """
    from dmpctl.catalog import provenance, record_from_primitive

    prim = fit(demos, opts)
    quality = fit_quality(prim, demos)
    meta = {
        "provenance": provenance(demos, opts.record_options() if options is None else options),
        "fit": quality,
        "tags": list(tags),
        "created": created,
        **(extra_meta or {}),
    }
    report = {
        "name": name,
        "kind": prim.kind,
        "dims": list(prim.names),
        "kernels": prim.n_kernels,
        "duration": prim.tau,
        "rmse": quality["rmse"],
        "max_error": quality["max_error"],
        "demos": len(demos),
    }
    return Learned(name, prim, record_from_primitive(prim, meta=meta), report)


def learn_file(path: str, name: str, opts: LearnOptions, tags=(), created="") -> Learned:
    """Read one file and learn one primitive from all its (selected) demonstrations."""
    return learned(name, read_file(path, opts), opts, tags=tags, created=created)
