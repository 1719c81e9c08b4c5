"""The learned discrete DMP: weights and parameters, and the primitive interface on them.

:class:`DMP` implements :class:`dmpctl.core.primitive.Primitive`: its rollouts are the
exact ones of :mod:`dmpctl.core.discrete.rollout`, or with coupling terms the RK4 of
:mod:`dmpctl.core.coupling.stepper`; its quality is that of
:mod:`dmpctl.core.discrete.quality`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

import dmpctl.core.discrete.quality as discrete_quality
import dmpctl.core.discrete.rollout as exact
from dmpctl.core.basis import Kernels
from dmpctl.core.demo import Demo
from dmpctl.core.discrete.options import ROLLOUT_OPTIONS
from dmpctl.core.formulation import FORMULATIONS, Formulation, formulation
from dmpctl.core.gating import GATES, gate_signals, tail_signals, time_of_phase
from dmpctl.core.mapping import MappingReader
from dmpctl.core.primitive import (
    BatchRequest,
    BatchRollout,
    Rollout,
    RolloutOption,
    RolloutRequest,
    State,
    WeightedKernels,
    check_options,
    state_at,
)
from dmpctl.core.regression import REGRESSIONS
from dmpctl.core.trajectory import Trajectory
from dmpctl.core.validation import check_batch, check_positive, check_vector, finite_rollout
from dmpctl.errors import UsageError

#: Version 3 has tail signals (``tail_weights``, a gate with tails: ``linear_tail``);
#: version 2 the gated forcing term without them (``gate``); version 1, the ungated form
#: (the gate ``phase``). Each is still read and written for primitives learned in it.
MAPPING_VERSION = 3
VERSIONS = (1, 2, 3)

#: The keys every stored discrete primitive has (``version``, ``placement`` and
#: ``regression`` may be absent in early records; ``gate`` is in versions 2 and 3 only).
REQUIRED = "formulation weights centers widths K D alpha x0 goal v0 tau dt names units".split()


@dataclass(frozen=True)
class DMP(WeightedKernels):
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
        Duration of the demonstration in seconds (the time constant; ``duration``).
    dt : float
        Sample interval of the demonstration in seconds (the default rollout step).
    names, units : tuple of str, length n_dims
        The dimensions, which are also the point coordinates (``point_names``).
    regression : str
        How the weights were fitted (``ridge`` or ``lwr``), for the record.
    gate : str
        The gates of the Pastor term and the forcing term (:mod:`dmpctl.core.gating`):
        ``phase`` (both s, the ungated form of mapping version 1) or gates that reach 0
        at t = tau.
    pastor_weights : array, shape (n_dims,), or None
        The weight of the Pastor signal p in the forcing term of a gated primitive,
        ``f = q sum w_i psi_i / sum psi_i + w_p p`` (None: 0, the ungated form).
    tail_weights : array, shape (n_tails, n_dims), or None
        The weights c_j of the gate's tail signals ``q u^k_j`` (:mod:`dmpctl.core.gating`;
        None: a gate without tails).
    """

    kind: ClassVar[str] = "discrete"
    rollout_options: ClassVar[tuple[RolloutOption, ...]] = ROLLOUT_OPTIONS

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
    gate: str = "phase"
    pastor_weights: np.ndarray | None = None
    tail_weights: np.ndarray | None = None

    def __post_init__(self) -> None:
        n_t = len(GATES[self.gate].tails) if self.gate in GATES else 0
        shape = None if self.tail_weights is None else np.shape(self.tail_weights)
        if shape != (None if n_t == 0 else (n_t, self.n_dims)):
            want = "none" if n_t == 0 else f"shape ({n_t}, {self.n_dims})"
            raise UsageError(f"tail_weights of gate {self.gate!r}: {want}, got {shape}")

    @property
    def basis_weights(self) -> np.ndarray:
        """The weights of ``r``'s columns, ``(n_kernels + n_tails, n_dims)``: the kernels',
        then the tails' (the kernels' own array when there are no tails)."""
        if self.tail_weights is None:
            return self.weights
        return np.concatenate([self.weights, self.tail_weights])

    def with_basis_weights(self, w: np.ndarray) -> DMP:
        """This DMP with :attr:`basis_weights` ``w (n_kernels + n_tails, n_dims)``."""
        n = self.n_kernels
        return replace(
            self, weights=w[:n], tail_weights=None if self.tail_weights is None else w[n:]
        )

    @property
    def point_names(self) -> tuple[str, ...]:
        return self.names

    @property
    def duration(self) -> float:
        return self.tau

    @property
    def system(self) -> Formulation:
        return formulation(self.formulation, self.K)

    def forcing(self, s: np.ndarray) -> np.ndarray:
        """``f(s) (n_steps, n_dims)`` at phases ``s (n_steps,)`` (review, eq. 2, gated)."""
        return self.drive(np.asarray(s, dtype=float))[1]

    def drive(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The Pastor signal ``p (n,)`` and the forcing term ``f (n, n_dims)`` at phases ``s``.

        ``f = q sum w_i psi_i / sum psi_i + w_p p`` (:mod:`dmpctl.core.gating`); the
        ungated ``phase`` form is ``p = q = s``, ``w_p = 0``.
        """
        if self.gate == "phase":
            return s, self.kernels.forcing(s, self.weights)
        u = time_of_phase(self.alpha, s)
        sig = gate_signals(self.gate, self.alpha, u)
        p, q = sig.p, sig.q
        r = self.kernels.means(s) @ self.weights
        if self.tail_weights is not None:
            r += tail_signals(self.gate, u)[0] @ self.tail_weights
        f = q[:, None] * r
        f += p[:, None] * self.pastor_weights
        return p, f

    # -- the primitive interface ---------------------------------------------------------

    @finite_rollout
    def rollout(self, request: RolloutRequest) -> Rollout:
        """One rollout (exact, or RK4 with the request's coupling terms)."""
        check_options(self, request.options)
        x0, v0 = request.start, request.v0
        if request.state is not None:
            if x0 is not None or v0 is not None:
                raise UsageError("a rollout from a state takes no start or v0")
            x0, v0 = request.state.x, request.state.v
        goal = np.array(self.goal)  # the rollout's own, not the model's array
        if request.goal is not None:
            goal = check_vector(request.goal, self.n_dims, "goal")
        duration = self.duration_of(request.duration, request.time_scale)
        if not request.couplings:
            traj = exact.rollout(
                self,
                x0=x0,
                goal=goal,
                duration=duration,
                dt=request.dt,
                v0=v0,
                t_end=request.t_end,
                grid=request.grid,
            )
            return Rollout(traj, path=traj, goal=goal)
        from dmpctl.core.coupling.stepper import rollout_coupled

        traj = rollout_coupled(
            self,
            x0=x0,
            goals=goal,
            v0=v0,
            duration=duration,
            dt=request.dt,
            t_end=request.t_end,
            couplings=request.couplings,
            grid=request.grid,
        ).run(0)
        return Rollout(traj, path=traj, goal=goal)

    def movement_duration(self, request: RolloutRequest) -> float:
        """The requested duration, or the learned one times ``time_scale``."""
        return self.duration_of(request.duration, request.time_scale)

    @finite_rollout
    def rollout_batch(self, request: BatchRequest) -> BatchRollout:
        """Many rollouts on one grid (exact, or RK4 vectorized across runs with couplings)."""
        check_options(self, request.options)
        goals = self.goal[None] if request.goals is None else request.goals
        goals = check_batch(goals, self.n_dims, "goals")
        shared = {
            "x0": request.starts,
            "duration": self.duration_of(request.duration, request.time_scale),
            "dt": request.dt,
            "t_end": request.t_end,
        }
        if request.couplings:
            from dmpctl.core.coupling.stepper import rollout_coupled

            traj = rollout_coupled(self, goals=goals, couplings=request.couplings, **shared)
        else:
            traj = exact.rollout_batch(self, goals=goals, **shared)
        goals = np.array(np.broadcast_to(goals, (traj.n_runs, self.n_dims)))
        return BatchRollout(traj, path=traj, goals=goals)

    def duration_of(self, duration: float | None, time_scale: float) -> float:
        """The requested duration, or the learned one times ``time_scale``."""
        if duration is not None:
            return duration
        return self.tau * check_positive(time_scale, "time_scale")

    def handover(self, traj: Trajectory, k: int) -> State:
        return state_at(traj, k)

    def quality(self, demo: Demo) -> dict[str, float]:
        return discrete_quality.reproduction_error(self, demo).to_dict()

    def listing(self) -> dict[str, Any]:
        return {"duration": float(self.tau)}

    # -- storage -----------------------------------------------------------------------

    def to_mapping(self) -> dict:
        """Plain arrays, numbers and strings: what the HDF5 library stores."""
        out = {
            "version": mapping_version(self.gate),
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
        return {**out, **self.gate_fields()}

    def gate_fields(self) -> dict:
        """The stored fields of the gated forcing term (none for the phase form, version 1):
        ``gate``, ``pastor_weights`` and, with tails, ``tail_weights``."""
        out: dict = {}
        if self.gate != "phase":
            out["gate"] = self.gate
            out["pastor_weights"] = np.array(self.pastor_weights, dtype=float)
        if self.tail_weights is not None:
            out["tail_weights"] = np.array(self.tail_weights, dtype=float)
        return out

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any], where: str = "") -> DMP:
        """Rebuild from :meth:`to_mapping`'s output; DataError names what is wrong."""
        r = MappingReader(m, cls.kind, where)
        r.require(REQUIRED)
        gate = read_gate(r)
        w = r.array("weights", (None, None))
        n_k, n_d = w.shape
        wp = None if gate == "phase" else r.array("pastor_weights", (n_d,))
        wt = read_tail_weights(r, gate, n_d)
        return cls(
            weights=w,
            kernels=Kernels(
                r.array("centers", (n_k,)),
                r.array("widths", (n_k,), positive=True),
                r.text("placement", default="time"),
            ),
            formulation=r.text("formulation", FORMULATIONS),
            K=r.number("K"),
            D=r.number("D"),
            alpha=r.number("alpha"),
            x0=r.array("x0", (n_d,)),
            goal=r.array("goal", (n_d,)),
            v0=r.array("v0", (n_d,)),
            tau=r.number("tau"),
            dt=r.number("dt"),
            names=r.names("names", n_d),
            units=r.names("units", n_d),
            regression=r.text("regression", REGRESSIONS, default="ridge"),
            gate=gate,
            pastor_weights=wp,
            tail_weights=wt,
        )


def mapping_version(gate: str) -> int:
    """The mapping version a primitive with this gate is stored in: 1 ungated, 2 gated, 3
    gated with tail signals."""
    if gate == "phase":
        return 1
    return MAPPING_VERSION if GATES[gate].tails else 2


def read_tail_weights(r: MappingReader, gate: str, n_dims: int) -> np.ndarray | None:
    """``tail_weights (n_tails, n_dims)`` of a stored gate with tails (None: without)."""
    n_t = len(GATES[gate].tails)
    return r.array("tail_weights", (n_t, n_dims)) if n_t else None


def read_gate(r: MappingReader) -> str:
    """The gate of a stored mapping: ``phase`` in version 1, its ``gate`` key in versions
    2 (a gate without tails) and 3 (with tails, and then ``tail_weights``)."""
    version = r.version(VERSIONS)
    if version == 1:
        return "phase"
    r.require(["gate", "pastor_weights"] + (["tail_weights"] if version == 3 else []))
    known = [g for g in GATES if g != "phase" and mapping_version(g) == version]
    return r.text("gate", known)
