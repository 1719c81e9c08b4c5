"""The rhythmic DMP as a primitive (:class:`dmpctl.core.primitive.Primitive`) and a record.

One meaning per name: ``goal`` is the anchor g (the centre of the oscillation is the
rhythmic system's goal), ``x0`` the learned limit cycle's point at phase 0,
``g + r0 L(0)`` (where a default rollout starts), ``duration`` the demonstration's
``cycles * period`` seconds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from dmpctl.core.mapping import MappingReader
from dmpctl.core.primitive import (
    BatchRequest,
    BatchRollout,
    Rollout,
    RolloutOption,
    RolloutRequest,
    State,
    check_options,
    state_at,
)
from dmpctl.core.rhythmic.defaults import REGRESSIONS
from dmpctl.core.rhythmic.kernels import VonMisesKernels
from dmpctl.core.rhythmic.options import ROLLOUT_OPTIONS
from dmpctl.core.rhythmic.quality import rhythmic_reproduction_error
from dmpctl.core.rhythmic.requests import (
    movement_duration,
    rollout_batch_request,
    rollout_request,
)
from dmpctl.core.rhythmic.system import RhythmicSystem
from dmpctl.core.trajectory import Trajectory
from dmpctl.core.validation import finite_rollout

MAPPING_VERSION = 1
_REQUIRED = "weights centers widths K D period anchor amplitude cycles dt names units".split()


@dataclass(frozen=True)
class RhythmicDMP(RhythmicSystem):
    """A rhythmic DMP: the :class:`~dmpctl.core.rhythmic.system.RhythmicSystem` (its
    fields and equations) behind the primitive interface.

    Rollout requests are read as :mod:`dmpctl.core.rhythmic.requests` describes (options
    ``cycles``, ``amplitude``, ``anchor``, ``period``; the goal is the anchor).
    """

    kind: ClassVar[str] = "rhythmic"
    rollout_options: ClassVar[tuple[RolloutOption, ...]] = ROLLOUT_OPTIONS

    @property
    def point_names(self) -> tuple[str, ...]:
        return self.names

    @property
    def goal(self) -> np.ndarray:
        """The anchor g, shape (n_dims,)."""
        return self.anchor

    @property
    def x0(self) -> np.ndarray:
        """``g + r0 L(0)``, shape (n_dims,): the first sample of a default rollout."""
        return self.amplitude * self.cycle_table()[0, 0] + self.anchor

    @finite_rollout
    def rollout(self, request: RolloutRequest) -> Rollout:
        check_options(self, request.options)
        return rollout_request(self, request)

    def movement_duration(self, request: RolloutRequest) -> float:
        """The request's duration, or its cycles times its period (seconds)."""
        return movement_duration(self, request)

    @finite_rollout
    def rollout_batch(self, request: BatchRequest) -> BatchRollout:
        check_options(self, request.options)
        return rollout_batch_request(self, request)

    def handover(self, traj: Trajectory, k: int) -> State:
        return state_at(traj, k)

    def quality(self, demo) -> dict[str, float]:
        """rmse, max_error, final_error of the limit cycle at the demo's own period,
        anchor, amplitude and phase (:func:`~.quality.rhythmic_reproduction_error`)."""
        return rhythmic_reproduction_error(self, demo).to_dict()

    def listing(self) -> dict[str, Any]:
        return {"duration": float(self.duration), "period": float(self.period)}

    def to_mapping(self) -> dict:
        """Plain arrays, numbers and strings: what the HDF5 library stores."""
        return {
            "version": MAPPING_VERSION,
            "weights": np.array(self.weights, dtype=float),
            "centers": np.array(self.kernels.centers, dtype=float),
            "widths": np.array(self.kernels.widths, dtype=float),
            "K": float(self.K),
            "D": float(self.D),
            "period": float(self.period),
            "anchor": np.array(self.anchor, dtype=float),
            "amplitude": np.array(self.amplitude, dtype=float),
            "cycles": float(self.cycles),
            "dt": float(self.dt),
            "names": tuple(self.names),
            "units": tuple(self.units),
            "regression": self.regression,
        }

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any], where: str = "") -> RhythmicDMP:
        """Rebuild from :meth:`to_mapping`'s output; DataError names what is wrong."""
        r = MappingReader(m, "rhythmic", where)
        r.require(_REQUIRED)
        r.version(MAPPING_VERSION)
        weights = r.array("weights", (None, None))
        n_k, n_d = weights.shape
        widths = r.array("widths", (n_k,), positive=True)
        return cls(
            weights=weights,
            kernels=VonMisesKernels(r.array("centers", (n_k,)), widths),
            K=r.number("K"),
            D=r.number("D"),
            period=r.number("period"),
            anchor=r.array("anchor", (n_d,)),
            amplitude=r.array("amplitude", (n_d,)),
            cycles=r.number("cycles"),
            dt=r.number("dt"),
            names=r.names("names", n_d),
            units=r.names("units", n_d),
            regression=r.text("regression", REGRESSIONS, default="ridge"),
        )
