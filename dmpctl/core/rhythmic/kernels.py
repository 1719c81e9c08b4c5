"""Von Mises kernels on the phase circle: the basis of a rhythmic forcing term.

``psi_i(phi) = exp(h_i (cos(phi - c_i) - 1))`` with centers ``c_i = 2 pi i / N`` equally
spaced on [0, 2 pi), and the normalized forcing term

    f(phi) = sum_i w_i psi_i(phi) / sum_i psi_i(phi).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.rhythmic.defaults import DEFAULT_RHYTHMIC_OVERLAP, TWO_PI
from dmpctl.errors import UsageError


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
