"""Fourier series of periodic signals: least-squares coefficients and phase alignment.

A signal sampled at phases ``phi`` (radians) is fitted by

    y(phi) ~ Re sum_{k=0..n} c_k exp(i k phi),

and two such series are aligned by the shift ``delta`` that maximizes their circular
cross-correlation ``int ref(phi + delta) . other(phi) dphi``.
"""

from __future__ import annotations

import numpy as np

from dmpctl.core.rhythmic.defaults import TWO_PI


def parabolic(y: np.ndarray, p: int) -> float:
    """Sub-sample offset of the peak of ``y`` at index p (parabola through 3 points)."""
    if p <= 0 or p >= y.shape[0] - 1:
        return 0.0
    a, b, c = y[p - 1], y[p], y[p + 1]
    den = a - 2.0 * b + c
    if den >= 0:
        return 0.0
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))


def lstsq(A: np.ndarray, y: np.ndarray) -> np.ndarray:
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


def fourier_design(phi: np.ndarray, n_harm: int) -> np.ndarray:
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


def fourier(phi: np.ndarray, y: np.ndarray, n_harm: int) -> np.ndarray:
    """Least-squares Fourier coefficients ``c_k`` (n_harm + 1, n_dims), complex, of
    ``y(phi) ~ Re sum_k c_k exp(i k phi)``."""
    coef = lstsq(fourier_design(phi, n_harm), y)
    c = coef[: n_harm + 1].astype(complex)
    c[1:] -= 1j * coef[n_harm + 1 :]
    return c


def phase_shift(ref: np.ndarray, other: np.ndarray) -> float:
    """``delta`` maximizing ``int ref(phi + delta) . other(phi) dphi``, radians in [0, 2 pi).

    Both are Fourier coefficient arrays (n_harm + 1, n_dims) of :func:`fourier`.
    """
    n_harm = ref.shape[0] - 1
    cross = (ref * other.conj()).sum(axis=1)  # coefficient of exp(i k delta)
    size = max(1024, 8 * n_harm)
    spec = np.zeros(size // 2 + 1, dtype=complex)
    spec[1 : n_harm + 1] = cross[1:]
    corr = np.fft.irfft(spec, size) * size  # sum_k Re(cross_k e^{i k delta}), up to factors
    p = int(np.argmax(corr))
    ext = np.concatenate([corr[-1:], corr, corr[:1]])
    return float((p + parabolic(ext, p + 1)) * TWO_PI / size) % TWO_PI
