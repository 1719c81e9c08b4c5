"""Choosing the number of kernels: the fewest that reproduce the demonstrations well enough.

:func:`learn_auto` learns with the smallest number of kernels whose reproduction RMSE
(:func:`~dmpctl.core.discrete.quality.pooled_rmse`, the RMSE ``dmpctl learn`` reports)
is within a tolerance, absolute or relative to the movement's extent
(:func:`movement_extent`); :func:`dmpctl.core.validation.parse_tolerance` reads a
tolerance as given on the command line (``0.001`` or ``2%``).

The search
----------
The RMSE is not a strictly monotone function of the number of kernels N (one more
kernel moves all the others and can cost a little accuracy, more so near the error
floor set by the demonstration's sampling). The search therefore does not assume it:

1. doubling, N = 8, 16, 32, ... (then ``max_kernels``), until an N satisfies the
   tolerance;
2. bisection between the last N that failed (0 if none) and the first that satisfied,
   keeping the invariant "lower end failed, upper end satisfied".

The result is the smallest N evaluated that satisfies the tolerance, and N - 1 was
evaluated and fails (unless N = 1): a local boundary, verified, not a guess. A smaller N
outside the bracket could satisfy too if the RMSE dips there; the search does not scan
every N (that would cost up to ``max_kernels`` fits), and reports what it found.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.core.discrete.fit import learn
from dmpctl.core.discrete.model import DMP
from dmpctl.core.discrete.quality import pooled_rmse
from dmpctl.errors import DataError, UsageError

#: First number of kernels tried by the doubling search.
FIRST_KERNELS = 8


def movement_extent(demos: Demo | Sequence[Demo]) -> float:
    """The movement's extent: the diagonal of a demonstration's bounding box.

    ``norm(max(y) - min(y))`` over the dimensions, averaged over the demonstrations
    (each demonstration is one instance of the movement, wherever it is). A relative
    tolerance is a fraction of it.
    """
    demos = [demos] if isinstance(demos, Demo) else list(demos)
    return float(np.mean([np.linalg.norm(np.ptp(d.y, axis=0)) for d in demos]))


def learn_auto(
    demos: Demo | Sequence[Demo],
    tolerance: float,
    *,
    relative: bool = False,
    placement: str = "time",
    max_kernels: int = 200,
    **learn_kwargs,
) -> DMP:
    """Learn with the smallest number of kernels that reproduces the demos within a tolerance.

    Parameters
    ----------
    demos : Demo or sequence of Demo
        As for :func:`dmpctl.core.discrete.fit.learn`.
    tolerance : float
        Largest acceptable :func:`~dmpctl.core.discrete.quality.pooled_rmse`: in the
        demonstrations' units, or with ``relative`` a fraction of :func:`movement_extent`
        (0.02 for 2%; see :func:`dmpctl.core.validation.parse_tolerance`).
    relative : bool
    placement : str
        Kernel placement (``time``, ``phase``, ``optimized``, ...).
    max_kernels : int
        Largest number of kernels tried.
    **learn_kwargs
        Passed to :func:`~dmpctl.core.discrete.fit.learn` (formulation, regression, K, ...).

    Returns
    -------
    DMP
        Learned with the number of kernels found (``dmp.n_kernels``), see the module
        docstring for the search and how a non-monotone RMSE is handled.

    Raises
    ------
    DataError
        If no number of kernels up to ``max_kernels`` satisfies the tolerance; the
        message gives the best RMSE found.
    UsageError
        For a tolerance that is not positive and finite, or a bad ``max_kernels``.
    """
    demos = [demos] if isinstance(demos, Demo) else list(demos)
    if not demos:
        raise UsageError("no demonstrations to learn from")
    if isinstance(tolerance, bool) or not isinstance(tolerance, int | float | np.floating):
        raise UsageError(f"tolerance must be a number, got {tolerance!r}")
    if not math.isfinite(tolerance) or tolerance <= 0:
        raise UsageError(f"tolerance must be positive and finite, got {tolerance!r}")
    if isinstance(max_kernels, bool) or not isinstance(max_kernels, int | np.integer):
        raise UsageError(f"max_kernels must be an integer, got {max_kernels!r}")
    if max_kernels < 1:
        raise UsageError(f"max_kernels must be at least 1, got {max_kernels}")
    if "n_kernels" in learn_kwargs:
        raise UsageError("learn_auto chooses n_kernels itself; do not pass it")
    max_kernels = int(max_kernels)
    limit = float(tolerance) * (movement_extent(demos) if relative else 1.0)

    fits: dict[int, tuple[float, DMP]] = {}

    def rmse(n: int) -> float:
        if n not in fits:
            dmp = learn(demos, n, placement=placement, **learn_kwargs)
            fits[n] = (pooled_rmse(dmp, demos), dmp)
        return fits[n][0]

    # 1. Doubling: the last N that failed and the first that satisfied.
    lo, hi, n = 0, None, min(FIRST_KERNELS, max_kernels)
    while True:
        if rmse(n) <= limit:
            hi = n
            break
        lo = n
        if n == max_kernels:
            break
        n = min(2 * n, max_kernels)
    if hi is None:
        best_n = min(fits, key=lambda k: (fits[k][0], k))
        if relative:
            what = f"{100 * tolerance:g}% of the extent ({limit:.6g})"
        else:
            what = f"{limit:.6g}"
        raise DataError(
            f"no number of kernels up to {max_kernels} reproduces the demonstrations within "
            f"an RMSE of {what}: the best, {fits[best_n][0]:.3g}, was with {best_n} kernels "
            "(raise the tolerance or the maximum number of kernels)"
        )
    # 2. Bisection on (lo, hi]: lo failed (or is 0), hi satisfied.
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if rmse(mid) <= limit:
            hi = mid
        else:
            lo = mid
    return fits[hi][1]
