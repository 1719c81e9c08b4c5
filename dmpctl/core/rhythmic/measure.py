"""What learning and reproduction measure of one demonstration: period, anchor, amplitude.

Over the whole cycles from the first sample (m of them, ``m T`` seconds) the anchor is the
mean and the amplitude the amplitude of a sinusoid of the same power,

    g = (1 / m T) int y dt,      r0 = sqrt(2 / (m T) int (y - g)^2 dt)      (trapezoids),

with r0 = 1 for a dimension that does not move. The demonstration's phase is
``phi = 2 pi (t - t_0) / T``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.core.rhythmic.defaults import TWO_PI
from dmpctl.core.rhythmic.period import estimate_period
from dmpctl.errors import DataError


@dataclass(frozen=True)
class DemoCycle:
    """A demonstration's meta-parameters.

    period : float
        Seconds.
    anchor, amplitude : array, shape (n_dims,)
        ``g`` and ``r0``.
    cycles : float
        Duration over period.
    dt : float
        Median sample interval, seconds.
    """

    period: float
    anchor: np.ndarray
    amplitude: np.ndarray
    cycles: float
    dt: float


def _whole_cycle_stats(
    t: np.ndarray, y: np.ndarray, period: float
) -> tuple[np.ndarray, np.ndarray]:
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


def measure_cycle(demo: Demo, period: float | None) -> DemoCycle:
    """The demo's meta-parameters at ``period`` (None: :func:`estimate_period`'s).

    A given period must fit into the demonstration at least once (DataError).
    """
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
    return DemoCycle(period, anchor, amp, demo.duration / period, dt)


def demo_phases(demo: Demo, cyc: DemoCycle) -> np.ndarray:
    """``2 pi (t - t_0) / T`` of every sample, shape (n_steps,)."""
    return TWO_PI * (demo.t - demo.t[0]) / cyc.period


def harmonics(demo: Demo, cyc: DemoCycle) -> int:
    """Harmonics a Fourier series of the demo can hold: at most 25, and 4 samples each."""
    per_cycle = cyc.period / cyc.dt
    return int(max(1, min(25, per_cycle // 4, demo.n_steps // 4)))
