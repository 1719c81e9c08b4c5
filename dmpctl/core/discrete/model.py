"""The learned discrete DMP: weights and parameters, nothing else."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.basis import Kernels
from dmpctl.core.formulation import FORMULATIONS, Formulation, formulation
from dmpctl.errors import DataError

MAPPING_VERSION = 1


@dataclass(frozen=True)
class DMP:
    """A discrete DMP with ``n_dims`` transformation systems on one canonical system.

    Parameters
    ----------
    weights : array, shape (n_kernels, n_dims)
    kernels : Kernels
        Centers and widths on the phase, shape (n_kernels,) each.
    formulation : {"pastor", "ijspeert"}
    K, D : float
        Stiffness and damping of ``tau dv/dt = K (g - x) - D v + ...``.
    alpha : float
        Phase constant of ``tau ds/dt = -alpha s``.
    x0, goal, v0 : array, shape (n_dims,)
        Start, goal and initial velocity (per second) of the demonstration.
    tau : float
        Duration of the demonstration in seconds (the time constant).
    dt : float
        Sample interval of the demonstration in seconds (the default rollout step).
    names, units : tuple of str, length n_dims
    regression : str
        How the weights were fitted (``ridge`` or ``lwr``), for the record.
    """

    weights: np.ndarray
    kernels: Kernels
    formulation: str
    K: float
    D: float
    alpha: float
    x0: np.ndarray
    goal: np.ndarray
    v0: np.ndarray
    tau: float
    dt: float
    names: tuple[str, ...]
    units: tuple[str, ...]
    regression: str = "ridge"

    @property
    def n_dims(self) -> int:
        return self.weights.shape[1]

    @property
    def n_kernels(self) -> int:
        return self.weights.shape[0]

    @property
    def kind(self) -> str:
        return "discrete"

    @property
    def system(self) -> Formulation:
        return formulation(self.formulation, self.K)

    def forcing(self, s: np.ndarray) -> np.ndarray:
        """``f(s) (n_steps, n_dims)`` at phases ``s (n_steps,)`` (review, eq. 2)."""
        return self.kernels.forcing(np.asarray(s, dtype=float), self.weights)

    def to_mapping(self) -> dict:
        """Plain arrays, numbers and strings: what the HDF5 library stores."""
        return {
            "version": MAPPING_VERSION,
            "formulation": self.formulation,
            "weights": np.array(self.weights, dtype=float),
            "centers": np.array(self.kernels.centers, dtype=float),
            "widths": np.array(self.kernels.widths, dtype=float),
            "placement": self.kernels.placement,
            "K": float(self.K),
            "D": float(self.D),
            "alpha": float(self.alpha),
            "x0": np.array(self.x0, dtype=float),
            "goal": np.array(self.goal, dtype=float),
            "v0": np.array(self.v0, dtype=float),
            "tau": float(self.tau),
            "dt": float(self.dt),
            "names": tuple(self.names),
            "units": tuple(self.units),
            "regression": self.regression,
        }

    @classmethod
    def from_mapping(cls, m, where: str = "") -> DMP:
        """Rebuild from :meth:`to_mapping`'s output; DataError names what is wrong."""
        pre = f"{where}: " if where else ""
        required = (
            "formulation weights centers widths K D alpha x0 goal v0 tau dt names units".split()
        )
        missing = [k for k in required if k not in m]
        if missing:
            raise DataError(f"{pre}primitive is missing {', '.join(missing)}")
        if m["formulation"] not in FORMULATIONS:
            raise DataError(f"{pre}unknown formulation {m['formulation']!r}")
        w = np.asarray(m["weights"], dtype=float)
        if w.ndim != 2:
            raise DataError(f"{pre}weights must be 2-D, got shape {w.shape}")
        n_k, n_d = w.shape
        arrays = {}
        for key, shape in (
            ("centers", (n_k,)),
            ("widths", (n_k,)),
            ("x0", (n_d,)),
            ("goal", (n_d,)),
            ("v0", (n_d,)),
        ):
            a = np.asarray(m[key], dtype=float)
            if a.shape != shape:
                raise DataError(f"{pre}{key} must have shape {shape}, got {a.shape}")
            arrays[key] = a
        names = tuple(str(x) for x in m["names"])
        units = tuple(str(x) for x in m["units"])
        if len(names) != n_d or len(units) != n_d:
            raise DataError(f"{pre}names and units must have {n_d} entries")
        scalars = {k: float(m[k]) for k in ("K", "D", "alpha", "tau", "dt")}
        for k, v in scalars.items():
            if not np.isfinite(v) or (k != "alpha" and v <= 0) or v < 0:
                raise DataError(f"{pre}{k} must be positive and finite, got {v!r}")
        if not all(np.isfinite(a).all() for a in (w, *arrays.values())):
            raise DataError(f"{pre}primitive contains NaN or inf")
        return cls(
            weights=w,
            kernels=Kernels(arrays["centers"], arrays["widths"], str(m.get("placement", "time"))),
            formulation=str(m["formulation"]),
            x0=arrays["x0"],
            goal=arrays["goal"],
            v0=arrays["v0"],
            names=names,
            units=units,
            regression=str(m.get("regression", "ridge")),
            **scalars,
        )
