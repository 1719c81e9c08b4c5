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
from dmpctl.core.discrete.fit import DEFAULT_K
from dmpctl.errors import UsageError


@dataclass(frozen=True)
class LearnOptions:
    """Everything that decides what ``learn`` stores, besides the demonstrations.

    ``kind`` is ``discrete``, ``rhythmic``, ``cartesian`` or ``auto`` (cartesian
    for pose demonstrations, else discrete); ``K`` and ``overlap`` default to
    each kind's own (None). ``read`` holds the keyword arguments of
    :func:`dmpctl.io.read_demos`;
    ``take`` the 1-based indices of the demonstrations to keep from each file
    (None: all); ``dt``, ``smooth``, ``trim`` the preprocessing.
    """

    n_kernels: int | str = 50
    tolerance: str | None = None
    kind: str = "auto"
    formulation: str = "pastor"
    placement: str = "time"
    regression: str = "ridge"
    K: float | None = None
    alpha: float = DEFAULT_ALPHA
    overlap: float | None = None
    period: float | None = None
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


KINDS = ("auto", "discrete", "rhythmic", "cartesian")


def resolve_kind(demos: Sequence[Demo], opts: LearnOptions) -> str:
    """The kind to learn: as asked, or for ``auto`` cartesian when every demo is a pose."""
    from dmpctl.core.cartesian import POSE_NAMES

    if opts.kind not in KINDS:
        raise UsageError(f"unknown kind {opts.kind!r} (known: {', '.join(KINDS)})")
    if opts.kind != "auto":
        return opts.kind
    if all(sorted(d.names) == sorted(POSE_NAMES) for d in demos):
        return "cartesian"
    return "discrete"


def fit(demos: Sequence[Demo], opts: LearnOptions):
    """The primitive learned from ``demos`` with ``opts``."""
    kind = resolve_kind(demos, opts)
    common = {"regression": opts.regression}
    if opts.K is not None:
        common["K"] = opts.K
    if opts.overlap is not None:
        common["overlap"] = opts.overlap
    if opts.n_kernels == "auto" and kind != "discrete":
        raise UsageError(f"--kernels auto is for discrete primitives, not {kind} ones")
    if kind == "rhythmic":
        from dmpctl.core.rhythmic import learn_rhythmic

        return learn_rhythmic(demos, opts.n_kernels, period=opts.period, **common)
    if opts.period is not None:
        raise UsageError("--period is for rhythmic primitives (--kind rhythmic)")
    discrete = dict(formulation=opts.formulation, placement=opts.placement, alpha=opts.alpha)
    if kind == "cartesian":
        from dmpctl.core.cartesian import learn_cartesian

        return learn_cartesian(demos, opts.n_kernels, **discrete, **common)
    common.setdefault("K", DEFAULT_K)
    common.setdefault("overlap", DEFAULT_OVERLAP)
    if opts.n_kernels == "auto":
        from dmpctl.core.discrete.kernel_search import learn_auto, parse_tolerance

        tol, relative = parse_tolerance(opts.tolerance)
        placement = discrete.pop("placement")
        return learn_auto(demos, tol, relative=relative, placement=placement, **discrete, **common)
    from dmpctl.core.discrete.fit import learn

    return learn(demos, opts.n_kernels, **discrete, **common)


def _quality(prim, demo: Demo):
    if prim.kind == "rhythmic":
        from dmpctl.core.rhythmic import rhythmic_reproduction_error

        return rhythmic_reproduction_error(prim, demo)
    if prim.kind == "cartesian":
        from dmpctl.core.cartesian import cartesian_reproduction_error

        return cartesian_reproduction_error(prim, demo)
    from dmpctl.core.quality import reproduction_error

    return reproduction_error(prim, demo)


def fit_quality(prim, demos: Sequence[Demo]) -> dict:
    """Reproduction errors over all demos: RMSE pooled over samples, worst max and final.

    For Cartesian primitives the errors are the position's, and the angle
    errors (radians) are added as ``angle_rmse`` and ``angle_max_error``.
    """
    quality = [_quality(prim, d) for d in demos]
    n = np.array([d.n_steps for d in demos])

    def pooled(values) -> float:
        return float(np.sqrt(np.sum(n * np.array(values) ** 2) / n.sum()))

    out = {
        "rmse": pooled([q.rmse for q in quality]),
        "max_error": max(q.max_error for q in quality),
        "final_error": max(q.final_error for q in quality),
        "n_demos": len(demos),
    }
    if prim.kind == "cartesian":
        out["angle_rmse"] = pooled([q.angle_rmse for q in quality])
        out["angle_max_error"] = max(q.angle_max_error for q in quality)
    return out


def index_of(prim) -> dict | None:
    """Listing fields the library cannot derive from the record itself."""
    if prim.kind == "rhythmic":
        return {"duration": float(prim.period), "period": float(prim.period)}
    return None


@dataclass(frozen=True)
class Learned:
    """One learned primitive: its library record and what ``learn`` reports about it."""

    name: str
    primitive: Any
    record: Any
    report: dict
    index: dict | None = None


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
        "duration": float(prim.period) if prim.kind == "rhythmic" else prim.tau,
        "rmse": quality["rmse"],
        "max_error": quality["max_error"],
        "demos": len(demos),
    }
    if prim.kind == "rhythmic":
        report["period"] = float(prim.period)
    if prim.kind == "cartesian":
        report["angle_rmse"] = quality["angle_rmse"]
    record = record_from_primitive(prim, meta=meta)
    extra = index_of(prim)
    index = None
    if extra is not None:
        from dmpctl.storage import default_index

        index = {**default_index(record), **extra}
    return Learned(name, prim, record, report, index)


def learn_file(path: str, name: str, opts: LearnOptions, tags=(), created="") -> Learned:
    """Read one file and learn one primitive from all its (selected) demonstrations."""
    return learned(name, read_file(path, opts), opts, tags=tags, created=created)
