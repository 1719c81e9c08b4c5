"""The weights of the normalized forcing term, by linear regression on the kernels.

For regression targets ``f (n, d)`` at phases ``s (n,)`` the weights minimize
``J = sum_k |f_k - f(s_k)|^2`` with ``f(s) = Phi(s) w`` (:meth:`Kernels.features`):

* ``ridge``: global least squares with a tiny ridge term (default
  :data:`dmpctl.core.defaults.DEFAULT_RIDGE`) on column-normalized
  regressors, ``w = S^-1 (Phin^T Phin + lambda I)^-1 Phin^T f`` with
  ``Phin = Phi S^-1`` and ``S = diag(||phi_i||)`` (the late kernels' regressors
  are scaled by ``s``, which is small; normalizing keeps the ridge from biasing
  them);
* ``lwr``: locally weighted regression per kernel (Schaal 2006),
  ``w_i = sum_k psi_i(s_k) s_k f_k / sum_k psi_i(s_k) s_k^2``.
"""

from __future__ import annotations

import numpy as np

from dmpctl.core.basis import Kernels

REGRESSIONS = ("ridge", "lwr")


def densify(
    s: np.ndarray, f_target: np.ndarray, alpha: float, width: float
) -> tuple[np.ndarray, np.ndarray]:
    """Regression points ``(s, f_target)`` that constrain every kernel.

    ``s (n,)`` are the phases ``exp(-alpha u)`` of one demonstration's samples,
    ``f_target (n, d)`` their targets and ``width`` the narrowest kernel's standard
    deviation in normalized time u (:func:`~dmpctl.core.basis.kernel_width_in_time`).
    Where kernels are narrower than the demonstration's sample spacing (many
    kernels on a short or coarsely sampled demo, or phase placement), samples
    alone leave kernels between them unconstrained and the fit oscillates
    between samples. The target is then interpolated (linearly, in normalized
    time) onto a grid four points per kernel width, so the least-squares
    criterion approximates the integral of the error, not just its samples.
    """
    u = -np.log(s) / alpha
    if float(np.diff(u).max()) <= width:
        return s, f_target
    ud, fd = densify_time(u, f_target, width)
    return np.exp(-alpha * ud), fd


def densify_time(
    u: np.ndarray, f_target: np.ndarray, width: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`densify` in normalized time: ``u (n,)`` to a uniform grid four points per
    ``width`` (at least n points), ``f_target (n, d)`` interpolated linearly onto it."""
    m = min(int(np.ceil(4.0 / width)) + 1, 200_000)
    ud = np.linspace(0.0, float(u[-1]), max(m, u.shape[0]))
    fd = np.stack([np.interp(ud, u, col) for col in f_target.T], axis=1)
    return ud, fd


class NormalizedGram:
    """``(Phi^T Phi)^-1`` as ridge regression has it, for regressors ``Phi (n, N)``.

    ``S^-1 (Phin^T Phin + ridge I)^-1 S^-1`` with ``Phin = Phi S^-1``; a kernel no
    sample reaches (``||phi_i|| = 0``) gets weight 0. ``S = diag(||phi_i||)``, or
    ``diag(||ungated_i||)`` when the columns of the ungated regressors are given: a
    column the gate makes small is then penalized as if it were not, so its weight
    stays bounded (``|w_i| <= ||f|| / (2 sqrt(ridge) ||ungated_i||)``).
    """

    def __init__(
        self,
        phi: np.ndarray,
        ridge: float,
        ungated: np.ndarray | None = None,
        *,
        scale: np.ndarray | None = None,
    ) -> None:
        """``scale``: the norms ``||ungated_i||`` themselves, instead of ``ungated``."""
        gram = phi.T @ phi
        if scale is not None:
            scale = np.array(scale, dtype=float)
        elif ungated is None:
            scale = np.sqrt(np.diag(gram))
        else:
            scale = np.sqrt(np.einsum("ij,ij->j", ungated, ungated))
        scale[scale == 0] = 1.0
        # The normalized Gram matrix without forming Phin: S^-1 Phi^T Phi S^-1.
        gram /= scale[:, None]
        gram /= scale[None, :]
        gram.flat[:: gram.shape[0] + 1] += ridge  # the diagonal
        self.scale = scale
        self.gram = gram

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``(Phi^T Phi)^-1 rhs`` for ``rhs (N, m)``."""
        z = rhs / self.scale[:, None]
        try:
            z = np.linalg.solve(self.gram, z)
        except np.linalg.LinAlgError:
            z = np.linalg.lstsq(self.gram, z, rcond=None)[0]
        return z / self.scale[:, None]


def solve_weights(
    kernels: Kernels,
    s: np.ndarray,
    f: np.ndarray,
    regression: str,
    ridge: float,
    z: np.ndarray | None = None,
    rows: tuple[np.ndarray, np.ndarray] | None = None,
    extra: np.ndarray | None = None,
) -> np.ndarray:
    """Weights ``(n_kernels, n_dims)`` for targets ``f (n, d)`` at phases ``s (n,)``.

    ``z (n,)``: the gate (:mod:`dmpctl.core.gating`), regressors ``z psi_i / sum psi``;
    None: the ungated ``s psi_i / sum psi``. For the ridge regression of a gated fit,
    ``extra (n, m)`` are more regressors (their weights follow the kernels', giving
    ``(n_kernels + m, n_dims)``) and ``rows = (A (r, N + m), B (r, d))`` more equations
    ``A w = B`` (already weighted); the penalty is scaled by the samples' columns alone.
    """
    g = s if z is None else z
    if regression == "lwr":
        psi = kernels.activations(s)
        num = psi.T @ (g[:, None] * f)
        den = psi.T @ (g * g)
        return num / np.maximum(den, np.finfo(float).tiny)[:, None]
    if z is None:
        phi = kernels.features(s)
        return NormalizedGram(phi, ridge).solve(phi.T @ f)
    means = kernels.means(s)
    phi = z[:, None] * means
    if extra is not None:
        phi = np.concatenate([phi, extra], axis=1)
        means = np.concatenate([means, extra], axis=1)
    if rows is not None:
        gram = NormalizedGram(np.concatenate([phi, rows[0]]), ridge, means)
        return gram.solve(phi.T @ f + rows[0].T @ rows[1])
    return NormalizedGram(phi, ridge, means).solve(phi.T @ f)
