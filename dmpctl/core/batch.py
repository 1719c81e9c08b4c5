"""Limits on velocity and acceleration, and peaks of the continuous trajectory.

A limit is checked against the peak of the continuous trajectory, not of its samples:
:func:`envelope` bounds a signal between its samples, and the summaries evaluate a
rollout on a grid fine enough that this bound lies within :data:`PEAK_RTOL` of the
continuous peak (:func:`max_oversampling`, :meth:`Envelope.oversampling`).

Temporal scaling: rolling out with duration ``k T`` instead of ``T`` (and the
initial velocity scaled by 1/k) gives the same path with velocities scaled by
``1/k`` and accelerations by ``1/k^2``. The shortest duration within limits is
therefore computed, not searched::

    k = max(1, max_d |v_d| / v_max_d, sqrt(max_d |a_d| / a_max_d))

Position limits (``lower``, ``upper``: a robot's joint range) do not scale with
time: a run that leaves them cannot be fitted, only reported.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core.caps import SAMPLES
from dmpctl.errors import UsageError

#: A peak may pass a velocity or acceleration limit by this fraction (rounding), a
#: position a position limit by this much.
RTOL = 1e-9
ATOL = 1e-12


@dataclass(frozen=True)
class Limits:
    """Velocity and acceleration limits per dimension (inf where unlimited), and
    position limits ``lower``, ``upper`` per dimension (None: none)."""

    max_vel: np.ndarray
    max_acc: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None

    @classmethod
    def from_values(cls, n_dims: int, max_vel=None, max_acc=None) -> Limits:
        def vec(value, what):
            if value is None:
                return np.full(n_dims, np.inf)
            a = np.asarray(value, dtype=float).reshape(-1)
            if a.size == 1:
                a = np.full(n_dims, a[0])
            if a.shape != (n_dims,):
                raise UsageError(f"{what} needs 1 or {n_dims} values, got {a.size}")
            if not (a > 0).all() or np.isnan(a).any():
                raise UsageError(f"{what} must be positive")
            return a

        return cls(vec(max_vel, "max_vel"), vec(max_acc, "max_acc"))

    @property
    def active(self) -> bool:
        return bool(np.isfinite(self.max_vel).any() or np.isfinite(self.max_acc).any())

    @property
    def bounded(self) -> bool:
        """Whether positions are limited (runs must then be rolled out to be judged)."""
        return self.lower is not None or self.upper is not None

    def broken(
        self,
        peak_vel: np.ndarray,
        peak_acc: np.ndarray,
        pos_min: np.ndarray | None = None,
        pos_max: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Which limit each dimension breaks: ``velocity``, ``acceleration`` (and, given the
        extreme positions, ``lower``, ``upper``), each a bool array of the peaks' shape
        (..., n_dims). The one judgement :meth:`held` and :meth:`positions_held` use."""
        out = {
            "velocity": peak_vel > self.max_vel * (1 + RTOL),
            "acceleration": peak_acc > self.max_acc * (1 + RTOL),
        }
        if pos_min is not None and self.lower is not None:
            out["lower"] = pos_min < self.lower - ATOL
        if pos_max is not None and self.upper is not None:
            out["upper"] = pos_max > self.upper + ATOL
        return out

    def positions_held(self, pos_min: np.ndarray, pos_max: np.ndarray) -> np.ndarray:
        """Whether each run stays within the position limits; extremes are (n_runs, n_dims)."""
        zero = np.zeros_like(pos_min)
        bad = self.broken(zero, zero, pos_min, pos_max)
        return ~(bad.get("lower", False) | bad.get("upper", False)).any(axis=-1)

    def scale_needed(self, peak_vel: np.ndarray, peak_acc: np.ndarray) -> np.ndarray:
        """Smallest time-scaling factor k >= 1 per run; peaks are (n_runs, n_dims)."""
        kv = (peak_vel / self.max_vel).max(axis=-1)
        ka = np.sqrt((peak_acc / self.max_acc).max(axis=-1))
        return np.maximum(1.0, np.maximum(kv, ka))

    def held(self, peak_vel: np.ndarray, peak_acc: np.ndarray) -> np.ndarray:
        """Whether each run (n_runs,) stays within both limits."""
        bad = self.broken(peak_vel, peak_acc)
        return ~(bad["velocity"] | bad["acceleration"]).any(axis=-1)


