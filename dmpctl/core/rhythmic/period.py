"""The period of a periodic demonstration (McLeod & Wyvill's NSDF, refined by Fourier fits).

The normalized square difference function of the signal gives a candidate period to a
fraction of a sample (:func:`estimate_period`); the period whose least-squares Fourier
series fits the whole signal best refines it (:func:`_refine_period`).
"""

from __future__ import annotations

import numpy as np

from dmpctl.core.rhythmic.defaults import MIN_CORRELATION, MIN_CYCLES, TWO_PI
from dmpctl.core.rhythmic.fourier import fourier_design, lstsq, parabolic
from dmpctl.core.validation import check_positions, check_times
from dmpctl.errors import DataError


def _uniform(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """``y`` on a uniform grid with the median step (linear interpolation if needed)."""
    steps = np.diff(t)
    dt = float(np.median(steps))
    if np.allclose(steps, dt, rtol=1e-6, atol=0):
        return y, dt
    n = int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    tu = t[0] + dt * np.arange(n)
    return np.stack([np.interp(tu, t, y[:, j]) for j in range(y.shape[1])], axis=1), dt


def nsdf(x: np.ndarray) -> np.ndarray:
    """Normalized square difference function of McLeod & Wyvill (2005), summed over dims.

    ``n(k) = 2 sum_i x_i . x_{i+k} / sum_i (|x_i|^2 + |x_{i+k}|^2)`` over the overlap of
    the signal with itself shifted by k samples: 1 for a perfect repetition, without the
    linear decay of the plain autocorrelation. Dimensions count by their variance.

    Parameters
    ----------
    x : array, shape (n, n_dims)
        A zero-mean signal on a uniform grid.

    Returns
    -------
    array, shape (n,)
        ``n(k)`` for k = 0..n-1 (0 where the overlap has no energy).
    """
    n = x.shape[0]
    size = 1 << int(np.ceil(np.log2(2 * n)))
    spec = np.fft.rfft(x, size, axis=0)
    r = np.fft.irfft((spec * spec.conj()).real, size, axis=0)[:n].sum(axis=1)
    sq = (x * x).sum(axis=1)
    cs = np.concatenate([[0.0], np.cumsum(sq)])
    k = np.arange(n)
    m = cs[n - k] + (cs[n] - cs[k])
    out = np.zeros(n)
    ok = m > 1e-300
    out[ok] = 2.0 * r[ok] / m[ok]
    return out


def _no_period(where: str, reason: str) -> DataError:
    pre = f"{where}: " if where else ""
    return DataError(f"{pre}no periodic motion found ({reason})")


def estimate_period(
    t,
    y,
    *,
    where: str = "",
    min_correlation: float = MIN_CORRELATION,
    min_cycles: float = MIN_CYCLES,
) -> float:
    """Period of a periodic demonstration, seconds, to sub-sample precision.

    1. ``y`` is resampled onto a uniform grid (if it is not one) and its mean removed.
    2. The normalized square difference function :func:`nsdf` (an autocorrelation
       normalized by the energy of the overlap) is computed with FFTs.
    3. Its key maxima are the highest points of its positive lobes after it first becomes
       negative; the first key maximum within ``1 / min_cycles`` of the duration that
       reaches 90% of the highest one is the period candidate (McLeod's rule: it is not a
       multiple of the period).
    4. The peak is located to a fraction of a sample by parabolic interpolation, and so
       are the peaks at every multiple ``m T`` that overlaps the signal by at least one
       period; the period is the least-squares slope of their lags against m (weighted by
       the overlap), so it gets more precise with more cycles.
    5. Local optimization: the period whose least-squares Fourier series fits the whole
       signal best, by parabolic steps around the estimate (see :func:`_refine_period`).

    Parameters
    ----------
    t : array, shape (n_steps,)
        Strictly increasing times, seconds.
    y : array, shape (n_steps,) or (n_steps, n_dims)
        Positions; dimensions are weighted by their variance.
    where : str
        Prefix of error messages (file name).
    min_correlation : float
        Smallest accepted normalized autocorrelation of the repetition.
    min_cycles : float
        Smallest accepted number of cycles in the demonstration.

    Returns
    -------
    float

    Raises
    ------
    DataError
        ``no periodic motion found (...)``: the demonstration does not move, fewer than
        ``min_cycles`` cycles (nothing repeats), or the best repetition is weaker than
        ``min_correlation``.
    """
    t = check_times(t, where)
    y = check_positions(y, t.shape[0], where)
    duration = float(t[-1] - t[0])
    yu, dt = _uniform(t, y)
    x = yu - yu.mean(axis=0)
    if not np.any(np.ptp(x, axis=0) > 0):
        raise _no_period(where, "the demonstration does not move")
    r = nsdf(x)
    n = r.shape[0]
    kmax = int(np.floor((n - 1) / min_cycles + 1e-9))
    neg = np.flatnonzero(r[1:] < 0)
    lobes: list[tuple[int, float]] = []  # (argmax, value) per positive lobe
    if neg.size:
        pos = r > 0
        pos[: neg[0] + 1] = False
        edges = np.flatnonzero(np.diff(pos.astype(np.int8)))
        starts = edges[::2] + 1
        ends = np.append(edges[1::2] + 1, n)[: starts.size]
        for a, b in zip(starts, ends, strict=True):
            k = a + int(np.argmax(r[a:b]))
            if k <= kmax + 1:
                lobes.append((k, float(r[k])))
    if not lobes:
        raise _no_period(
            where,
            f"fewer than {min_cycles:g} cycles: no repetition at lags up to "
            f"{duration / min_cycles:.3g} s in the {duration:.3g} s demonstration",
        )
    best = max(v for _, v in lobes)
    if best < min_correlation:
        k_best = next(k for k, v in lobes if v == best)
        raise _no_period(
            where,
            f"weak repetition: the best autocorrelation peak is {best:.2f} at a lag of "
            f"{k_best * dt:.3g} s, below {min_correlation:g}",
        )
    p = next(k for k, v in lobes if v >= 0.9 * best)
    lag1 = p + parabolic(r, p)
    lags, ms, wts = [lag1], [1], [n - lag1]
    window = max(2, int(np.ceil(0.1 * lag1)))
    m = 2
    while m * lag1 <= n - 1 - lag1:
        c = int(round(m * lag1))
        lo, hi = max(1, c - window), min(n - 1, c + window + 1)
        k = lo + int(np.argmax(r[lo:hi]))
        lag = k + parabolic(r, k)
        if r[k] >= 0.5 * r[p] and abs(lag / m - lag1) <= 0.05 * lag1:
            lags.append(lag)
            ms.append(m)
            wts.append(n - lag)
        m += 1
    lags_a, ms_a, w_a = np.array(lags), np.array(ms, dtype=float), np.array(wts)
    period = float((w_a * ms_a * lags_a).sum() / (w_a * ms_a * ms_a).sum()) * dt
    return _refine_period(t - t[0], y - y.mean(axis=0), period, dt)


def _harmonic_residual(t: np.ndarray, x: np.ndarray, period: float, n_harm: int) -> float:
    """Residual sum of squares of the best Fourier series of period ``period`` (n_harm terms)."""
    A = fourier_design((TWO_PI / period) * t, n_harm)
    r = x - A @ lstsq(A, x)
    return float((r * r).sum())


def _refine_period(t: np.ndarray, x: np.ndarray, period: float, dt: float) -> float:
    """Refine a period estimate by fitting Fourier series of the whole signal.

    ``J(T)``, the residual of the least-squares Fourier series of period T, is smallest at
    the period that makes the signal most periodic. It is minimized by parabolic steps
    through three values of T, first with 2 harmonics (a wide basin around the estimate),
    then with up to 25 (as many as a quarter of the samples per period allow), each step
    kept within its bracket. The estimate is returned unchanged if refinement moves it by
    more than 1% or cannot lower J.
    """
    cycles = t[-1] / period
    n_max = int(max(1, min(25, period / dt / 4, (t.shape[0] - 1) // 4)))
    best, best_j = period, _harmonic_residual(t, x, period, n_max)
    T = period
    for n_harm in sorted({min(2, n_max), n_max}):
        # Within this step the fundamental's phase at the end moves by < ~0.1 rad.
        step = T / (TWO_PI * n_harm * cycles) * 0.1
        for _ in range(2):
            jm, j0, jp = (_harmonic_residual(t, x, T + o * step, n_harm) for o in (-1, 0, 1))
            curv = jm - 2.0 * j0 + jp
            if curv <= 0:
                T = T - step if jm < jp else T + step
                continue
            T += float(np.clip(0.5 * step * (jm - jp) / curv, -step, step))
            step *= 0.25
    if abs(T - period) <= 0.01 * period:
        j = _harmonic_residual(t, x, T, n_max)
        if j <= best_j:
            best = T
    return best
