"""Regression from a task's query to a primitive's parameters (Ude et al. 2010).

The demonstrations give pairs ``(q_i, y_i)``, i = 1..N: the query a movement was
demonstrated for (its goal, or named task parameters) and the parameters of its
own DMP (weights, log duration, start, goal, start velocity, flattened). The
queries are standardized, ``u = (q - q_mean) / q_scale`` (``q_scale``: the
standard deviation over the demonstrations), and the outputs regressed on them
in two parts.

Trend: a least-squares linear mean ``m(u) = [1, u] B`` (N > n_q + 1; else the
mean alone), so that a query past the demonstrated range carries the trend on
instead of falling back to the average movement.

Residuals ``R = Y - m(U)``; on them, either

* a Gaussian process (:class:`GaussianProcess`) with the kernel
  ``k(u, u') = c exp(-1/2 sum_d ((u_d - u'_d) / l_d)^2)`` plus white noise
  ``sigma^2``, hyperparameters ``c, l, sigma^2`` fitted once at learn time (by
  scikit-learn's GaussianProcessRegressor, ``kernel = C * RBF + White``,
  ``alpha = eps``, ``normalize_y = False``, on the residuals measured as the
  trajectory deviations they cause, :mod:`dmpctl.learn_parameterized`); the
  posterior, computed here::

      K        = k(U, U) + (sigma^2 + eps) I
      mean(u*) = m(u*) + k(u*, U) K^-1 R
      var(u*)  = c + sigma^2 - k(u*, U) K^-1 k(U, u*)

  and the relative std of the mean (:meth:`Posterior.predict`: the latent
  variance and the trend's, over the prior ``c + sigma^2``),

  (sklearn's ``predict`` with ``return_std`` gives ``k(u*, U) K^-1 R`` and
  ``sqrt(var)``; a test checks both to 1e-9; the mean is linear in ``R``, so any
  invertible linear measure of the residuals fitted the same hyperparameters
  predicts the same), or
* locally weighted linear regression (:class:`LocallyWeighted`), bandwidth
  ``h`` chosen at learn time by leave-one-out::

      w_i(u*) = exp(-1/2 |u_i - u*|^2 / h^2)
      (b0, b1) = argmin sum_i w_i |r_i - b0 - b1 (u_i - u*)|^2 + lam |b1|^2
      mean(u*) = m(u*) + b0

  (no variance: its ``std`` is NaN).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from dmpctl.errors import DataError, UsageError

#: Added to the Gaussian process's kernel diagonal (sklearn's ``alpha``): numerical jitter.
JITTER = 1e-10
#: Ridge on the local slopes of the locally weighted regression (standardized units).
LWR_RIDGE = 1e-6
#: Bandwidths (standardized query units) tried by :func:`choose_bandwidth`.
BANDWIDTHS = np.geomspace(0.15, 6.0, 30)
METHODS = ("gp", "lwr")


@dataclass(frozen=True)
class GaussianProcess:
    """The fitted hyperparameters: ``constant`` c, ``length_scales`` l (n_q,), ``noise`` sigma^2."""

    constant: float
    length_scales: np.ndarray
    noise: float

    method = "gp"

    def kernel(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``k(a, b)`` (n_a, n_b) without the noise: ``c exp(-1/2 |(a - b) / l|^2)``."""
        d = (a[:, None, :] - b[None, :, :]) / self.length_scales
        return self.constant * np.exp(-0.5 * np.einsum("ijk,ijk->ij", d, d))


@dataclass(frozen=True)
class LocallyWeighted:
    """The bandwidth ``h`` (standardized query units) chosen at learn time."""

    bandwidth: float

    method = "lwr"


@dataclass(frozen=True)
class Standardized:
    """Queries and outputs as the regression sees them.

    q_mean, q_scale : (n_q,); u : (N, n_q) standardized queries; linear : whether the
    trend is ``[1, u] B`` (else ``[1] B``); trend : (n_basis, m) the least-squares B;
    residual : (N, m) ``Y - m(U)``.
    """

    q_mean: np.ndarray
    q_scale: np.ndarray
    u: np.ndarray
    linear: bool
    trend: np.ndarray
    residual: np.ndarray

    def design(self, u: np.ndarray) -> np.ndarray:
        """``[1, u]`` (n, 1 + n_q), or ``[1]`` (n, 1) without a linear trend."""
        ones = np.ones((u.shape[0], 1))
        return np.hstack([ones, u]) if self.linear else ones

    def standardize(self, q: np.ndarray) -> np.ndarray:
        return (np.atleast_2d(q) - self.q_mean) / self.q_scale


def standardize(queries: np.ndarray, outputs: np.ndarray, names: Sequence[str]) -> Standardized:
    """The trend and the residuals of ``outputs`` (N, m) on ``queries`` (N, n_q).

    ``names`` are the query dimensions, for the message when one does not vary.
    """
    q = np.asarray(queries, dtype=float)
    y = np.asarray(outputs, dtype=float)
    n, n_q = q.shape
    if n < 2:
        raise DataError(f"a parameterized primitive needs at least 2 demonstrations, got {n}")
    q_mean, q_scale = q.mean(axis=0), q.std(axis=0)
    flat = q_scale <= 1e-12 * np.maximum(1.0, np.abs(q_mean))
    if flat.any():
        raise DataError(
            f"query dimension {names[int(np.argmax(flat))]} does not vary across the demonstrations"
        )
    u = (q - q_mean) / q_scale
    linear = n > n_q + 1
    a = np.hstack([np.ones((n, 1)), u]) if linear else np.ones((n, 1))
    trend = np.linalg.lstsq(a, y, rcond=None)[0]
    return Standardized(q_mean, q_scale, u, linear, trend, y - a @ trend)