#: A peak is evaluated on a grid fine enough that its bound lies at most this fraction
#: above the largest sample (:meth:`Envelope.oversampling`).
PEAK_RTOL = 2e-3

#: The finest evaluation grid is the output grid divided by this.
MAX_OVERSAMPLING = 64
#: ... and of a rollout with coupling terms (obstacles), each of whose steps evaluates the
#: coupling (an arm's kinematics): beyond it the envelope's bound itself is used, which
#: lies above the continuous peak by at most its slack (a conservative judgement).
MAX_COUPLED_OVERSAMPLING = 4


@dataclass(frozen=True)
class Envelope:
    """Bounds of a sampled signal y(t) over its whole span, between the samples too.

    ``lower``, ``upper`` (..., n_dims): ``lower <= y(t) <= upper`` for every t of the
    span; ``slack`` (..., n_dims): how far they may lie outside the samples' own
    extremes (the curvature term of :func:`envelope`).
    """

    lower: np.ndarray
    upper: np.ndarray
    slack: np.ndarray

    @property
    def peak(self) -> np.ndarray:
        """The bound on ``sup |y(t)|`` (..., n_dims)."""
        return np.maximum(self.upper, -self.lower) + 0.0  # no -0.0

    def oversampling(self, rtol: float = PEAK_RTOL) -> np.ndarray:
        """Per run (...,): the power of two m such that a grid m times finer brings the
        slack within ``rtol`` of the peak (1: it is already), at most MAX_OVERSAMPLING.

        The slack shrinks like the step squared. Dimensions at the level of rounding
        (a peak below 1e-9 of the run's largest) are not considered.
        """
        p = self.peak
        top = p.max(axis=-1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(p > 1e-9 * top, self.slack / p, 0.0).max(axis=-1)
        need = np.sqrt(np.maximum(ratio, 0.0) / rtol)
        with np.errstate(divide="ignore"):
            m = np.exp2(np.ceil(np.log2(np.maximum(need, 1.0))))
        return np.minimum(m, MAX_OVERSAMPLING).astype(int)


def envelope(
    y: np.ndarray, axis: int = 0, breaks: Sequence[int] = (), tol: float = PEAK_RTOL
) -> Envelope:
    """Bounds of ``y`` (samples along ``axis`` at a uniform step h) between its samples.

    On the step from t_k to t_(k+1) the linear interpolant L of the samples is within
    ``max(|y_k|, |y_(k+1)|)``, and for a twice differentiable y

        |y(t) - L(t)| <= h^2 / 8 max |y''|  on that step.

    ``h^2 y''`` is read from the second differences ``y_(j-1) - 2 y_j + y_(j+1)``
    (``h^2 y''`` at a point within one step of node j) of the four nodes j = k-1 ... k+2
    around the step, with a factor 2 for the change of y'' between them:

        upper = max_k [ max(y_k, y_(k+1)) + c_k ],  c_k = 2 max_j |y_(j-1) - 2 y_j + y_(j+1)| / 8

    and ``lower`` likewise. This bounds y wherever y'' changes by less than its own size
    over two steps, which a grid that resolves the signal guarantees: the evaluation grid
    is refined until the slack is small (:meth:`Envelope.oversampling`), so the bound then
    lies within :data:`PEAK_RTOL` of the continuous extreme.

    ``tol``: where the series' largest curvature term is within ``tol`` of its largest
    |sample| that term bounds every step (cheaper, and within ``tol``); 0 always bounds
    step by step (positions, whose size says nothing about their range).

    ``breaks``: sample indices b where y may jump between samples b - 1 and b (a task's
    hand-overs). Each piece between breaks is bounded on its own, and the piece before
    a break up to the break's instant, its value there extrapolated from its last two
    samples.
    """
    y = np.asarray(y, dtype=float)
    axis = axis % y.ndim
    n = y.shape[axis]
    cuts = sorted({int(b) for b in breaks if 0 < int(b) < n})
    if not cuts:
        return _envelope(y, axis, tol)
    pieces = []
    for lo, hi in zip([0, *cuts], [*cuts, n], strict=True):
        part = _along(y, axis, lo, hi)
        if hi < n and hi - lo >= 2:  # its own value at the break's instant
            last, before = _along(y, axis, hi - 1, hi), _along(y, axis, hi - 2, hi - 1)
            part = np.concatenate([part, 2.0 * last - before], axis=axis)
        pieces.append(_envelope(part, axis, tol))
    lower = np.min([p.lower for p in pieces], axis=0)
    upper = np.max([p.upper for p in pieces], axis=0)
    sampled = np.maximum(y.max(axis=axis), -y.min(axis=axis))
    return Envelope(lower, upper, np.maximum(upper, -lower) - sampled)


def _along(y: np.ndarray, axis: int, lo: int | None, hi: int | None) -> np.ndarray:
    """``y[lo:hi]`` along ``axis`` (a view)."""
    index = [slice(None)] * y.ndim
    index[axis] = slice(lo, hi)
    return y[tuple(index)]


def _envelope(y: np.ndarray, axis: int, tol: float) -> Envelope:
    """:func:`envelope` of samples along ``axis``, without breaks."""
    # along the last axis of a contiguous copy: reductions along another are slow
    return _envelope_last(np.ascontiguousarray(np.moveaxis(y, axis, -1)), tol)


def _envelope_last(y: np.ndarray, tol: float) -> Envelope:
    """:func:`envelope` along the last axis of a C-contiguous ``y``."""
    n = y.shape[-1]
    hi, lo = y.max(axis=-1), y.min(axis=-1)
    sampled = np.maximum(hi, -lo)
    if n < 3:
        return Envelope(lo, hi, np.zeros_like(hi))
    # |second differences| at nodes 1 .. n-2
    d2 = y[..., :-2] - y[..., 1:-1]
    d2 -= y[..., 1:-1]
    d2 += y[..., 2:]
    np.abs(d2, out=d2)
    # The whole series' largest curvature term bounds every step's: where it is small
    # already (the usual case on a fine grid) that bound is the answer; the others are
    # bounded step by step.
    c_all = 0.25 * d2.max(axis=-1)
    upper, lower = hi + c_all, lo - c_all
    rows = np.flatnonzero(~(c_all <= tol * sampled))
    if rows.size:
        y2, d = y.reshape(-1, n)[rows], d2.reshape(-1, n - 2)[rows]
        up, lw = upper.reshape(-1), lower.reshape(-1)
        up[rows] = _steps_bound(np.maximum(y2[:, :-1], y2[:, 1:]), d, hi.reshape(-1)[rows])
        lw[rows] = -_steps_bound(-np.minimum(y2[:, :-1], y2[:, 1:]), d, -lo.reshape(-1)[rows])
    return Envelope(lower, upper, np.maximum(upper, -lower) - sampled)


def _steps_bound(top: np.ndarray, d: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``max_k (top_k + c_k)`` per row: ``top`` (rows, n - 1) the larger sample of each
    step, ``d`` (rows, n - 2) the |second differences| at nodes 1 .. n-2, ``hi`` (rows,)
    the largest sample, ``c_k`` a quarter of the largest |second difference| of the four
    nodes k-1 .. k+2 (the end nodes taking their neighbour's).

    Only steps with ``top_k >= hi - max c`` can exceed ``hi``; the others are skipped.
    """
    c_max = 0.25 * d.max(axis=1)
    r, k = np.nonzero(top >= (hi - c_max)[:, None])
    last = d.shape[1] - 1
    c = d[r, np.clip(k - 2, 0, last)]
    for off in (-1, 0, 1):
        np.maximum(c, d[r, np.clip(k + off, 0, last)], out=c)
    out = hi.copy()
    np.maximum.at(out, r, top[r, k] + 0.25 * c)
    return out


def max_oversampling(n_steps: int, coupled: bool = False) -> int:
    """The largest refinement (a power of two, at most :data:`MAX_OVERSAMPLING`, or
    :data:`MAX_COUPLED_OVERSAMPLING` for a rollout with coupling terms) of a grid of
    ``n_steps`` samples that stays within the samples cap (:data:`~dmpctl.core.caps.SAMPLES`)."""
    room = SAMPLES.value() / max(int(n_steps), 2)
    most = MAX_COUPLED_OVERSAMPLING if coupled else MAX_OVERSAMPLING
    m = 1
    while 2 * m <= min(room, most):
        m *= 2
    return m


def peak(y: np.ndarray, axis: int = 0) -> np.ndarray:
    """The bound on ``sup |y(t)|`` of samples ``y`` along ``axis`` (:func:`envelope`)."""
    return envelope(y, axis).peak
