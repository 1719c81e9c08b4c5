"""Preprocessing of demonstrations before a DMP is fitted.

Each step takes a :class:`~dmpctl.core.demo.Demo` and returns a new one, appending a short
description of what it did to ``meta['preprocess']``. Pose demos (dimensions ``qw qx qy qz``
present) get their quaternions sign-continuous before interpolation or smoothing and
renormalized after, so every step returns unit quaternions.

:func:`prepare` chains them in the order that works: quaternion sign continuity, uniform
resampling, smoothing (Savitzky-Golay needs uniform samples), rest trimming (on the smoothed
speed).

Repeated timestamps: the readers fail on them unless ``dedupe=True``, which keeps the first
sample of each run of equal timestamps (:func:`drop_repeated_times`) and does not average:
averaging quaternions does not give a unit quaternion, and the first sample is what was
actually recorded.
"""

from __future__ import annotations

import numpy as np

from dmpctl.core.caps import DEMO_SAMPLES
from dmpctl.core.columns import column_max_abs
from dmpctl.core.demo import Demo
from dmpctl.core.validation import MIN_SAMPLES, check_positive
from dmpctl.errors import DataError, UsageError
from dmpctl.io.common import QUAT_NAMES

#: Default Savitzky-Golay window, seconds: keeps motion content below about 10 Hz.
SMOOTH_WINDOW_S = 0.1
#: A dimension within this fraction of its extent of a straight line (in time or in sample
#: number) all along the demo is a counter or a stamp, not a movement.
STRAIGHT_FRACTION = 1e-3
#: A dimension whose largest magnitude is this many times the median of the others' is
#: far outside their scale (a stamp, or a unit mix-up).
SCALE_RATIO = 1e3


def _where(demo: Demo) -> str:
    return f"{demo.source}: " if demo.source else ""


def _derived(demo: Demo, t: np.ndarray, y: np.ndarray, step: str) -> Demo:
    meta = dict(demo.meta)
    meta["preprocess"] = [*meta.get("preprocess", []), step]
    return Demo(t, y, demo.names, demo.units, demo.source, meta)


def quaternion_columns(demo: Demo) -> list[int] | None:
    """Indices of ``qw qx qy qz`` in ``demo.names``, or None if the demo has no quaternion."""
    if all(n in demo.names for n in QUAT_NAMES):
        return [demo.names.index(n) for n in QUAT_NAMES]
    return None


