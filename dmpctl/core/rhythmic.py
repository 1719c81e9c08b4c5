"""Rhythmic (periodic) DMPs after Ijspeert et al. (2013), sec. 2.1.2.

Canonical system and phase: a phase oscillator

    tau dphi/dt = 1,      phi(t) = phi_0 + t / tau,      tau = T / (2 pi),

so the phase advances by 2 pi per period T (seconds). ``phi_0 = 0`` is the phase of the
(first) demonstration's first sample.

Forcing term: von Mises kernels ``psi_i(phi) = exp(h_i (cos(phi - c_i) - 1))`` with centers
``c_i = 2 pi i / N`` equally spaced on [0, 2 pi) and

    f(phi) = sum_i w_i psi_i(phi) / sum_i psi_i(phi).

Transformation system (Ijspeert 2013, eq. 10 with alpha_z beta_z = K, alpha_z = D), per
dimension, with the anchor g (the centre of the oscillation) and the amplitude r:

    tau dv/dt = K (g - x) - D v + r f(phi),      tau dx/dt = v.

In the phase ``u = t / tau`` this is the linear system ``x'' = -K (x - g) - D x' + r f``
driven by a known 2 pi-periodic input, so it has exactly one periodic solution, the limit
cycle ``x*(phi) = g + r L(phi)``, and every other solution converges to it (the homogeneous
part decays like ``exp(-D u / 2)``: for the default D = 25 by a factor 1e-34 per cycle). It
follows exactly that

* a new amplitude scales the oscillation about the anchor: ``x* - g`` is proportional to r;
* a new period stretches it in time: ``x*(t)`` depends on t only through ``t / tau``;
* a new anchor shifts it.

Learning: the amplitude learned is ``r0 = sqrt(2) rms(y - g)`` per dimension (the amplitude
of a sinusoid; 1 for a dimension that does not move), and with ``tau = T / (2 pi)``

    f_target(phi) = (tau^2 y'' + D tau y' + K (y - g)) / r0,

regressed on every sample of every cycle of every demonstration (phase ``phi mod 2 pi``)
by least squares. Rollouts take the amplitude as a factor of r0, so 1 is the demonstrated
size.

Rollout: exact (no step error beyond the cubic Hermite interpolation of the input, as in
:mod:`dmpctl.core.lti`): the forced response from rest and the limit-cycle state, from
``(I - Phi(2 pi)) z* = z_forced(2 pi)``, superpose with the homogeneous response of the
deviation of the start from the limit cycle. Without a start state the rollout starts on the
limit cycle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core import lti
from dmpctl.core.basis import DEFAULT_OVERLAP
from dmpctl.core.demo import Demo
from dmpctl.core.derivatives import velocity_acceleration
from dmpctl.core.fit import DEFAULT_K, DEFAULT_RIDGE
from dmpctl.core.quality import FitQuality
from dmpctl.core.trajectory import BatchTrajectory, Trajectory
from dmpctl.core.validation import (
    check_batch,
    check_positions,
    check_positive,
    check_times,
    check_vector,
)
from dmpctl.errors import DataError, UsageError

MAPPING_VERSION = 1
TWO_PI = 2.0 * np.pi
#: Default number of kernels per period.
DEFAULT_KERNELS = 50
#: The period estimate needs a repetition at least this similar (normalized autocorrelation).
MIN_CORRELATION = 0.5
#: And at least this many cycles in the demonstration.
MIN_CYCLES = 2.0
REGRESSIONS = ("ridge", "lwr")


# -- kernels ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class VonMisesKernels:
    """Periodic kernels ``psi_i(phi) = exp(h_i (cos(phi - c_i) - 1))``.

    Parameters
    ----------
    centers : array, shape (n_kernels,)
        ``c_i`` in radians.
    widths : array, shape (n_kernels,)
        ``h_i`` (concentrations, >= 0). Near its center a kernel is a Gaussian of standard
        deviation ``1 / sqrt(h_i)`` in phase.
    """

    centers: np.ndarray
    widths: np.ndarray

    @property
    def n_kernels(self) -> int:
        return self.centers.shape[0]

    def activations(self, phi: np.ndarray) -> np.ndarray:
        """``psi (n_steps, n_kernels)`` at phases ``phi (n_steps,)``."""
        phi = np.asarray(phi, dtype=float)
        return np.exp(self.widths * (np.cos(phi[:, None] - self.centers) - 1.0))

    def _relative(self, phi: np.ndarray, derivative: bool = False):
        """``psi / max_i psi`` (n_steps, n_kernels), and ``d/dphi`` of it if asked.

        Only ratios of activations matter to the normalized forcing term; dividing by the
        largest keeps narrow kernels from underflowing. Ratios below ``exp(-36)`` are 0.
        """
        phi = np.asarray(phi, dtype=float)
        cp, sp = np.cos(phi)[:, None], np.sin(phi)[:, None]
        cc, sc = np.cos(self.centers), np.sin(self.centers)
        # cos(phi - c) = cos phi cos c + sin phi sin c
        e = cp * cc + sp * sc
        e -= 1.0
        e *= self.widths  # h (cos(phi - c) - 1) <= 0
        e -= e.max(axis=1, keepdims=True)
        np.maximum(e, -36.0, out=e)
        psi = np.exp(e)
        psi -= np.exp(-36.0)
        np.maximum(psi, 0.0, out=psi)
        if not derivative:
            return psi, None
        # d/dphi exp(h (cos(phi - c) - 1)) = -h sin(phi - c) psi
        sin_diff = sp * cc - cp * sc
        return psi, -self.widths * sin_diff * psi

    def features(self, phi: np.ndarray) -> np.ndarray:
        """Regressors ``psi_i / sum_j psi_j``, shape (n_steps, n_kernels): ``f = features @ w``."""
        psi, _ = self._relative(phi)
        psi /= psi.sum(axis=1, keepdims=True)
        return psi

    def forcing(self, phi: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``f(phi) (n_steps, n_dims)`` for ``weights (n_kernels, n_dims)``."""
        psi, _ = self._relative(phi)
        return (psi @ weights) / psi.sum(axis=1, keepdims=True)

    def forcing_and_derivative(
        self, phi: np.ndarray, weights: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``f(phi)`` and ``df/dphi``, each (n_steps, n_dims).

        With ``N = sum w_i psi_i`` and ``S = sum psi_i``: ``f = N / S`` and
        ``f' = (N' - f S') / S``.
        """
        psi, dpsi = self._relative(phi, derivative=True)
        n_d = weights.shape[1]
        wa = np.empty((weights.shape[0], n_d + 1))
        wa[:, :n_d] = weights
        wa[:, n_d] = 1.0
        a = psi @ wa
        b = dpsi @ wa
        total = a[:, n_d : n_d + 1]
        f = a[:, :n_d] / total
        df = (b[:, :n_d] - f * b[:, n_d : n_d + 1]) / total
        return f, df

    def phase_width(self) -> float:
        """Standard deviation ``1 / sqrt(max h)`` of the narrowest kernel, radians."""
        h = float(np.max(self.widths)) if self.n_kernels else 0.0
        return 1.0 / np.sqrt(h) if h > 0 else TWO_PI


def place_von_mises(n_kernels: int, overlap: float = DEFAULT_OVERLAP) -> VonMisesKernels:
    """``n_kernels`` centers ``2 pi i / N`` with neighbours crossing at ``overlap``.

    Kernels a spacing ``2 pi / N`` apart cross half-way, where
    ``exp(h (cos(pi / N) - 1)) = overlap``: ``h = -ln(overlap) / (1 - cos(pi / N))``.
    One kernel is a constant (h = 0).
    """
    if isinstance(n_kernels, bool) or not isinstance(n_kernels, int | np.integer):
        raise UsageError(f"number of kernels must be an integer, got {n_kernels!r}")
    if n_kernels < 1:
        raise UsageError(f"number of kernels must be at least 1, got {n_kernels}")
    if not 0.0 < overlap < 1.0:
        raise UsageError(f"kernel overlap must be between 0 and 1, got {overlap!r}")
    n = int(n_kernels)
    c = TWO_PI * np.arange(n) / n
    h = 0.0 if n == 1 else -np.log(overlap) / (1.0 - np.cos(np.pi / n))
    return VonMisesKernels(c, np.full(n, h))


# -- the primitive ----------------------------------------------------------------------------


@dataclass(frozen=True)
class RhythmicDMP:
    """A rhythmic DMP: ``n_dims`` transformation systems on one phase oscillator.

    Parameters
    ----------
    weights : array, shape (n_kernels, n_dims)
    kernels : VonMisesKernels
    K, D : float
        Stiffness and damping of ``tau dv/dt = K (g - x) - D v + r f(phi)``.
    period : float
        Period T of the demonstration, seconds (``tau = T / (2 pi)``).
    anchor : array, shape (n_dims,)
        Centre of the oscillation g (the mean over whole cycles).
    amplitude : array, shape (n_dims,)
        Learned amplitude r0 per dimension; rollouts scale it.
    cycles : float
        Number of cycles in the demonstration (the default rollout length).
    dt : float
        Sample interval of the demonstration, seconds (the default rollout step).
    names, units : tuple of str, length n_dims
    regression : str
        How the weights were fitted (``ridge`` or ``lwr``), for the record.
    """

    weights: np.ndarray
    kernels: VonMisesKernels
    K: float
    D: float
    period: float
    anchor: np.ndarray
    amplitude: np.ndarray
    cycles: float
    dt: float
    names: tuple[str, ...]
    units: tuple[str, ...]
    regression: str = "ridge"

    @property
    def kind(self) -> str:
        return "rhythmic"

    @property
    def n_dims(self) -> int:
        return self.weights.shape[1]

    @property
    def n_kernels(self) -> int:
        return self.weights.shape[0]

    @property
    def tau(self) -> float:
        """Time constant ``T / (2 pi)`` of ``tau dphi/dt = 1``, seconds per radian."""
        return self.period / TWO_PI

    @property
    def duration(self) -> float:
        """Duration of the demonstration, ``cycles * period`` seconds."""
        return self.cycles * self.period

    def forcing(self, phi: np.ndarray) -> np.ndarray:
        """``f(phi) (n_steps, n_dims)`` at phases ``phi (n_steps,)``, radians."""
        return self.kernels.forcing(np.asarray(phi, dtype=float), self.weights)

    def to_mapping(self) -> dict:
        """Plain arrays, numbers and strings: what the HDF5 library stores."""
        return {
            "version": MAPPING_VERSION,
            "weights": np.array(self.weights, dtype=float),
            "centers": np.array(self.kernels.centers, dtype=float),
            "widths": np.array(self.kernels.widths, dtype=float),
            "K": float(self.K),
            "D": float(self.D),
            "period": float(self.period),
            "anchor": np.array(self.anchor, dtype=float),
            "amplitude": np.array(self.amplitude, dtype=float),
            "cycles": float(self.cycles),
            "dt": float(self.dt),
            "names": tuple(self.names),
            "units": tuple(self.units),
            "regression": self.regression,
        }

    @classmethod
    def from_mapping(cls, m, where: str = "") -> RhythmicDMP:
        """Rebuild from :meth:`to_mapping`'s output; DataError names what is wrong."""
        pre = f"{where}: " if where else ""
        required = "weights centers widths K D period anchor amplitude cycles dt names units"
        missing = [k for k in required.split() if k not in m]
        if missing:
            raise DataError(f"{pre}rhythmic primitive is missing {', '.join(missing)}")
        version = m.get("version", MAPPING_VERSION)
        if version != MAPPING_VERSION:
            raise DataError(f"{pre}unsupported rhythmic primitive version {version!r}")
        w = np.asarray(m["weights"], dtype=float)
        if w.ndim != 2 or w.shape[0] < 1 or w.shape[1] < 1:
            raise DataError(f"{pre}weights must have shape (n_kernels, n_dims), got {w.shape}")
        n_k, n_d = w.shape
        arrays = {}
        for key, shape in (
            ("centers", (n_k,)),
            ("widths", (n_k,)),
            ("anchor", (n_d,)),
            ("amplitude", (n_d,)),
        ):
            a = np.asarray(m[key], dtype=float)
            if a.shape != shape:
                raise DataError(f"{pre}{key} must have shape {shape}, got {a.shape}")
            arrays[key] = a
        if not all(np.isfinite(a).all() for a in (w, *arrays.values())):
            raise DataError(f"{pre}primitive contains NaN or inf")
        if (arrays["widths"] < 0).any():
            raise DataError(f"{pre}widths must be >= 0")
        names = tuple(str(x) for x in m["names"])
        units = tuple(str(x) for x in m["units"])
        if len(names) != n_d or len(units) != n_d:
            raise DataError(f"{pre}names and units must have {n_d} entries")
        try:
            scalars = {k: float(m[k]) for k in ("K", "D", "period", "cycles", "dt")}
        except (TypeError, ValueError):
            raise DataError(f"{pre}K, D, period, cycles and dt must be numbers") from None
        for k, v in scalars.items():
            if not np.isfinite(v) or v <= 0:
                raise DataError(f"{pre}{k} must be positive and finite, got {v!r}")
        return cls(
            weights=w,
            kernels=VonMisesKernels(arrays["centers"], arrays["widths"]),
            anchor=arrays["anchor"],
            amplitude=arrays["amplitude"],
            names=names,
            units=units,
            regression=str(m.get("regression", "ridge")),
            **scalars,
        )


# -- period estimation ------------------------------------------------------------------------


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


def _parabolic(y: np.ndarray, p: int) -> float:
    """Sub-sample offset of the peak of ``y`` at index p (parabola through 3 points)."""
    if p <= 0 or p >= y.shape[0] - 1:
        return 0.0
    a, b, c = y[p - 1], y[p], y[p + 1]
    den = a - 2.0 * b + c
    if den >= 0:
        return 0.0
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))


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
    4. Refinement: the peak is located to a fraction of a sample by parabolic
       interpolation, and so are the peaks at every multiple ``m T`` that overlaps the
       signal by at least one period; the period is the least-squares slope of their lags
       against m (weighted by the overlap), so it gets more precise with more cycles.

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
    lag1 = p + _parabolic(r, p)
    lags, ms, wts = [lag1], [1], [n - lag1]
    window = max(2, int(np.ceil(0.1 * lag1)))
    m = 2
    while m * lag1 <= n - 1 - lag1:
        c = int(round(m * lag1))
        lo, hi = max(1, c - window), min(n - 1, c + window + 1)
        k = lo + int(np.argmax(r[lo:hi]))
        lag = k + _parabolic(r, k)
        if r[k] >= 0.5 * r[p] and abs(lag / m - lag1) <= 0.05 * lag1:
            lags.append(lag)
            ms.append(m)
            wts.append(n - lag)
        m += 1
    lags_a, ms_a, w_a = np.array(lags), np.array(ms, dtype=float), np.array(wts)
    period_samples = float((w_a * ms_a * lags_a).sum() / (w_a * ms_a * ms_a).sum())
    return period_samples * dt


