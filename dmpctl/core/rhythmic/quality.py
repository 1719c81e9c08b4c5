"""How well a rhythmic DMP reproduces a demonstration, at the demo's own meta-parameters.

The demo's period, anchor and amplitude are measured as in learning
(:mod:`dmpctl.core.rhythmic.measure`) and its phase found by aligning Fourier series; the
limit cycle with these is compared with every sample.
"""

from __future__ import annotations

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.core.quality import FitQuality
from dmpctl.core.rhythmic.fourier import fourier, phase_shift
from dmpctl.core.rhythmic.measure import DemoCycle, demo_phases, harmonics, measure_cycle
from dmpctl.core.rhythmic.rollout import rollout_rhythmic
from dmpctl.core.rhythmic.system import RhythmicSystem


def demo_phase(
    dmp: RhythmicSystem, demo: Demo, period: float, anchor: np.ndarray, amplitude: np.ndarray
) -> float:
    """Phase (radians) of the limit cycle at the demo's first sample, by alignment.

    The demo, centred on ``anchor`` and divided by ``amplitude`` (n_dims,), is compared
    with the unit limit cycle by circular cross-correlation of Fourier series.
    """
    dt = float(np.median(np.diff(demo.t)))
    cyc = DemoCycle(period, anchor, amplitude, demo.duration / period, dt)
    n_harm = harmonics(demo, cyc)
    table = dmp.cycle_table()[0]
    M = table.shape[0]
    spec = np.fft.rfft(table, axis=0)[: n_harm + 1] * (2.0 / M)
    spec[0] *= 0.5
    ref = spec  # c_k of L(phi) = Re sum c_k exp(i k phi)
    own = fourier(demo_phases(demo, cyc), (demo.y - anchor) / amplitude, n_harm)
    return phase_shift(ref, own)


def rhythmic_reproduction_error(
    dmp: RhythmicSystem, demo: Demo, period: float | None = None
) -> FitQuality:
    """Errors of the limit cycle against a demonstration, at the demo's own meta-parameters.

    The demo's period (``period``, else
    :func:`~dmpctl.core.rhythmic.period.estimate_period`), anchor and amplitude are
    measured as in learning and its phase is found by :func:`demo_phase`; the limit cycle
    with these is compared with every sample (linear interpolation for a non-uniform grid).
    ``final_error`` is the largest deviation at the last sample.
    """
    cyc = measure_cycle(demo, period)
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