def make_quaternions_continuous(q) -> np.ndarray:
    """Flip quaternion signs so that consecutive quaternions have non-negative dot products.

    ``q`` and ``-q`` are the same rotation; recorders often switch between them (e.g. keeping
    ``w >= 0``), which interpolation, smoothing and the quaternion DMP cannot cross.

    Parameters
    ----------
    q : array, shape (n, 4)
        Quaternions ``w, x, y, z`` (any order of components works the same).

    Returns
    -------
    array, shape (n, 4)
        A copy; the first quaternion keeps its sign.
    """
    q = np.array(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise DataError(f"quaternions must have shape (n, 4), got {q.shape}")
    if q.shape[0] < 2:
        return q
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    # the sign of sample i is the product of the flips before it
    sign = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    return q * sign[:, None]


def _normalize(y: np.ndarray, qi: list[int] | None) -> np.ndarray:
    if qi is not None:
        norm = np.linalg.norm(y[:, qi], axis=1, keepdims=True)
        if (norm < 1e-9).any():
            raise DataError("a quaternion has zero norm")
        y[:, qi] = y[:, qi] / norm
    return y


def quaternion_continuity(demo: Demo) -> Demo:
    """The demo with :func:`make_quaternions_continuous` applied to its ``qw..qz`` columns.

    Returns the demo unchanged if it has no quaternion or its signs are already continuous.
    """
    qi = quaternion_columns(demo)
    if qi is None:
        return demo
    q = demo.y[:, qi]
    fixed = make_quaternions_continuous(q)
    flips = int(np.count_nonzero(np.einsum("ij,ij->i", q[1:], q[:-1]) < 0))
    if flips == 0:
        return demo
    y = demo.y.copy()
    y[:, qi] = fixed
    return _derived(demo, demo.t, y, f"quaternion_continuity(sign changes={flips})")


def drop_repeated_times(t, y) -> tuple[np.ndarray, np.ndarray, int]:
    """Drop samples whose time equals the previous sample's, keeping the first of each run.

    Parameters
    ----------
    t : array, shape (n,)
        Non-decreasing times.
    y : array, shape (n, d)

    Returns
    -------
    t, y : arrays, shapes (m,), (m, d)
    dropped : int
        ``n - m``.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = np.concatenate([[True], np.diff(t) != 0])
    return t[keep], y[keep], int(t.shape[0] - np.count_nonzero(keep))


def _uniform_grid(demo: Demo, dt: float) -> np.ndarray:
    n_int = max(round(demo.duration / dt), 1)
    if n_int + 1 < MIN_SAMPLES:
        raise DataError(
            f"{_where(demo)}dt = {dt!r} s leaves {n_int + 1} samples over {demo.duration:g} s; "
            f"at least {MIN_SAMPLES} are needed"
        )
    DEMO_SAMPLES.check(n_int + 1, f"{_where(demo)}dt = {dt!r} s", DataError)
    grid = demo.t[0] + np.arange(n_int + 1) * (demo.duration / n_int)
    grid[-1] = demo.t[-1]  # exact end point: the last sample is the DMP's goal
    return grid


def resample_uniform(demo: Demo, dt: float | None = None, kind: str = "cubic") -> Demo:
    """Interpolate a demo onto a uniform time grid.

    The grid runs from the first to the last sample with ``round(duration / dt)`` equal
    intervals, so ``dt`` is adjusted by less than half an interval over the whole demo and
    both end points (start and goal of the DMP) are kept exactly.

    Parameters
    ----------
    demo : Demo
    dt : float, optional
        Target interval in seconds; default the median sample interval (robust to dropped
        samples and jitter).
    kind : {'cubic', 'linear'}
        ``cubic`` (default): a not-a-knot cubic spline, whose velocity and acceleration are
        continuous, as the DMP fit needs them (it differentiates twice); ``linear`` makes the
        velocity piecewise constant and the acceleration a train of spikes at the recorded
        sample times, but never overshoots.

    Returns
    -------
    Demo
        ``t`` shape (m,), uniform; ``y`` shape (m, n_dims). Quaternion columns are made
        sign-continuous before and renormalized after interpolation.
    """
    if kind not in ("cubic", "linear"):
        raise UsageError(f"interpolation must be 'cubic' or 'linear', got {kind!r}")
    if dt is None:
        dt = float(np.median(np.diff(demo.t)))
    else:
        dt = check_positive(dt, "dt", demo.source)
    demo = quaternion_continuity(demo)
    grid = _uniform_grid(demo, dt)
    if grid.shape == demo.t.shape and np.allclose(grid, demo.t, rtol=0, atol=1e-9 * dt):
        return demo  # already on this grid
    if kind == "cubic":
        from scipy.interpolate import CubicSpline

        y = CubicSpline(demo.t, demo.y, axis=0, bc_type="not-a-knot")(grid)
    else:
        y = np.column_stack([np.interp(grid, demo.t, demo.y[:, j]) for j in range(demo.n_dims)])
    y = _normalize(y, quaternion_columns(demo))
    step = f"resample_uniform(dt={demo.duration / (grid.shape[0] - 1):.9g}, {kind})"
    return _derived(demo, grid, y, step)


def trim_rest(demo: Demo, fraction: float = 0.02) -> Demo:
    """Cut the rest at the start and the end: samples slower than ``fraction`` of peak speed.

    As in Ijspeert et al. 2013. Speed is the Euclidean norm of the velocity over all
    dimensions (finite differences on the actual times). One rest sample is kept on each side
    so that the demo still starts and ends at rest.

    Parameters
    ----------
    demo : Demo
    fraction : float in (0, 1)
        Threshold relative to the peak speed (default 2 %).

    Returns
    -------
    Demo
        Times are not shifted (``t[0]`` is the time of the first kept sample).
    """
    fraction = check_positive(fraction, "fraction", demo.source)
    if fraction >= 1:
        raise UsageError(f"trim fraction must be below 1, got {fraction!r}")
    speed = np.linalg.norm(np.gradient(demo.y, demo.t, axis=0), axis=1)
    peak = float(speed.max())
    if peak == 0:
        raise DataError(f"{_where(demo)}cannot trim rest: the demonstration does not move")
    moving = speed >= fraction * peak
    i0 = max(int(np.argmax(moving)) - 1, 0)
    i1 = min(demo.n_steps - int(np.argmax(moving[::-1])), demo.n_steps - 1)
    if i1 - i0 + 1 < MIN_SAMPLES:
        raise DataError(
            f"{_where(demo)}trimming rest leaves {i1 - i0 + 1} samples; "
            f"at least {MIN_SAMPLES} are needed"
        )
    if i0 == 0 and i1 == demo.n_steps - 1:
        return demo
    step = f"trim_rest(fraction={fraction:g}, kept samples {i0}..{i1})"
    return _derived(demo, demo.t[i0 : i1 + 1], demo.y[i0 : i1 + 1], step)


def smooth(demo: Demo, window: int | None = None, order: int = 3) -> Demo:
    """Savitzky-Golay smoothing, for noisy recordings, before the fit differentiates them.

    Parameters
    ----------
    demo : Demo
        Uniformly sampled (use :func:`resample_uniform` first).
    window : int, optional
        Odd window length in samples, larger than ``order``. Default: the odd number of
        samples closest to 0.1 s (at least ``order + 2``, at most the demo length).
    order : int
        Polynomial order (default 3).

    Returns
    -------
    Demo
        Same times; the polynomial fit near the ends (``mode='interp'``) keeps the start and
        goal from being pulled toward the interior.
    """
    order = int(order)
    if order < 1:
        raise UsageError(f"smoothing order must be at least 1, got {order}")
    dts = np.diff(demo.t)
    dt = float(np.median(dts))
    if dts.max() - dts.min() > 0.01 * dt:
        raise DataError(f"{_where(demo)}smoothing needs uniform samples; resample first")
    n = demo.n_steps
    if window is None:
        window = max(int(round(SMOOTH_WINDOW_S / dt)) | 1, (order + 1) | 1)
        window = min(window, n if n % 2 else n - 1)
    if window % 2 == 0 or window <= order or window > n:
        raise UsageError(
            f"smoothing window must be odd, above the order ({order}) and at most the demo "
            f"length ({n}); got {window}"
        )
    from scipy.signal import savgol_filter  # 0.85 s to import: only when smoothing

    demo = quaternion_continuity(demo)
    y = savgol_filter(demo.y, window, order, axis=0, mode="interp")
    y = _normalize(np.ascontiguousarray(y), quaternion_columns(demo))
    return _derived(demo, demo.t, y, f"smooth(window={window}, order={order})")


def dimension_warnings(demo: Demo) -> list[str]:
    """One message per dimension that is probably no degree of freedom of the movement.

    Constant (``ptp(y) == 0``); monotone and straight like a counter or a time stamp
    (strictly monotone and ``max|y - (a + b t)| <= STRAIGHT_FRACTION * ptp(y)`` for ``t``
    the time or the sample number); or, among the others, far outside the other
    dimensions' scale (``max|y| > SCALE_RATIO * median_k max|y_k|``). Quaternion
    components are not checked: a constant one is an ordinary rotation.
    """
    qi = set(quaternion_columns(demo) or ())
    what: dict[int, str] = {}
    yt = np.ascontiguousarray(demo.y.T)  # each dimension a contiguous row
    constant = yt.max(axis=1) == yt.min(axis=1)
    dy = yt[:, 1:] - yt[:, :-1]
    monotone = (dy > 0).all(axis=1) | (dy < 0).all(axis=1)
    for j in range(demo.n_dims):
        if j in qi:
            continue
        if constant[j]:
            what[j] = f"is constant ({yt[j, 0]:g})"
        elif monotone[j] and _straight(demo.t, yt[j]):
            what[j] = "changes at a steady rate all along, like a counter or a time stamp"
    mag = column_max_abs(demo.y)
    rest = [j for j in range(demo.n_dims) if j not in qi and j not in what]
    if len(rest) > 1:  # the median of the others' magnitudes, for each at once
        others = np.array([[mag[k] for k in rest if k != j] for j in rest])
        scales = np.median(others, axis=1)
    for i, j in enumerate(rest):
        if len(rest) > 1 and mag[j] > SCALE_RATIO * max(float(scales[i]), 1e-12):
            scale = float(scales[i])
            what[j] = (
                f"reaches {mag[j]:.3g}, over {SCALE_RATIO:g} times the other dimensions' "
                f"scale ({scale:.3g})"
            )
    return [
        f"{_where(demo)}dimension {demo.names[j]!r} {what[j]}; is it meant to be learned? "
        "(columns=NAME,... selects the dimensions)"
        for j in sorted(what)
    ]


def _straight(t: np.ndarray, y: np.ndarray) -> bool:
    """Whether the (monotone) ``y`` is a straight line of the time or the sample number."""
    tol = STRAIGHT_FRACTION * np.ptp(y)
    for x in (t, np.arange(y.shape[0], dtype=float)):
        line = np.polyval(np.polyfit(x - x[0], y, 1), x - x[0])
        if np.abs(y - line).max() <= tol:
            return True
    return False


def prepare(
    demo: Demo,
    *,
    resample: bool = True,
    dt: float | None = None,
    interpolation: str = "cubic",
    smooth_window: int | None = None,
    smoothing: bool = False,
    trim: bool = False,
    trim_fraction: float = 0.02,
) -> Demo:
    """Chain the steps: quaternion continuity, resampling, smoothing, rest trimming.

    Parameters
    ----------
    demo : Demo
    resample : bool
        Resample onto a uniform grid (``dt``, default the median interval).
    smoothing : bool
        Apply :func:`smooth` (implied by giving ``smooth_window``); needs ``resample``
        unless the demo is already uniform.
    trim : bool
        Apply :func:`trim_rest` with ``trim_fraction``.
    """
    demo = quaternion_continuity(demo)
    if resample:
        demo = resample_uniform(demo, dt, interpolation)
    if smoothing or smooth_window is not None:
        demo = smooth(demo, smooth_window)
    if trim:
        demo = trim_rest(demo, trim_fraction)
    return demo