# -- learning ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Cycle:
    """What learning needs of one demonstration."""

    period: float
    anchor: np.ndarray
    amplitude: np.ndarray
    cycles: float
    dt: float


def _whole_cycle_stats(t: np.ndarray, y: np.ndarray, period: float):
    """Mean and ``sqrt(2) rms`` of ``y`` over the whole cycles from the first sample."""
    t = t - t[0]
    m = max(1, int(np.floor(t[-1] / period + 1e-9)))
    end = min(m * period, t[-1])
    inside = t < end
    ts = np.append(t[inside], end)
    ys = np.vstack([y[inside], [np.interp(end, t, y[:, j]) for j in range(y.shape[1])]])
    anchor = np.trapezoid(ys, ts, axis=0) / end
    amp = np.sqrt(2.0 * np.trapezoid((ys - anchor) ** 2, ts, axis=0) / end)
    amp[~(amp > 1e-12 * (1.0 + np.abs(anchor)))] = 1.0
    return anchor, amp


def _cycle(demo: Demo, period: float | None) -> _Cycle:
    if period is None:
        period = estimate_period(demo.t, demo.y, where=demo.source)
    elif demo.duration < period * (1 - 1e-9):
        where = f"{demo.source}: " if demo.source else ""
        raise DataError(
            f"{where}the demonstration ({demo.duration:.3g} s) is shorter than one period "
            f"({period:.3g} s)"
        )
    anchor, amp = _whole_cycle_stats(demo.t, demo.y, period)
    dt = float(np.median(np.diff(demo.t)))
    return _Cycle(period, anchor, amp, demo.duration / period, dt)


