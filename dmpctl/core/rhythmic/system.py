"""The rhythmic dynamical system: learned parameters, forcing term and limit cycle.

Per dimension, with the phase ``phi = phi_0 + t / tau`` (``tau = T / (2 pi)``), the anchor g
and the amplitude r:

    tau dv/dt = K (g - x) - D v + r f(phi),      tau dx/dt = v.

Its limit cycle is ``x*(phi) = g + r L(phi)`` with ``L`` the periodic solution of
``L'' + D L' + K L = f(phi)`` (:meth:`RhythmicSystem.cycle_table`).

This module holds the numbers and the equations; :class:`dmpctl.core.rhythmic.model.RhythmicDMP`
adds the primitive interface on top (it is kept apart so that rollout and quality, which
the interface calls, can take the system without importing the interface).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.primitive import WeightedKernels
from dmpctl.core.rhythmic.defaults import TWO_PI
from dmpctl.core.rhythmic.kernels import VonMisesKernels
from dmpctl.core.rhythmic.periodic import periodic_response, table_size


@dataclass(frozen=True)
class RhythmicSystem(WeightedKernels):
    """``n_dims`` transformation systems on one phase oscillator.

    Parameters
    ----------
    weights : array, shape (n_kernels, n_dims)
    kernels : VonMisesKernels
    K, D : float
        Stiffness and damping of ``tau dv/dt = K (g - x) - D v + r f(phi)``.
    period : float
        Period T of the demonstration, seconds (``tau = T / (2 pi)``).
    anchor : array, shape (n_dims,)
        Centre of the oscillation g (the mean over whole cycles).
    amplitude : array, shape (n_dims,)
        Learned amplitude r0 per dimension; rollouts scale it.
    cycles : float
        Number of cycles in the demonstration (the default rollout length).
    dt : float
        Sample interval of the demonstration, seconds (the default rollout step).
    names, units : tuple of str, length n_dims
    regression : str
        How the weights were fitted (``ridge`` or ``lwr``), for the record.

    The arrays must not be modified in place (the limit-cycle table is cached).
    """

    weights: np.ndarray
    kernels: VonMisesKernels
    K: float
    D: float
    period: float
    anchor: np.ndarray
    amplitude: np.ndarray
    cycles: float
    dt: float
    names: tuple[str, ...]
    units: tuple[str, ...]
    regression: str = "ridge"

    @property
    def seconds_per_radian(self) -> float:
        """``T / (2 pi)``, the time constant of the phase, ``tau dphi/dt = 1`` (named so
        because ``tau`` means a duration for the other kinds and a factor on the command line)."""
        return self.period / TWO_PI

    @property
    def duration(self) -> float:
        """Duration of the demonstration, ``cycles * period`` seconds."""
        return self.cycles * self.period

    def forcing(self, phi: np.ndarray) -> np.ndarray:
        """``f(phi) (n_steps, n_dims)`` at phases ``phi (n_steps,)``, radians."""
        return self.kernels.forcing(np.asarray(phi, dtype=float), self.weights)

    def cycle_table(self) -> np.ndarray:
        """The unit limit cycle ``L`` and its first four phase derivatives, (5, M, n_dims).

        ``L`` is the periodic solution of ``L'' + D L' + K L = f(phi)`` (anchor 0, amplitude
        1), computed exactly in the Fourier domain from f on M phases
        (:func:`~dmpctl.core.rhythmic.periodic.periodic_response`). It depends on the
        weights, kernels, K and D only, so it is computed once (cached on the system) and
        read by every rollout by quintic Hermite interpolation.
        """
        table = self.__dict__.get("_cycle_table")
        if table is None:
            M = table_size(self.kernels.phase_width())
            grid = TWO_PI * np.arange(M) / M
            table = periodic_response(self.forcing(grid), self.K, self.D, 4)
            table.setflags(write=False)
            self.__dict__["_cycle_table"] = table  # a cache: not a field, frozen or not
        return table
