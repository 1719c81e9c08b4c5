"""Gaussian kernels on the phase and the normalized forcing term.

``psi_i(s) = exp(-h_i (s - c_i)^2)`` and

    f(s) = sum_i w_i psi_i(s) s / sum_i psi_i(s)            (review, eq. 2)

Kernel placement is a registry of strategies (``PLACEMENTS``): each maps a
number of kernels and the phase constant to centers and widths. The chosen
centers and widths are part of the learned primitive, so a strategy may depend
on the data (see ``optimized`` placement) without affecting rollout.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dmpctl.errors import UsageError

#: Neighbouring kernels cross at this fraction of their peak by default.
DEFAULT_OVERLAP = 0.5


@dataclass(frozen=True)
class Kernels:
    """Kernel centers ``c (n_kernels,)`` and widths ``h (n_kernels,)`` on the phase."""

    centers: np.ndarray
    widths: np.ndarray
    placement: str = "time"

    @property
    def n_kernels(self) -> int:
        return self.centers.shape[0]

    def _exponents(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``diff = s - c`` and ``e = h (s - c)^2``, both (n_steps, n_kernels)."""
        diff = s[:, None] - self.centers[None, :]
        e = diff * diff
        e *= self.widths[None, :]
        return diff, e

    def activations(self, s: np.ndarray) -> np.ndarray:
        """``psi (n_steps, n_kernels)`` at phases ``s (n_steps,)``.

        Activations below ``exp(-575)`` are set to exactly 0: exp() is slow for
        results that underflow, and products of tiny values would be denormal.
        """
        _, e = self._exponents(s)
        return _cut_exp(e, 575.0)

    def _relative(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``diff`` and ``psi / max_i psi``, both (n_steps, n_kernels).

        The normalized forcing term only needs ratios of activations; dividing
        by the largest one keeps them from underflowing far from the centers of
        narrow kernels. Ratios below ``exp(-36)`` (< 3e-16) are set to 0.
        """
        diff, e = self._exponents(s)
        e -= e.min(axis=1, keepdims=True)
        return diff, _cut_exp(e, 36.0)

    def features(self, s: np.ndarray) -> np.ndarray:
        """Regressors ``phi_i(s) = psi_i(s) s / sum_j psi_j(s)``, shape (n_steps, n_kernels).

        ``f(s) = features(s) @ w``.
        """
        _, psi = self._relative(s)
        psi *= (s / psi.sum(axis=1))[:, None]
        return psi

    def forcing(self, s: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``f(s) (n_steps, n_dims)`` for ``weights (n_kernels, n_dims)`` (review, eq. 2)."""
        _, psi = self._relative(s)
        return (psi @ weights) * (s / psi.sum(axis=1))[:, None]

    def forcing_and_derivative(
        self, s: np.ndarray, weights: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``f(s)`` and ``df/ds``, both (n_steps, n_dims), for ``weights (n_kernels, n_dims)``.

        With ``N = sum w_i psi_i``, ``S = sum psi_i`` and ``psi_i' = -2 h_i (s - c_i) psi_i``:
        ``f = s N / S`` and ``f' = (N + s N') / S - s N S' / S^2`` (invariant to a
        common factor of the activations).
        """
        diff, psi = self._relative(s)
        diff *= -2.0 * self.widths[None, :]
        diff *= psi  # psi'
        n_d = weights.shape[1]
        wa = np.empty((weights.shape[0], n_d + 1))
        wa[:, :n_d] = weights
        wa[:, n_d] = 1.0  # the last column of each product is the plain sum
        a = psi @ wa
        b = diff @ wa
        total = a[:, n_d : n_d + 1]
        num, dnum, dtotal = a[:, :n_d], b[:, :n_d], b[:, n_d : n_d + 1]
        sc = s[:, None]
        f = sc * num / total
        df = (num + sc * dnum) / total - f * dtotal / total
        return f, df


def _cut_exp(e: np.ndarray, cut: float) -> np.ndarray:
    """``max(exp(-e) - exp(-cut), 0)`` in place: exp(-e) with a continuous cut to 0."""
    np.minimum(e, cut, out=e)
    np.negative(e, out=e)
    np.exp(e, out=e)
    e -= np.exp(-cut)
    return np.maximum(e, 0.0, out=e)


def widths_from_overlap(centers: np.ndarray, overlap: float = DEFAULT_OVERLAP) -> np.ndarray:
    """Widths so that each kernel and its next neighbour cross at ``overlap``.

    ``exp(-h (dc/2)^2) = overlap`` gives ``h = -4 ln(overlap) / dc^2``; the last
    kernel uses the spacing to its previous neighbour.
    """
    if not 0.0 < overlap < 1.0:
        raise UsageError(f"kernel overlap must be between 0 and 1, got {overlap!r}")
    if centers.shape[0] == 1:
        return np.array([1.0])
    dc = np.abs(np.diff(centers))
    dc = np.append(dc, dc[-1])
    return -4.0 * np.log(overlap) / (dc * dc)


PlacementFn = Callable[..., Kernels]
PLACEMENTS: dict[str, PlacementFn] = {}


def register_placement(name: str) -> Callable[[PlacementFn], PlacementFn]:
    """Register a placement strategy ``fn(n_kernels, alpha, *, overlap, **context)``."""

    def deco(fn: PlacementFn) -> PlacementFn:
        PLACEMENTS[name] = fn
        return fn

    return deco


@register_placement("time")
def place_equal_time(
    n_kernels: int, alpha: float, *, overlap: float = DEFAULT_OVERLAP, **_: object
) -> Kernels:
    """Centers at equally spaced times: ``c_i = exp(-alpha i / (N - 1))``."""
    u = np.linspace(0.0, 1.0, n_kernels)
    c = np.exp(-alpha * u)
    return Kernels(c, widths_from_overlap(c, overlap), "time")


@register_placement("phase")
def place_equal_phase(
    n_kernels: int, alpha: float, *, overlap: float = DEFAULT_OVERLAP, **_: object
) -> Kernels:
    """Centers equally spaced in phase between 1 and ``exp(-alpha)``."""
    c = np.linspace(1.0, np.exp(-alpha), n_kernels)
    return Kernels(c, widths_from_overlap(c, overlap), "phase")


def place_kernels(
    placement: str, n_kernels: int, alpha: float, *, overlap: float = DEFAULT_OVERLAP, **context
) -> Kernels:
    """Look up ``placement`` in the registry and place ``n_kernels`` kernels."""
    if isinstance(n_kernels, bool) or not isinstance(n_kernels, int | np.integer):
        raise UsageError(f"number of kernels must be an integer, got {n_kernels!r}")
    if n_kernels < 1:
        raise UsageError(f"number of kernels must be at least 1, got {n_kernels}")
    fn = PLACEMENTS.get(placement)
    if fn is None:
        known = ", ".join(sorted(PLACEMENTS))
        raise UsageError(f"unknown kernel placement {placement!r} (known: {known})")
    return fn(int(n_kernels), alpha, overlap=overlap, **context)