def _fourier(phi: np.ndarray, y: np.ndarray, n_harm: int) -> np.ndarray:
    """Least-squares Fourier coefficients ``c_k`` (n_harm + 1, n_dims), complex, of
    ``y(phi) ~ Re sum_k c_k exp(i k phi)``."""
    k = np.arange(n_harm + 1)
    A = np.hstack([np.cos(phi[:, None] * k), np.sin(phi[:, None] * k[1:])])
    coef = np.linalg.lstsq(A, y, rcond=None)[0]
    c = coef[: n_harm + 1].astype(complex)
    c[1:] -= 1j * coef[n_harm + 1 :]
    return c


def _phase_shift(ref: np.ndarray, other: np.ndarray) -> float:
    """``delta`` maximizing ``int ref(phi + delta) . other(phi) dphi``, radians in [0, 2 pi).

    Both are Fourier coefficient arrays (n_harm + 1, n_dims) of :func:`_fourier`.
    """
    n_harm = ref.shape[0] - 1
    cross = (ref * other.conj()).sum(axis=1)  # coefficient of exp(i k delta)
    size = max(1024, 8 * n_harm)
    spec = np.zeros(size // 2 + 1, dtype=complex)
    spec[1 : n_harm + 1] = cross[1:]
    corr = np.fft.irfft(spec, size) * size  # sum_k Re(cross_k e^{i k delta}), up to factors
    p = int(np.argmax(corr))
    ext = np.concatenate([corr[-1:], corr, corr[:1]])
    return float((p + _parabolic(ext, p + 1)) * TWO_PI / size) % TWO_PI


def _demo_phases(demo: Demo, cyc: _Cycle) -> np.ndarray:
    return TWO_PI * (demo.t - demo.t[0]) / cyc.period


def _harmonics(demo: Demo, cyc: _Cycle) -> int:
    per_cycle = cyc.period / cyc.dt
    return int(max(1, min(25, per_cycle // 4, demo.n_steps // 4)))


def learn_rhythmic(
    demos: Demo | Sequence[Demo],
    n_kernels: int = DEFAULT_KERNELS,
    *,
    period: float | None = None,
    K: float = DEFAULT_K,
    D: float | None = None,
    overlap: float = DEFAULT_OVERLAP,
    regression: str = "ridge",
    ridge: float = DEFAULT_RIDGE,
) -> RhythmicDMP:
    """Learn a rhythmic DMP from demonstrations of several cycles each.

    Parameters
    ----------
    demos : Demo or sequence of Demo
        Same dimension names. Each is fitted with its own period, anchor, amplitude and
        phase: the phases of later demos are aligned to the first's (circular
        cross-correlation of their Fourier series). The primitive's period, anchor,
        amplitude and cycles are the means.
    n_kernels : int
        Von Mises kernels per period.
    period : float, optional
        Period in seconds for every demo; estimated per demo with :func:`estimate_period`
        when not given.
    K, D : float
        Stiffness and damping (in phase units); D defaults to ``2 sqrt(K)``.
    overlap : float
        Height at which neighbouring kernels cross.
    regression : {"ridge", "lwr"}
        Global least squares with a tiny ridge on column-normalized regressors, or locally
        weighted regression per kernel (``w_i = sum psi_i f / sum psi_i``).
    ridge : float
        Ridge factor (``ridge`` regression only).

    Returns
    -------
    RhythmicDMP
    """
    demos = [demos] if isinstance(demos, Demo) else list(demos)
    if not demos:
        raise UsageError("no demonstrations to learn from")
    names = demos[0].names
    for d in demos[1:]:
        if d.names != names:
            raise DataError(
                f"{d.source or 'demonstration'}: dimensions {list(d.names)} differ from "
                f"{list(names)} of {demos[0].source or 'the first demonstration'}"
            )
    if regression not in REGRESSIONS:
        raise UsageError(f"unknown regression {regression!r} (known: {', '.join(REGRESSIONS)})")
    if not np.isfinite(K) or K <= 0:
        raise UsageError(f"K must be positive, got {K!r}")
    D = 2.0 * np.sqrt(K) if D is None else float(D)
    if not np.isfinite(D) or D <= 0:
        raise UsageError(f"D must be positive, got {D!r}")
    if period is not None:
        period = check_positive(period, "period")
    kernels = place_von_mises(n_kernels, overlap)

    cycles = [_cycle(d, period) for d in demos]
    phis, targets = [], []
    ref = None
    for d, cyc in zip(demos, cycles, strict=True):
        phi = _demo_phases(d, cyc)
        if ref is None:
            n_harm = _harmonics(d, cyc)
            ref = _fourier(phi, (d.y - cyc.anchor) / cyc.amplitude, n_harm)
        else:
            own = _fourier(phi, (d.y - cyc.anchor) / cyc.amplitude, ref.shape[0] - 1)
            phi = phi + _phase_shift(ref, own)
        tau = cyc.period / TWO_PI
        xd, xdd = velocity_acceleration(d.t, d.y)
        f = (tau * tau * xdd + D * tau * xd + K * (d.y - cyc.anchor)) / cyc.amplitude
        phis.append(np.mod(phi, TWO_PI))
        targets.append(f)
    phi = np.concatenate(phis)
    f = np.concatenate(targets)
    weights = _solve(kernels, phi, f, regression, ridge)
    return RhythmicDMP(
        weights=weights,
        kernels=kernels,
        K=float(K),
        D=D,
        period=float(np.mean([c.period for c in cycles])),
        anchor=np.mean([c.anchor for c in cycles], axis=0),
        amplitude=np.mean([c.amplitude for c in cycles], axis=0),
        cycles=float(np.mean([c.cycles for c in cycles])),
        dt=float(np.median([c.dt for c in cycles])),
        names=names,
        units=demos[0].units,
        regression=regression,
    )


def _solve(kernels: VonMisesKernels, phi, f, regression: str, ridge: float) -> np.ndarray:
    """Weights (n_kernels, n_dims) for targets ``f (n, d)`` at phases ``phi (n,)``."""
    phi_f = kernels.features(phi)
    if regression == "lwr":
        psi = kernels.activations(phi)
        return (psi.T @ f) / np.maximum(psi.sum(axis=0), np.finfo(float).tiny)[:, None]
    scale = np.sqrt((phi_f * phi_f).sum(axis=0))
    scale[scale == 0] = 1.0  # a kernel no sample reaches gets weight 0
    phin = phi_f / scale
    gram = phin.T @ phin
    gram[np.diag_indices_from(gram)] += ridge
    rhs = phin.T @ f
    try:
        L = np.linalg.cholesky(gram)
        u = np.linalg.solve(L.T, np.linalg.solve(L, rhs))
    except np.linalg.LinAlgError:
        u = np.linalg.lstsq(gram, rhs, rcond=None)[0]
    return u / scale[:, None]


# -- rollout ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class _UnitCycle:
    """The unit-amplitude limit cycle (anchor 0, r = 1) and homogeneous responses on a grid.

    ``x, v, a`` (n_steps, n_dims): position, velocity per s and acceleration per s^2 of the
    limit cycle ``L``. ``hom`` (3, n_steps, 2): x, v, a responses to a unit deviation in
    position (column 0) and in physical velocity (column 1) from it.
    """

    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    hom: np.ndarray


def _substeps(dmp: RhythmicDMP, h_out: float, n_out: int) -> int:
    """Sub-steps per output step: a step is at most a quarter of the narrowest kernel."""
    sub = int(np.ceil(h_out / (0.25 * dmp.kernels.phase_width())))
    return max(1, min(sub, max(1, 200_000 // n_out)))


def _propagate(K: float, D: float, h: float, z0: np.ndarray, bx: np.ndarray, bv: np.ndarray):
    """Solve ``z_{k+1} = Phi z_k + b_k`` exactly, vectorized over steps.

    ``z_k = Phi^k (z_0 + sum_{j<k} Phi^{-(j+1)} b_j)``: a cumulative sum, with the matrix
    powers in closed form (:func:`dmpctl.core.lti.expm_2x2`) and blocks that keep
    ``|Phi^-j|`` below ``e^30``.

    Parameters
    ----------
    z0 : array, shape (2, m)
        Initial (x, v) of m independent systems.
    bx, bv : array, shape (n_steps - 1, m)
        Step inputs of x and v.

    Returns
    -------
    x, v : arrays, shape (n_steps, m)
    """
    n, m = bx.shape[0] + 1, bx.shape[1]
    rate = 0.5 * D + np.sqrt(max(0.25 * D * D - K, 0.0))
    block = n - 1 if rate * h * (n - 1) <= 30.0 else max(1, int(30.0 / (rate * h)))
    x = np.empty((n, m))
    v = np.empty((n, m))
    x[0], v[0] = z0
    start = 0
    while start < n - 1:
        L = min(block, n - 1 - start)
        P = lti.expm_2x2(K, D, h * np.arange(-L, L + 1))  # P[L + j] = Phi^j
        inv = P[L - 1 :: -1]  # Phi^{-(j+1)}, j = 0..L-1
        fw = P[L + 1 :]
        b0, b1 = bx[start : start + L], bv[start : start + L]
        a0 = inv[:, 0, 0, None] * b0 + inv[:, 0, 1, None] * b1
        a1 = inv[:, 1, 0, None] * b0 + inv[:, 1, 1, None] * b1
        a0[0] += x[start]
        a1[0] += v[start]
        np.cumsum(a0, axis=0, out=a0)
        np.cumsum(a1, axis=0, out=a1)
        x[start + 1 : start + L + 1] = fw[:, 0, 0, None] * a0 + fw[:, 0, 1, None] * a1
        v[start + 1 : start + L + 1] = fw[:, 1, 0, None] * a0 + fw[:, 1, 1, None] * a1
        start += L
    return x, v


def _forced(dmp: RhythmicDMP, phase: float, h: float, n: int):
    """Forced response from rest ``x, v`` (n, d) and the forcing f (n, d) on ``u = h k``.

    The input ``f(phase + u)`` is represented by its cubic Hermite interpolant on each step
    (values and derivatives), whose response over a step is exact
    (:func:`dmpctl.core.lti.hermite_step`).
    """
    phi = phase + h * np.arange(n)
    f, df = dmp.kernels.forcing_and_derivative(phi, dmp.weights)
    K, D = dmp.K, dmp.D
    G = lti.hermite_step(K, D, h)
    bx = G[0, 0] * f[:-1] + G[0, 1] * df[:-1] + G[0, 2] * f[1:] + G[0, 3] * df[1:]
    bv = G[1, 0] * f[:-1] + G[1, 1] * df[:-1] + G[1, 2] * f[1:] + G[1, 3] * df[1:]
    x, v = _propagate(K, D, h, np.zeros((2, dmp.n_dims)), bx, bv)
    return x, v, f


def _limit_cycle_state(dmp: RhythmicDMP, phase: float) -> np.ndarray:
    """``z* = (x*, v*) (2, n_dims)`` of the unit limit cycle at ``phase`` (v in phase units).

    Over one period from rest the state reaches ``z(2 pi)``; the periodic solution has
    ``z* = Phi(2 pi) z* + z(2 pi)``.
    """
    m = max(64, int(np.ceil(TWO_PI / (0.25 * dmp.kernels.phase_width()))))
    x, v, _ = _forced(dmp, phase, TWO_PI / m, m + 1)
    Phi = lti.expm_2x2(dmp.K, dmp.D, np.array([TWO_PI]))[0]
    return np.linalg.solve(np.eye(2) - Phi, np.stack([x[-1], v[-1]]))


def _unit_cycle(dmp: RhythmicDMP, tau: float, t: np.ndarray, phase: float) -> _UnitCycle:
    n_out = t.shape[0]
    h_out = (t[1] - t[0]) / tau
    sub = _substeps(dmp, h_out, n_out)
    h = h_out / sub
    xf, vf, f = _forced(dmp, phase, h, (n_out - 1) * sub + 1)
    if sub > 1:
        xf, vf, f = xf[::sub], vf[::sub], f[::sub]
    u = h_out * np.arange(n_out)
    P = lti.expm_2x2(dmp.K, dmp.D, u)  # (n, 2, 2): columns respond to x(0) = 1, v(0) = 1
    zs = _limit_cycle_state(dmp, phase)
    K, D = dmp.K, dmp.D
    x = xf + P[:, 0, 0, None] * zs[0] + P[:, 0, 1, None] * zs[1]
    v = vf + P[:, 1, 0, None] * zs[0] + P[:, 1, 1, None] * zs[1]
    a = -K * x - D * v + f
    hom = np.empty((3, n_out, 2))
    hom[0] = P[:, 0, :]
    hom[1] = P[:, 1, :] / tau
    hom[2] = (-K * P[:, 0, :] - D * P[:, 1, :]) / tau**2
    hom[:, :, 1] *= tau  # a physical velocity v0 is the phase-unit velocity tau v0
    return _UnitCycle(x, v / tau, a / tau**2, hom)


def _timing(dmp: RhythmicDMP, duration, n_cycles, period, dt):
    period = dmp.period if period is None else check_positive(period, "period")
    if duration is not None and n_cycles is not None:
        raise UsageError("give duration or n_cycles, not both")
    if duration is None:
        n_cycles = dmp.cycles if n_cycles is None else check_positive(n_cycles, "n_cycles")
        duration = n_cycles * period
    duration = check_positive(duration, "duration")
    dt = dmp.dt if dt is None else check_positive(dt, "dt")
    from dmpctl.core.integrate import time_grid

    return period, time_grid(duration, dt)


def _amplitudes(dmp: RhythmicDMP, amplitude, what: str) -> np.ndarray:
    """Per-run amplitude factors (n_runs, n_dims) times the learned amplitude."""
    if amplitude is None:
        return dmp.amplitude[None]
    a = np.asarray(amplitude, dtype=float)
    if a.ndim == 0:
        a = np.full((1, dmp.n_dims), float(a))
    elif a.ndim == 1 and what == "amplitudes":
        a = a[:, None] * np.ones(dmp.n_dims)  # one factor per run
    a = check_batch(a, dmp.n_dims, what)
    return a * dmp.amplitude


def _combine(dmp, uc: _UnitCycle, tau, anchors, amps, x0, v0) -> np.ndarray:
    """States (3, n_runs, n_steps, n_dims) for per-run anchors, amplitudes and starts."""
    R = max(anchors.shape[0], amps.shape[0], 1 if x0 is None else x0.shape[0])
    R = max(R, 1 if v0 is None else v0.shape[0])
    out = np.empty((3, R, uc.x.shape[0], dmp.n_dims))
    for k, L in enumerate((uc.x, uc.v, uc.a)):
        out[k] = amps[:, None, :] * L[None]
    out[0] += anchors[:, None, :]
    if x0 is not None or v0 is not None:
        # Deviation of the start from the (scaled) limit cycle at t = 0.
        start_x = anchors + amps * uc.x[0]
        start_v = amps * uc.v[0]
        dx = np.zeros((R, dmp.n_dims)) if x0 is None else x0 - start_x
        if v0 is None:
            v0 = np.zeros((R, dmp.n_dims)) if x0 is not None else start_v
        dv = v0 - start_v
        for k in range(3):
            out[k] += uc.hom[k, None, :, 0, None] * dx[:, None, :]
            out[k] += uc.hom[k, None, :, 1, None] * dv[:, None, :]
    return out


def rollout_rhythmic(
    dmp: RhythmicDMP,
    *,
    duration: float | None = None,
    n_cycles: float | None = None,
    amplitude=None,
    period: float | None = None,
    anchor=None,
    x0=None,
    v0=None,
    phase: float = 0.0,
    dt: float | None = None,
) -> Trajectory:
    """Roll out a rhythmic DMP exactly, with a new amplitude, period or anchor if given.

    Parameters
    ----------
    duration : float, optional
        Seconds to roll out; or
    n_cycles : float, optional
        Number of periods to roll out (default: as many as the demonstration had).
    amplitude : float or array, shape (n_dims,), optional
        Factor on the learned amplitude (1, the default, is the demonstrated size); the
        limit cycle about the anchor scales by exactly this factor.
    period : float, optional
        New period, seconds (default: the learned one); the limit cycle is stretched in time.
    anchor : array, shape (n_dims,), optional
        New centre of oscillation (default: the learned one).
    x0, v0 : array, shape (n_dims,), optional
        Start position and velocity (per second). Without either the rollout starts on the
        limit cycle; ``x0`` without ``v0`` starts at rest at x0; ``v0`` alone starts at
        the limit cycle's position. The motion converges onto the limit cycle.
    phase : float
        Phase at t = 0, radians (0: where the demonstration started).
    dt : float, optional
        Output step, seconds (default: the demonstration's; adjusted to land on the
        duration).

    Returns
    -------
    Trajectory
        x, v, a of shape (n_steps, n_dims).
    """
    n_d = dmp.n_dims
    anchors = dmp.anchor[None] if anchor is None else check_vector(anchor, n_d, "anchor")[None]
    amps = _amplitudes(dmp, amplitude, "amplitude")
    x0 = None if x0 is None else check_vector(x0, n_d, "x0")[None]
    v0 = None if v0 is None else check_vector(v0, n_d, "v0")[None]
    period, t = _timing(dmp, duration, n_cycles, period, dt)
    tau = period / TWO_PI
    uc = _unit_cycle(dmp, tau, t, float(phase))
    st = _combine(dmp, uc, tau, anchors, amps, x0, v0)
    return Trajectory(t, st[0, 0], st[1, 0], st[2, 0], dmp.names)


def rollout_rhythmic_batch(
    dmp: RhythmicDMP,
    *,
    anchors=None,
    amplitudes=None,
    x0=None,
    v0=None,
    duration: float | None = None,
    n_cycles: float | None = None,
    period: float | None = None,
    phase: float = 0.0,
    dt: float | None = None,
) -> BatchTrajectory:
    """Many rollouts at one period: per-run anchors, amplitudes and starts.

    Parameters
    ----------
    anchors : array, shape (n_runs, n_dims) or (n_dims,), optional
    amplitudes : array, shape (n_runs,) or (n_runs, n_dims), optional
        Factors on the learned amplitude, one per run or per run and dimension.
    x0, v0 : array, shape (n_runs, n_dims) or (n_dims,), optional
        As in :func:`rollout_rhythmic`.
    duration, n_cycles, period, phase, dt
        As in :func:`rollout_rhythmic`, shared by every run.

    Returns
    -------
    BatchTrajectory
        x, v, a of shape (n_runs, n_steps, n_dims).
    """
    n_d = dmp.n_dims
    anc = dmp.anchor[None] if anchors is None else check_batch(anchors, n_d, "anchors")
    amps = _amplitudes(dmp, amplitudes, "amplitudes")
    x0 = None if x0 is None else check_batch(x0, n_d, "x0")
    v0 = None if v0 is None else check_batch(v0, n_d, "v0")
    sizes = {a.shape[0] for a in (anc, amps, x0, v0) if a is not None and a.shape[0] != 1}
    if len(sizes) > 1:
        raise UsageError(f"anchors, amplitudes, x0 and v0 have different numbers of runs: {sizes}")
    R = sizes.pop() if sizes else 1
    anc = np.broadcast_to(anc, (R, n_d))
    amps = np.broadcast_to(amps, (R, n_d))
    x0 = None if x0 is None else np.broadcast_to(x0, (R, n_d))
    v0 = None if v0 is None else np.broadcast_to(v0, (R, n_d))
    period, t = _timing(dmp, duration, n_cycles, period, dt)
    tau = period / TWO_PI
    uc = _unit_cycle(dmp, tau, t, float(phase))
    st = _combine(dmp, uc, tau, anc, amps, x0, v0)
    return BatchTrajectory(t, st[0], st[1], st[2], dmp.names)


# -- quality ----------------------------------------------------------------------------------


def demo_phase(dmp: RhythmicDMP, demo: Demo, period: float, anchor, amplitude) -> float:
    """Phase (radians) of the limit cycle at the demo's first sample, by alignment.

    The demo, centred on ``anchor`` and divided by ``amplitude`` (n_dims,), is compared
    with the unit limit cycle by circular cross-correlation of Fourier series.
    """
    cyc = _Cycle(
        period, anchor, amplitude, demo.duration / period, float(np.median(np.diff(demo.t)))
    )
    n_harm = _harmonics(demo, cyc)
    m = 8 * n_harm + 64
    grid = TWO_PI * np.arange(m) / m
    tau = 1.0 / 1.0  # phase units: one radian per second on this grid
    lc = _unit_cycle(dmp, tau, grid, 0.0).x
    ref = _fourier(grid, lc, n_harm)
    own = _fourier(_demo_phases(demo, cyc), (demo.y - anchor) / amplitude, n_harm)
    return _phase_shift(ref, own)


def rhythmic_reproduction_error(
    dmp: RhythmicDMP, demo: Demo, period: float | None = None
) -> FitQuality:
    """Errors of the limit cycle against a demonstration, at the demo's own meta-parameters.

    The demo's period (``period``, else :func:`estimate_period`), anchor and amplitude are
    measured as in learning and its phase is found by :func:`demo_phase`; the limit cycle
    with these is compared with every sample (linear interpolation for a non-uniform grid).
    ``final_error`` is the largest deviation at the last sample.
    """
    cyc = _cycle(demo, period)
    amp = cyc.amplitude / dmp.amplitude
    phase = demo_phase(dmp, demo, cyc.period, cyc.anchor, cyc.amplitude)
    t = demo.t - demo.t[0]
    T = float(t[-1])
    traj = rollout_rhythmic(
        dmp,
        duration=T,
        amplitude=amp,
        period=cyc.period,
        anchor=cyc.anchor,
        phase=phase,
        dt=T / (demo.n_steps - 1),
    )
    x = traj.x
    if traj.n_steps != demo.n_steps or not np.allclose(traj.t, t, rtol=0, atol=1e-9 * T):
        x = np.stack([np.interp(t, traj.t, traj.x[:, i]) for i in range(dmp.n_dims)], axis=1)
    err = x - demo.y
    return FitQuality(
        rmse=float(np.sqrt(np.mean(err * err))),
        max_error=float(np.abs(err).max()),
        final_error=float(np.abs(err[-1]).max()),
    )
