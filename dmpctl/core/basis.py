"""Gaussian kernels on the phase and the normalized forcing term.

``psi_i(s) = exp(-h_i (s - c_i)^2)`` and

    f(s) = sum_i w_i psi_i(s) s / sum_i psi_i(s)            (review, eq. 2)

Kernel placement is a registry of strategies (``PLACEMENTS``): each maps a
number of kernels and the phase constant to centers and widths. The chosen
centers and widths are part of the learned primitive, so a strategy may depend
on the data without affecting rollout: ``optimized`` placement
(:mod:`dmpctl.core.discrete.placement_opt`) registers itself when imported, which
the discrete fit does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dmpctl.core.defaults import DEFAULT_OVERLAP  # noqa: F401  (re-exported)
from dmpctl.errors import UsageError


@dataclass(frozen=True)
class Kernels:
    """Kernel centers ``c (n_kernels,)`` and widths ``h (n_kernels,)`` on the phase."""

    centers: np.ndarray
    widths: np.ndarray
    placement: str = "time"

    @property
    def n_kernels(self) -> int:
        return self.centers.shape[0]

    def activations(self, s: np.ndarray) -> np.ndarray:
        """``psi (n_steps, n_kernels)`` at phases ``s (n_steps,)``.

        Exponents are clipped at -575 (psi >= 1e-250, i.e. 0 for every use
        here): exp() is slow for results that underflow, and products of tiny
        values would be denormal.
        """
        e = s[:, None] - self.centers[None, :]
        e *= e
        e *= -self.widths[None, :]
        np.maximum(e, -575.0, out=e)
        return np.exp(e, out=e)

    def _sorted(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        order = np.argsort(self.centers, kind="stable")
        return order, self.centers[order], self.widths[order]

    def _nearest_exponent(self, s: np.ndarray, c: np.ndarray, h: np.ndarray) -> np.ndarray:
        """``h_j (s - c_j)^2`` of the kernel whose center is nearest each s (n_steps,).

        ``c`` and ``h`` sorted by center.
        """
        hi = np.minimum(np.searchsorted(c, s), c.shape[0] - 1)  # searchsorted is >= 0
        lo = np.maximum(hi - 1, 0)
        e_hi = h[hi] * (s - c[hi]) ** 2
        e_lo = h[lo] * (s - c[lo]) ** 2
        return np.minimum(e_hi, e_lo)

    def _relative(self, s: np.ndarray, derivative: bool = False, out: np.ndarray | None = None):
        """``psi / psi_nearest`` (n_steps, n_kernels), and its s-derivative if asked
        (``out``: the array to write psi into).

        The normalized forcing term needs only ratios of activations; dividing
        by the activation of the nearest kernel keeps them from underflowing far
        from the centers of narrow kernels. Ratios below ``exp(-36)`` (< 3e-16,
        far below rounding of the sum) are set to 0 (continuously), which also
        keeps exp() on its fast path. (Evaluating only the band of kernels near
        each sample was measured slower: numpy's gathers and scatters cost more
        than the dense passes they save at 50 kernels.)
        """
        _, c, h = self._sorted()
        # In place, one (n_steps, n_kernels) array (two when the derivative is asked): a
        # fresh large temporary per step costs more in page faults than its arithmetic.
        e = np.subtract(s[:, None], self.centers, out=out)
        diff = e.copy() if derivative else None
        np.multiply(e, e, out=e)
        e *= -self.widths
        e += self._nearest_exponent(s, c, h)[:, None]
        # exp() only above the floor (see features); the rest becomes 0 below as before.
        np.exp(e, out=e, where=e > -_CUT)
        # Ratios at the floor become exactly 0, so that a far, narrow kernel
        # (large h) adds nothing to the derivative -2 h (s - c) psi either.
        e -= _EXP_CUT
        psi = np.maximum(e, 0.0, out=e)
        if not derivative:
            return psi, None
        diff *= -2.0 * self.widths[None, :]
        diff *= psi
        return psi, diff

    def features(self, s: np.ndarray) -> np.ndarray:
        """Regressors ``phi_i(s) = psi_i(s) s / sum_j psi_j(s)``, shape (n_steps, n_kernels).

        ``f(s) = features(s) @ w``. (Without derivatives the continuous cut to 0
        is not needed: ratios stay at their floor of exp(-36).)
        """
        _, c, h = self._sorted()
        psi = s[:, None] - self.centers[None, :]
        psi *= psi
        psi *= -self.widths[None, :]
        psi += self._nearest_exponent(s, c, h)[:, None]
        # exp(max(e, -36)) with exp() only where e > -36 (about a quarter of the entries
        # for 50 kernels with the default overlap): the same values, 1.5x faster.
        keep = psi > -_CUT
        np.exp(psi, out=psi, where=keep)
        np.copyto(psi, _EXP_CUT, where=~keep)
        psi *= (s / psi.sum(axis=1))[:, None]
        return psi

    def forcing(self, s: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``f(s) (n_steps, n_dims)`` for ``weights (n_kernels, n_dims)`` (review, eq. 2)."""
        psi, _ = self._relative(s)
        return (psi @ weights) * (s / psi.sum(axis=1))[:, None]

    def features_and_derivative(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Regressors ``phi_i(s)`` and ``d phi_i / ds``, both (n_steps, n_kernels).

        ``d/ds [psi_i s / S] = (psi_i + s psi_i') / S - phi_i S' / S`` with
        ``S = sum psi`` and ``S' = sum psi'``.
        """
        psi, dpsi = self._relative(s, derivative=True)
        inv = 1.0 / psi.sum(axis=1, keepdims=True)
        dtotal = dpsi.sum(axis=1, keepdims=True)
        sc = s[:, None]
        phi = psi * (sc * inv)
        dpsi *= sc
        dpsi += psi
        dpsi *= inv
        dpsi -= phi * (dtotal * inv)
        return phi, dpsi

    def forcing_and_derivative(
        self, s: np.ndarray, weights: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``f(s)`` and ``df/ds``, both (n_steps, n_dims), for ``weights (n_kernels, n_dims)``.

        With ``N = sum w_i psi_i``, ``S = sum psi_i`` and ``psi_i' = -2 h_i (s - c_i) psi_i``:
        ``f = s N / S`` and ``f' = (N + s N') / S - s N S' / S^2`` (invariant to a
        common factor of the activations).
        """
        a, b = self._weighted_sums(s, weights)
        n_d = weights.shape[1]
        inv_total = 1.0 / a[:, n_d : n_d + 1]
        num, dnum, dtotal = a[:, :n_d], b[:, :n_d], b[:, n_d : n_d + 1]
        sc = s[:, None]
        f = sc * num * inv_total
        df = (num + sc * dnum - f * dtotal) * inv_total
        return f, df

    def _weighted_sums(self, s: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``[N | S]`` and ``[N' | S']`` (n_steps, n_dims + 1): ``N = sum w_i psi_i`` per
        dimension and ``S = sum psi_i`` in the last column, and their s-derivatives."""
        psi, dpsi = self._relative(s, derivative=True)
        n_d = weights.shape[1]
        wa = np.empty((weights.shape[0], n_d + 1))
        wa[:, :n_d] = weights
        wa[:, n_d] = 1.0  # the last column of each product is the plain sum
        return psi @ wa, dpsi @ wa

    # -- the gated form (dmpctl.core.gating): f = z(u) sum w psi / sum psi ---------------

    def means(self, s: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``psi_i(s) / sum_j psi_j(s)``, shape (n_steps, n_kernels): ``phi_i = z means_i``
        (``out``: the array to write them into, for example columns of a larger one)."""
        psi, _ = self._relative(s, out=out)
        psi /= psi.sum(axis=1, keepdims=True)
        return psi

    def means_and_derivative(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`means` ``m_i`` and ``d m_i / ds = (psi_i' - m_i S') / S``, both (n, N)."""
        psi, dpsi = self._relative(s, derivative=True)
        inv = 1.0 / psi.sum(axis=1, keepdims=True)
        dtotal = dpsi.sum(axis=1, keepdims=True)
        m = psi * inv
        dpsi -= m * dtotal
        dpsi *= inv
        return m, dpsi

    def weighted_mean_and_derivative(
        self, s: np.ndarray, weights: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``r = sum w_i psi_i / sum psi_i`` and ``dr/ds``, both (n_steps, n_dims).

        With ``N = sum w_i psi_i`` and ``S = sum psi_i``: ``r' = (N' - r S') / S``.
        """
        a, b = self._weighted_sums(s, weights)
        n_d = weights.shape[1]
        inv_total = 1.0 / a[:, n_d : n_d + 1]
        r = a[:, :n_d] * inv_total
        dr = (b[:, :n_d] - r * b[:, n_d : n_d + 1]) * inv_total
        return r, dr


_CUT = 36.0
_EXP_CUT = float(np.exp(-_CUT))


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


def kernel_width_in_time(kernels: Kernels, alpha: float) -> float:
    """Narrowest kernel's standard deviation in normalized time u = t / tau.

    A width ``1 / sqrt(2 h)`` in phase at center c spans ``1 / (alpha c sqrt(2 h))``
    in u, since ``ds/du = -alpha s``.
    """
    c, h = kernels.centers, kernels.widths
    with np.errstate(divide="ignore"):
        w = 1.0 / (alpha * np.abs(c) * np.sqrt(2.0 * h))
    w = w[np.isfinite(w) & (w > 0)]
    return float(w.min()) if w.size else 1.0


PlacementFn = Callable[..., Kernels]


@dataclass(frozen=True)
class Placement:
    """A registered strategy ``place(n_kernels, alpha, *, overlap, **context) -> Kernels``.

    ``baseline`` names, for a strategy that fits the kernels to the data, the
    strategy it must not be worse than: the discrete fit keeps the fitted kernels
    only where they reproduce the demonstrations at least as well as the
    baseline's (else the baseline's, labelled with this strategy's name).
    """

    place: PlacementFn
    baseline: str | None = None


PLACEMENTS: dict[str, Placement] = {}


def register_placement(
    name: str, *, baseline: str | None = None
) -> Callable[[PlacementFn], PlacementFn]:
    """Register a placement strategy ``fn(n_kernels, alpha, *, overlap, **context)``."""

    def deco(fn: PlacementFn) -> PlacementFn:
        PLACEMENTS[name] = Placement(fn, baseline)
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
    entry = PLACEMENTS.get(placement)
    if entry is None:
        known = ", ".join(sorted(PLACEMENTS))
        raise UsageError(f"unknown kernel placement {placement!r} (known: {known})")
    return entry.place(int(n_kernels), alpha, overlap=overlap, **context)
