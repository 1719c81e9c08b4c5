"""Periodic solutions of ``x'' + D x' + K x = b(phi)`` on a phase grid, and reading them.

A 2 pi-periodic input has exactly one periodic response, computed exactly in the Fourier
domain, ``X_k = B_k / (K - k^2 + i D k)`` (:func:`periodic_response`), on M phases per
period; tables of it and its phase derivatives are read at any phase by quintic Hermite
interpolation (:func:`periodic_hermite`).
"""

from __future__ import annotations

import numpy as np

from dmpctl.core.rhythmic.defaults import TWO_PI


def table_size(sigma: float) -> int:
    """Phases per period of the periodic tables: a power of two, at least 1024 and 20 per
    kernel standard deviation ``sigma`` (quintic interpolation error ~1e-15 relative)."""
    return 1 << int(np.ceil(np.log2(max(1024.0, 40.0 * np.pi / sigma))))


def periodic_response(b: np.ndarray, K: float, D: float, n_deriv: int) -> np.ndarray:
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


def periodic_hermite(table: np.ndarray, phi: np.ndarray) -> np.ndarray:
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
