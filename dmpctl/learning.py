"""The learn pipeline as a library: files in, library records out.

``dmpctl learn`` is a thin wrapper around these functions, and the parallel
runner (:mod:`dmpctl.parallel`) sends :func:`learn_file` to workers: each
returns records, only the caller writes the library.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from dmpctl.core.canonical import DEFAULT_ALPHA
from dmpctl.core.caps import check_kernels
from dmpctl.core.demo import Demo
from dmpctl.core.primitive import LearnSettings
from dmpctl.core.validation import overflow_as_error
from dmpctl.errors import DmpctlWarning, UsageError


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
    """The demonstrations of one file, selected (``take``) and preprocessed.

    Values so large that they overflow are one DataError naming the file.
    """
    with overflow_as_error(str(path)):
        return _read_file(path, opts)


def _read_file(path, opts: LearnOptions) -> list[Demo]:
    from dmpctl.io import read_demos
    from dmpctl.io.preprocess import dimension_warnings, prepare

    # the step of the time base on which merged joint states and TF poses are sampled
    demos = read_demos(path, **opts.read, dt=opts.dt)
    if opts.take is not None:
        bad = [k for k in opts.take if not 1 <= k <= len(demos)]
        if bad:
            raise UsageError(
                f"{path}: take {bad[0]}: the file holds {len(demos)} demonstration"
                f"{'s' if len(demos) != 1 else ''}"
            )
        demos = [demos[k - 1] for k in opts.take]
    resample = opts.dt is not None or opts.smooth is not None
    demos = [
        prepare(d, resample=resample, dt=opts.dt, smooth_window=opts.smooth, trim=opts.trim)
        for d in demos
    ]
    for d in demos:
        for message in dimension_warnings(d):
            warnings.warn(message, DmpctlWarning, stacklevel=3)
    return demos


def resolve_kind(demos: Sequence[Demo], opts: LearnOptions) -> str:
    """The kind to learn: as asked, or for ``auto`` the registry's choice for ``demos``."""
    from dmpctl import kinds

    if opts.kind == "auto":
        return kinds.for_demos(demos)
    if not kinds.known(opts.kind):
        known = ", ".join(("auto", *kinds.NAMES))
        raise UsageError(f"unknown kind {opts.kind!r} (known: {known})")
    return opts.kind


def settings(opts: LearnOptions) -> LearnSettings:
    """The kind-neutral fit settings of ``opts`` (the tolerance parsed)."""
    tol, relative = None, False
    if opts.tolerance is not None:
        from dmpctl.core.validation import parse_tolerance

        tol, relative = parse_tolerance(opts.tolerance)
    return LearnSettings(
        n_kernels=opts.n_kernels,
        tolerance=tol,
        tolerance_relative=relative,
        formulation=opts.formulation,
        placement=opts.placement,
        regression=opts.regression,
        K=opts.K,
        alpha=None if opts.alpha == DEFAULT_ALPHA else opts.alpha,
        overlap=opts.overlap,
        period=opts.period,
    )


@functools.cache
def _blas():
    """This process's BLAS libraries (numpy's and scipy's), to run them on one thread."""
    import scipy.linalg  # noqa: F401  (scipy may load a BLAS of its own)
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def one_blas_thread():
    """A context in which BLAS runs on one thread, so a fit's bits do not depend on the
    machine: a threaded BLAS splits a product's sums between its threads, and a fit on
    2 threads (a serial ``learn --each``) differed from one on a Dask worker (1 thread)
    by 2e-9 in its weights. The fits' matrices are small: one thread costs no time."""
    return _blas().limit(limits=1, user_api="blas")


def fit(demos: Sequence[Demo], opts: LearnOptions):
    """The primitive learned from ``demos`` with ``opts``, by the kind's own ``learn``.

    A kernel count over the cap (:func:`~dmpctl.core.caps.check_kernels`) is refused
    before any fitting; values so large that the fit overflows are one DataError. BLAS
    runs on one thread (:func:`one_blas_thread`): the same bits on every machine.
    """
    from dmpctl import kinds

    kind = kinds.get(resolve_kind(demos, opts))
    s = settings(opts)
    foreign = [k for k in s.asked() if k not in kind.settings]
    if foreign:
        raise UsageError(f"{foreign[0]} does not apply to {kind.name} primitives")
    if isinstance(s.n_kernels, int) and demos:
        check_kernels(s.n_kernels, sum(d.n_steps for d in demos))
    with overflow_as_error(demos[0].source if len(demos) == 1 else ""), one_blas_thread():
        return kind.learn(demos, s)


