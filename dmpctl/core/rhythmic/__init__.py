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

Learning (:func:`learn_rhythmic`): the period T comes from :func:`estimate_period` unless
given; the anchor g is the mean over whole cycles, the learned amplitude
``r0 = sqrt(2) rms(y - g)`` per dimension (the amplitude of a sinusoid; 1 for a dimension
that does not move). The limit cycle is linear in the weights, ``L = sum_i w_i R_i`` with
``R_i`` the periodic response to the i-th normalized basis function, so the weights are the
least-squares fit of ``R w`` to ``(y - g) / r0`` at the phases ``2 pi (t - t_0) / T`` of
every sample of every cycle of every demonstration: a fit in position space, with no
numerical derivatives (the classical fit of ``f_target = (tau^2 y'' + D tau y' + K (y - g))
/ r0`` by locally weighted regression is available as ``regression="lwr"``). Rollouts take
the amplitude as a factor of r0, so 1 is the demonstrated size.

Rollout (:func:`rollout_rhythmic`), exact up to interpolation at ~1e-13: the limit cycle L
and its derivatives are computed once per primitive in the Fourier domain,
``L_k = F_k / (K - k^2 + i D k)`` from f on 2048 or more phases per period (f is smooth, so
its spectrum vanishes far below that), and read at the rollout's phases by quintic Hermite
interpolation; a start off the limit cycle adds the exact homogeneous response
``exp(A u) (z_0 - z*(phi_0))`` (:func:`dmpctl.core.lti.expm_2x2`). Without a start state the
rollout starts on the limit cycle. The cost is a few operations per output sample, whatever
the kernels.

Conventions: times in seconds, phases in radians, amplitudes as factors of the learned r0.
The primitive's arrays must not be modified in place (the limit-cycle table is cached on it).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core import lti
from dmpctl.core.demo import Demo
from dmpctl.core.derivatives import velocity_acceleration
from dmpctl.core.discrete.fit import DEFAULT_K, DEFAULT_RIDGE
from dmpctl.core.quality import FitQuality
from dmpctl.core.trajectory import BatchTrajectory, Trajectory
from dmpctl.core.validation import (
    check_batch,
    check_positions,
    check_positive,
    check_times,
    check_vector,
)
from dmpctl.errors import DataError, DmpctlWarning, UsageError

MAPPING_VERSION = 1
TWO_PI = 2.0 * np.pi
#: Default number of kernels per period.
DEFAULT_KERNELS = 50
#: Default height at which neighbouring kernels cross. Wider than the discrete default:
#: the limit cycle is fitted in position space, where smooth overlapping kernels
#: reproduce smooth cycles far better (wiping demo, 50 kernels: RMSE 2.6e-5 m at 0.5,
#: 5e-7 m at 0.8) while the weights stay close to the forcing term's values.
DEFAULT_RHYTHMIC_OVERLAP = 0.8
#: The period estimate needs a repetition at least this similar (normalized autocorrelation).
MIN_CORRELATION = 0.5
#: And at least this many cycles in the demonstration.
MIN_CYCLES = 2.0
REGRESSIONS = ("ridge", "lwr")
#: Samples left out of the regression at each end of a demonstration (see learn_rhythmic).
EDGE = 2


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

    def _window(self) -> int | None:
        """Half-width W (in kernels) of the neighbourhood that matters, or None (dense).

        For equally spaced centers with equal widths h, the nearest kernel is at most
        ``pi / N`` away, and a kernel further than ``d*`` with
        ``1 - cos d* = (1 - cos(pi / N)) + 36 / h`` has less than ``exp(-36)`` of its
        activation: the 2 W + 1 nearest kernels give the same forcing term as all of them.
        """
        n = self.n_kernels
        if n < 8 or not np.all(self.widths == self.widths[0]) or self.widths[0] <= 0:
            return None
        spacing = TWO_PI / n
        c = self.centers
        if np.abs(np.diff(c) - spacing).max() > 1e-12 or abs(c[0]) > 1e-12:
            return None
        h = float(self.widths[0])
        arg = np.cos(np.pi / n) - 36.0 / h
        if arg <= -1.0:
            return None
        w = int(np.ceil(np.arccos(arg) / spacing))
        return w if 2 * w + 1 < n else None

    def _relative(self, phi: np.ndarray, derivative: bool = False, window: int | None = None):
        """``psi / max_i psi`` (n_steps, m), ``d/dphi`` of it if asked, and the nearest kernel.

        Only ratios of activations matter to the normalized forcing term; dividing by the
        largest keeps narrow kernels from underflowing. Ratios below ``exp(-36)`` are set
        to 0 (continuously). With ``window`` W only the 2 W + 1 kernels nearest each phase
        are evaluated (m = 2 W + 1, columns for the kernels ``near - W .. near + W`` modulo
        N, ``near`` (n_steps,) returned); otherwise all (m = n_kernels, ``near`` None).
        """
        phi = np.asarray(phi, dtype=float)
        if window is None:
            near = None
            ref = phi
            cc, sc = np.cos(self.centers), np.sin(self.centers)
            h = self.widths
        else:
            # Kernel near + o (o = -W..W) of equally spaced centers j 2 pi / N:
            # phi - c = r - o 2 pi / N with r = phi - near 2 pi / N.
            n = self.n_kernels
            k = np.rint(phi * (n / TWO_PI))
            ref = phi - k * (TWO_PI / n)
            near = np.mod(k.astype(np.int64), n)
            offsets = (TWO_PI / n) * np.arange(-window, window + 1)
            cc, sc = np.cos(offsets), np.sin(offsets)
            h = self.widths[0]
        phi = ref
        cp, sp = np.cos(phi)[:, None], np.sin(phi)[:, None]
        # cos(phi - c) = cos phi cos c + sin phi sin c
        e = cp * cc + sp * sc
        e -= 1.0
        e *= h  # h (cos(phi - c) - 1) <= 0
        e -= e.max(axis=1, keepdims=True)
        np.maximum(e, -36.0, out=e)
        psi = np.exp(e)
        psi -= np.exp(-36.0)
        np.maximum(psi, 0.0, out=psi)
        if not derivative:
            return psi, None, near
        # d/dphi exp(h (cos(phi - c) - 1)) = -h sin(phi - c) psi
        sin_diff = sp * cc - cp * sc
        return psi, -h * sin_diff * psi, near

    def features(self, phi: np.ndarray) -> np.ndarray:
        """Regressors ``psi_i / sum_j psi_j``, shape (n_steps, n_kernels): ``f = features @ w``."""
        psi, _, _ = self._relative(phi)
        psi /= psi.sum(axis=1, keepdims=True)
        return psi

    def forcing(self, phi: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``f(phi) (n_steps, n_dims)`` for ``weights (n_kernels, n_dims)``."""
        return self.forcing_and_derivative(phi, weights, derivative=False)[0]

    def forcing_and_derivative(
        self, phi: np.ndarray, weights: np.ndarray, derivative: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """``f(phi)`` and ``df/dphi``, each (n_steps, n_dims).

        With ``N = sum w_i psi_i`` and ``S = sum psi_i``: ``f = N / S`` and
        ``f' = (N' - f S') / S``. Only the kernels near each phase are evaluated when the
        others are negligible (see :meth:`_window`).
        """
        window = self._window()
        psi, dpsi, near = self._relative(phi, derivative, window)
        n_d = weights.shape[1]
        wa = np.empty((weights.shape[0], n_d + 1))
        wa[:, :n_d] = weights
        wa[:, n_d] = 1.0  # the last column of each product is the plain sum
        if near is None:
            a = psi @ wa
            b = None if dpsi is None else dpsi @ wa
        else:
            # Rows near - W .. near + W of the weights (wrapped), gathered as one window view.
            ext = np.concatenate([wa[-window:], wa, wa[:window]])
            wg = np.lib.stride_tricks.sliding_window_view(ext, 2 * window + 1, axis=0)[near]
            a = np.einsum("nk,ndk->nd", psi, wg)
            b = None if dpsi is None else np.einsum("nk,ndk->nd", dpsi, wg)
        total = a[:, n_d : n_d + 1]
        f = a[:, :n_d] / total
        if b is None:
            return f, None
        df = (b[:, :n_d] - f * b[:, n_d : n_d + 1]) / total
        return f, df

    def phase_width(self) -> float:
        """Standard deviation ``1 / sqrt(max h)`` of the narrowest kernel, radians."""
        h = float(np.max(self.widths)) if self.n_kernels else 0.0
        return 1.0 / np.sqrt(h) if h > 0 else TWO_PI


def place_von_mises(n_kernels: int, overlap: float = DEFAULT_RHYTHMIC_OVERLAP) -> VonMisesKernels:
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
    period = float((w_a * ms_a * lags_a).sum() / (w_a * ms_a * ms_a).sum()) * dt
    return _refine_period(t - t[0], y - y.mean(axis=0), period, dt)


def _lstsq(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least squares by the normal equations (well-conditioned Fourier designs only).

    Far cheaper than SVD-based ``numpy.linalg.lstsq`` for these tall, thin matrices.
    """
    gram = A.T @ A
    gram[np.diag_indices_from(gram)] *= 1.0 + 1e-12
    try:
        L = np.linalg.cholesky(gram)
        return np.linalg.solve(L.T, np.linalg.solve(L, A.T @ y))
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(A, y, rcond=None)[0]


def _fourier_design(phi: np.ndarray, n_harm: int) -> np.ndarray:
    """Columns ``1, cos(k phi), sin(k phi)`` for k = 1..n_harm, shape (n, 2 n_harm + 1).

    The harmonics are powers of ``exp(i phi)`` (a cumulative product: one complex
    multiplication per entry instead of a cos and a sin).
    """
    n = phi.shape[0]
    z = np.cumprod(np.broadcast_to(np.exp(1j * phi)[:, None], (n, n_harm)), axis=1)
    A = np.empty((n, 2 * n_harm + 1))
    A[:, 0] = 1.0
    A[:, 1 : n_harm + 1] = z.real
    A[:, n_harm + 1 :] = z.imag
    return A


def _harmonic_residual(t: np.ndarray, x: np.ndarray, period: float, n_harm: int) -> float:
    """Residual sum of squares of the best Fourier series of period ``period`` (n_harm terms)."""
    A = _fourier_design((TWO_PI / period) * t, n_harm)
    r = x - A @ _lstsq(A, x)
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
    coef = _lstsq(_fourier_design(phi, n_harm), y)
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
    overlap: float = DEFAULT_RHYTHMIC_OVERLAP,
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
        shape = (d.y - cyc.anchor) / cyc.amplitude
        if ref is None:
            ref = _fourier(phi, shape, _harmonics(d, cyc))
        else:
            phi = phi + _phase_shift(ref, _fourier(phi, shape, ref.shape[0] - 1))
        if regression == "lwr":
            tau = cyc.period / TWO_PI
            xd, xdd = velocity_acceleration(d.t, d.y)
            target = (tau * tau * xdd + D * tau * xd + K * (d.y - cyc.anchor)) / cyc.amplitude
            # One-sided differences at the ends are far less accurate than the central
            # ones (and cycles repeat anyway): the EDGE samples at each end are left out.
            keep = slice(EDGE, d.n_steps - EDGE) if d.n_steps > 4 * EDGE + 8 else slice(None)
            phi, target = phi[keep], target[keep]
        else:
            target = shape
        phis.append(np.mod(phi, TWO_PI))
        targets.append(target)
    phi = np.concatenate(phis)
    target = np.concatenate(targets)
    _warn_phase_gaps(phi, kernels, demos)
    if regression == "lwr":
        psi = kernels.activations(phi)
        weights = (psi.T @ target) / np.maximum(psi.sum(axis=0), np.finfo(float).tiny)[:, None]
    else:
        weights = _ridge(_limit_cycle_regressors(kernels, K, D, phi), target, ridge)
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


def _table_size(sigma: float) -> int:
    """Phases per period of the periodic tables: a power of two, at least 1024 and 20 per
    kernel standard deviation ``sigma`` (quintic interpolation error ~1e-15 relative)."""
    return 1 << int(np.ceil(np.log2(max(1024.0, 40.0 * np.pi / sigma))))


def _periodic_response(b: np.ndarray, K: float, D: float, n_deriv: int) -> np.ndarray:
    """Limit cycle of ``x'' + D x' + K x = b(phi)`` and its derivatives, on the same grid.

    Parameters
    ----------
    b : array, shape (M, m)
        A 2 pi-periodic input on ``phi_j = 2 pi j / M``.
    n_deriv : int
        Highest derivative (in phi) wanted.

    Returns
    -------
    array, shape (n_deriv + 1, M, m)
        ``d^k x / dphi^k``: in the Fourier domain ``X_k = B_k / (K - k^2 + i D k)``
        and each derivative multiplies by ``i k`` (the Nyquist term is dropped).
    """
    M = b.shape[0]
    k = np.arange(M // 2 + 1)
    spec = np.fft.rfft(b, axis=0) / (K - k * k + 1j * D * k)[:, None]
    spec[-1] = 0.0
    out = np.empty((n_deriv + 1,) + b.shape)
    ik = (1j * k)[:, None]
    for j in range(n_deriv + 1):
        out[j] = np.fft.irfft(spec, M, axis=0)
        spec = spec * ik
    return out


def _periodic_hermite(table: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Quintic Hermite interpolation of a periodic function from value, first and second
    derivative tables ``table (3, M, ...)`` on ``2 pi j / M``, at phases ``phi (n, ...)``.

    Returns an array of shape ``phi.shape + table.shape[2:]`` when phi has one axis more
    than needed, or broadcasts ``phi (n, m)`` against ``table (3, M, m)`` element-wise.
    """
    M = table.shape[1]
    h = TWO_PI / M
    x = np.mod(phi, TWO_PI) * (M / TWO_PI)
    j = np.floor(x).astype(np.int64)
    s = x - j
    j %= M
    j1 = (j + 1) % M
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
    h1 = (s - 6 * s3 + 8 * s4 - 3 * s5) * h
    h2 = (0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5) * h * h
    h3 = 10 * s3 - 15 * s4 + 6 * s5
    h4 = (-4 * s3 + 7 * s4 - 3 * s5) * h
    h5 = (0.5 * s3 - s4 + 0.5 * s5) * h * h
    if phi.ndim == table.ndim - 1:  # one phase per column: gather element-wise
        cols = np.arange(table.shape[2])
        t0, t1, t2 = table[0], table[1], table[2]
        return (
            h0 * t0[j, cols] + h1 * t1[j, cols] + h2 * t2[j, cols]
            + h3 * t0[j1, cols] + h4 * t1[j1, cols] + h5 * t2[j1, cols]
        )  # fmt: skip
    ex = (slice(None),) + (None,) * (table.ndim - 2)
    t0, t1, t2 = table[0], table[1], table[2]
    return (
        h0[ex] * t0[j] + h1[ex] * t1[j] + h2[ex] * t2[j]
        + h3[ex] * t0[j1] + h4[ex] * t1[j1] + h5[ex] * t2[j1]
    )  # fmt: skip


def _warn_phase_gaps(phi: np.ndarray, kernels: VonMisesKernels, demos: Sequence[Demo]) -> None:
    """Warn if the samples leave a gap in the phase wider than the kernel spacing.

    There the cycle is not determined by the data (e.g. 100 samples at 10 Hz of a 0.85 s
    period fall on only 17 distinct phases); fewer kernels or more samples fix it.
    """
    n = kernels.n_kernels
    if n < 2:
        return
    p = np.sort(phi)
    gaps = np.diff(np.append(p, p[0] + TWO_PI))
    k = int(np.argmax(gaps))
    spacing = TWO_PI / n
    if gaps[k] > spacing:
        where = demos[0].source or "demonstration"
        warnings.warn(
            f"{where}: the samples leave a gap of {gaps[k]:.3g} rad in the phase (at "
            f"{p[k]:.3g} rad), wider than the spacing of the {n} kernels ({spacing:.3g} rad): "
            "the cycle is not determined there; use fewer kernels or more samples",
            DmpctlWarning,
            stacklevel=3,
        )


def _limit_cycle_regressors(kernels: VonMisesKernels, K: float, D: float, phi) -> np.ndarray:
    """``R_i(phi)`` (n, n_kernels): the limit cycle of ``x'' + D x' + K x = b_i(phi)``.

    ``b_i = psi_i / sum_j psi_j`` is the i-th normalized basis function; the limit cycle of
    the rhythmic DMP with weights w is ``L(phi) = sum_i w_i R_i(phi)``, so least squares on
    R fits the demonstrated positions directly (no numerical derivatives). With equally
    spaced centers of equal width ``b_i(phi) = b_0(phi - c_i)``, so one response ``R_0`` is
    computed (:func:`_periodic_response`) and read at ``phi - c_i`` by quintic Hermite
    interpolation.
    """
    M = _table_size(kernels.phase_width())
    grid = TWO_PI * np.arange(M) / M
    b0 = kernels.features(grid)[:, :1]
    R0 = _periodic_response(b0, K, D, 2)
    return _periodic_hermite(R0[:, :, 0], phi[:, None] - kernels.centers[None, :])


def _ridge(A: np.ndarray, target: np.ndarray, ridge: float) -> np.ndarray:
    """``argmin ||A w - target||^2 + ridge ||S w||^2`` on column-normalized regressors."""
    scale = np.sqrt((A * A).sum(axis=0))
    scale[scale == 0] = 1.0  # a kernel no sample reaches gets weight 0
    An = A / scale
    gram = An.T @ An
    gram[np.diag_indices_from(gram)] += ridge
    rhs = An.T @ target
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


def cycle_table(dmp: RhythmicDMP) -> np.ndarray:
    """The unit limit cycle ``L`` and its first four phase derivatives, (5, M, n_dims).

    ``L`` is the periodic solution of ``L'' + D L' + K L = f(phi)`` (anchor 0, amplitude
    1), computed exactly in the Fourier domain from f on M phases (:func:`_periodic_response`).
    It depends on the weights, kernels, K and D only, so it is computed once per primitive
    (cached on it) and read by every rollout by quintic Hermite interpolation.
    """
    table = dmp.__dict__.get("_cycle_table")
    if table is None:
        M = _table_size(dmp.kernels.phase_width())
        grid = TWO_PI * np.arange(M) / M
        table = _periodic_response(dmp.forcing(grid), dmp.K, dmp.D, 4)
        table.setflags(write=False)
        dmp.__dict__["_cycle_table"] = table  # a cache: not a field, frozen or not
    return table


def _unit_cycle(dmp: RhythmicDMP, tau: float, t: np.ndarray, phase: float) -> _UnitCycle:
    """The limit cycle from ``phase`` at times t for time constant tau, and the homogeneous
    responses ``exp(A u)`` (:func:`dmpctl.core.lti.expm_2x2`), ``u = t / tau``."""
    table = cycle_table(dmp)
    u = t / tau
    phi = phase + u
    x = _periodic_hermite(table[0:3], phi)
    v = _periodic_hermite(table[1:4], phi)
    a = _periodic_hermite(table[2:5], phi)
    K, D = dmp.K, dmp.D
    P = lti.expm_2x2(K, D, u)  # (n, 2, 2): columns respond to x(0) = 1, v(0) = 1
    hom = np.empty((3, t.shape[0], 2))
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
    from dmpctl.core.discrete.rollout import time_grid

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
    dt = float(np.median(np.diff(demo.t)))
    cyc = _Cycle(period, anchor, amplitude, demo.duration / period, dt)
    n_harm = _harmonics(demo, cyc)
    table = cycle_table(dmp)[0]
    M = table.shape[0]
    spec = np.fft.rfft(table, axis=0)[: n_harm + 1] * (2.0 / M)
    spec[0] *= 0.5
    ref = spec  # c_k of L(phi) = Re sum c_k exp(i k phi)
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