@dataclass(frozen=True)
class Posterior:
    """A fitted regression ready to predict: :class:`Standardized` data and its model."""

    data: Standardized
    model: GaussianProcess | LocallyWeighted
    _factor: tuple | None = field(default=None, init=False, repr=False, compare=False)
    _alpha: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.model, GaussianProcess):
            u = self.data.u
            k = self.model.kernel(u, u) + (self.model.noise + JITTER) * np.eye(u.shape[0])
            factor = cho_factor(k, lower=True)
            object.__setattr__(self, "_factor", factor)
            object.__setattr__(self, "_alpha", cho_solve(factor, self.data.residual))

    def residual_mean(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(mean (n, m), std (n,))`` of the residual at standardized queries ``u``.

        Gaussian process: ``k(u*, U) K^-1 R`` and ``sqrt(var)``; locally weighted:
        ``b0`` and NaN.
        """
        if isinstance(self.model, GaussianProcess):
            ks = self.model.kernel(u, self.data.u)
            mean = ks @ self._alpha
            v = cho_solve(self._factor, ks.T)
            var = self.model.constant + self.model.noise - np.einsum("ij,ji->i", ks, v)
            return mean, np.sqrt(np.maximum(var, 0.0))
        return lwr_mean(self.data.u, self.data.residual, u, self.model.bandwidth), np.full(
            u.shape[0], np.nan
        )

    def predict(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(outputs (n, m), relative std (n,))`` at ``queries`` (n, n_q), in query units.

        The relative std is that of the regression's mean, not of one demonstration's
        noise: the Gaussian process's latent variance plus the trend's (Rasmussen and
        Williams 2006, eq. 2.42, with ``H`` the design ``[1, u]`` of the demonstrations)::

            std = sqrt(var(u*) - sigma^2 + r^T (H K^-1 H^T)^-1 r) / sqrt(c + sigma^2)
            r   = h(u*) - H K^-1 k(U, u*)

        (locally weighted regression: NaN). Query by query, so that a query's numbers
        do not depend on the others asked with it (matrix products of other shapes
        round otherwise).
        """
        q = np.atleast_2d(np.asarray(queries, dtype=float))
        rows = [self._predict_one(q[i : i + 1]) for i in range(q.shape[0])]
        return np.vstack([r[0] for r in rows]), np.concatenate([r[1] for r in rows])

    def _predict_one(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = self.data.standardize(queries)
        mean, std = self.residual_mean(u)
        design = self.data.design(u)
        out = design @ self.data.trend + mean
        if isinstance(self.model, GaussianProcess):
            h = self.data.design(self.data.u)  # (N, n_basis)
            ks = self.model.kernel(u, self.data.u)
            r = design - ks @ cho_solve(self._factor, h)  # (n, n_basis)
            a = h.T @ cho_solve(self._factor, h)
            trend_var = np.einsum("ij,ji->i", r, np.linalg.solve(a, r.T))
            latent = np.maximum(std**2 - self.model.noise, 0.0)
            total = self.model.constant + self.model.noise
            std = np.sqrt(latent + np.maximum(trend_var, 0.0)) / np.sqrt(total)
        return out, std


def lwr_mean(u: np.ndarray, r: np.ndarray, at: np.ndarray, h: float) -> np.ndarray:
    """Locally weighted linear regression of ``r`` (N, m) on ``u`` (N, n_q) at ``at`` (n, n_q)."""
    out = np.empty((at.shape[0], r.shape[1]))
    n_q = u.shape[1]
    ridge = np.diag([0.0] + [LWR_RIDGE] * n_q)
    for j, q in enumerate(at):
        d = u - q
        w = np.exp(-0.5 * np.einsum("ij,ij->i", d, d) / (h * h))
        w = w / max(float(w.max()), 1e-300)  # far from every demo: the nearest dominate
        a = np.hstack([np.ones((u.shape[0], 1)), d])
        aw = a * w[:, None]
        beta = np.linalg.lstsq(aw.T @ a + ridge, aw.T @ r, rcond=None)[0]
        out[j] = beta[0]
    return out


def choose_bandwidth(data: Standardized) -> LocallyWeighted:
    """The bandwidth of :data:`BANDWIDTHS` with the least leave-one-out error.

    ``data``'s residuals measured as the caller wants them compared (the learn
    pipeline: as the trajectory deviations they cause).
    Each demonstration is predicted from the others (trend and residuals as
    fitted on all: the trend is the smooth part, the bandwidth the local one).
    """
    n = data.u.shape[0]
    if n < 3:
        return LocallyWeighted(float(BANDWIDTHS[-1]))
    best, best_err = BANDWIDTHS[-1], np.inf
    for h in BANDWIDTHS:
        err = 0.0
        for i in range(n):
            keep = np.arange(n) != i
            pred = lwr_mean(data.u[keep], data.residual[keep], data.u[i : i + 1], float(h))
            err += float(np.sum((pred[0] - data.residual[i]) ** 2))
        if err < best_err:
            best, best_err = h, err
    return LocallyWeighted(float(best))


def check_method(method: str) -> str:
    if method not in METHODS:
        raise UsageError(f"unknown query regression {method!r} (known: {', '.join(METHODS)})")
    return method