def fit_quality(prim, demos: Sequence[Demo]) -> dict:
    """Reproduction errors over all demos: RMSE pooled over samples, worst max and final.

    The keys are the kind's (:meth:`~dmpctl.core.primitive.Primitive.quality`):
    keys ending in ``rmse`` pool as root mean squares weighted by the samples,
    the others as maxima; ``n_demos`` follows the first three.
    """
    with one_blas_thread():
        quality = [prim.quality(d) for d in demos]
    n = np.array([d.n_steps for d in demos])
    out: dict = {}
    for key in quality[0]:
        values = [q[key] for q in quality]
        if key.endswith("rmse"):
            out[key] = float(np.sqrt(np.sum(n * np.array(values) ** 2) / n.sum()))
        else:
            out[key] = max(values)
        if key == "final_error":
            out["n_demos"] = len(demos)
    return out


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
    options = opts.record_options() if options is None else options
    prim = fit(demos, opts)
    return as_learned(name, prim, demos, options, tags=tags, created=created, extra_meta=extra_meta)


def as_learned(
    name: str,
    prim,
    demos: Sequence[Demo],
    options: Mapping[str, Any],
    *,
    tags=(),
    created="",
    extra_meta: Mapping[str, Any] | None = None,
) -> Learned:
    """Measure and wrap the primitive ``prim`` learned from ``demos`` with ``options``."""
    from dmpctl.catalog import primitive_index, provenance, record_from_primitive
    from dmpctl.io.startjoints import start_record

    with overflow_as_error(name):
        quality = fit_quality(prim, demos)
    meta = {
        "provenance": provenance(demos, options),
        "fit": quality,
        "tags": list(tags),
        "created": created,
        **(extra_meta or {}),
    }
    start = start_record(demos[0]) if demos else None
    if start is not None:  # the joints at the (first) demonstration's start (a TF pose)
        meta["start_joints"] = start
    listing = prim.listing()
    report = {
        "name": name,
        "kind": prim.kind,
        "dims": list(prim.names),
        "kernels": prim.n_kernels,
        "duration": float(listing["duration"]),
        "rmse": quality["rmse"],
        "max_error": quality["max_error"],
        "demos": len(demos),
        **{k: v for k, v in listing.items() if k not in ("duration", "demos")},
        **{k: v for k, v in quality.items() if k.endswith("rmse") and k != "rmse"},
    }
    record = record_from_primitive(prim, meta=meta)
    return Learned(name, prim, record, report, primitive_index(prim, record))


def learn_file(path: str, name: str, opts: LearnOptions, tags=(), created="") -> Learned:
    """Read one file and learn one primitive from all its (selected) demonstrations."""
    return learned(name, read_file(path, opts), opts, tags=tags, created=created)


def read_files(paths: Sequence[str], opts: LearnOptions, progress=None) -> list[Demo]:
    """Every (selected, preprocessed) demonstration of ``paths``, in order."""
    demos: list[Demo] = []
    for i, path in enumerate(paths):
        demos += read_file(path, opts)
        if progress is not None:
            progress(i + 1)
    return demos


@dataclass(frozen=True)
class Segmented:
    """``learn --segment``: the learned segments and the task record that sequences them."""

    items: list[Learned]
    task_record: Any
    task_index: dict
    task_info: dict


def learn_segmented(
    demo: Demo,
    name: str,
    opts: LearnOptions,
    segment: str,
    *,
    rest_speed: float,
    rest_time: float,
    tags=(),
    created: str = "",
) -> Segmented:
    """Cut ``demo`` into movements, learn ``NAME.1 ... NAME.n`` and the task ``name``.

    ``segment`` is ``auto`` (cut at the rests: slower than ``rest_speed`` times
    the peak speed for at least ``rest_time`` seconds) or ``at=T1,T2,...``
    (seconds from the demonstration's start).
    """
    from dmpctl.storage import check_name
    from dmpctl.tasks.segment import parse_segment, segment_at, segment_auto
    from dmpctl.tasks.store import segment_task

    how, times = parse_segment(segment)
    if how == "auto":
        segmentation = segment_auto(demo, rest_speed, rest_time)
    else:
        segmentation = segment_at(demo, times)
    options = opts.record_options()
    options["segment"] = segment
    if how == "auto":
        options["rest_speed"] = rest_speed
        options["rest_time"] = rest_time
    items = []
    for k, piece in enumerate(segmentation.segments(demo)):
        seg_name = check_name(f"{name}.{k + 1}")
        extra = {"segment": {"task": name, **piece.meta["segment"]}}
        items.append(
            learned(
                seg_name,
                [piece],
                opts,
                tags=tags,
                created=created,
                extra_meta=extra,
                options=options,
            )
        )
    prims = {it.name: it.primitive for it in items}
    info = segment_task(name, prims, segmentation, demo, options, created, tuple(tags))
    record, index = info.pop("record"), info.pop("index")
    return Segmented(items, record, index, info)
