"""Gates of the discrete DMP: the signals that end the Pastor term and the forcing term.

The transformation system of a discrete DMP (:mod:`dmpctl.core.formulation`) takes the
Pastor term through a signal p(u) and the forcing term through a gate q(u), ``u = t / tau``:

    pastor:   tau dv/dt = K (g - x) - D v - K (g - x0) p(u) + K f
    ijspeert: tau dv/dt = K (g - x) - D v + (g - x0) f
    f = q(u) (sum_i w_i psi_i(s) / sum_i psi_i(s) + sum_j c_j u^k_j) + w_p p(u),
    s = exp(-alpha u)

The kernels psi_i sit on the phase s; p and q say when the two terms act (a gate's
name in :data:`GATES`):

* ``phase`` (mapping version 1): ``p = q = s``. Both terms decay with the phase and never
  reach 0, so alpha must be large (15) for them to be small at tau; the last kernels'
  regressors are then tiny (3e-7 at tau) and their weights grow without bound in the fit.
* the others: p and q are exactly 0 from u = 1 on, so the rollout after tau is the free
  response of the critically damped spring to the goal, and alpha only places the
  kernels (a slow phase fits better). ``q`` falls linearly to 0 at u = 1 (like the
  forcing target of a movement that comes to rest, whose acceleration falls to 0: the
  regressors vanish no faster than their targets); ``p`` is a smoothstep
  ``1 - 3 w^2 + 2 w^3``, ``w = u / u_p`` (0 from u_p on, with its slope), times a decay
  ``exp(-rate u)`` (``linear_phase``: s itself; ``linear_fast``: rate 15). The forcing
  term has p as one more regressor with its own weight w_p
  (``f = q sum w_i psi_i / sum psi_i + w_p p``), so p's shape costs the fit nothing and
  can be chosen for what a new goal does: the sooner p has decayed, the sooner the
  system is at a new goal (the lag of the critically damped spring behind
  ``g - (g - x0) p``).

Tail signals (mapping version 3; ``linear_tail`` has one, k = 24): ``q u^k_j`` with their
own weights c_j. A movement that comes to rest ends with a forcing target ``f ~ sigma (1 - u)``, but
before that its deceleration into the goal often changes faster than the kernels can
follow, so that ``f / q`` rises steeply over the last tenth of the movement. The kernels'
normalized mean cannot follow that with few kernels, and the rows that make the
reproduction end at rest at its goal (:mod:`dmpctl.core.discrete.endpoint`) then pull the
whole end of the fit. Powers of u are 0 for most of the movement and steep at its end,
and they add to the mean rather than compete in its normalization; more kernels instead
help far less (bench/bench_fidelity.py compares them, and the ungated alpha = 4.6 form with
as many weights: bench/results.md, "Fidelity"). One tail: two (u^8 and u^16) fitted about
as well, but cancelled each other and the last kernel in part, with far larger weights.

q has a kink at u = 1: the exact rollout (:mod:`dmpctl.core.discrete.rollout`) takes its
one-sided derivatives where u = 1 is a grid node and splits the step across it where it is
not (:func:`dmpctl.core.lti.split_step`). A q that vanishes with its slope (a smoothstep)
has no kink, but its regressors then vanish faster than the targets of a movement coming
to rest, and the fit could not follow the last part of the movement.

The default was chosen by bench/bench_fidelity.py (bench/results.md, "Fidelity"):
:data:`dmpctl.core.defaults.DEFAULT_GATE`. Where the phase runs freely u is exact; with
phase stopping (:mod:`dmpctl.core.coupling.stepper`) u is the phase's own
``-ln(s) / alpha``, so the gates stop with the phase.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.errors import UsageError


@dataclass(frozen=True)
class Gate:
    """A gate's parameters: ``p = exp(-rate u) smoothstep(u / end)`` (rate None: alpha,
    the kernels' phase), whether the forcing gate q is ``1 - u`` (else s, ungated) and the
    powers k_j of its tail signals ``q u^k_j`` (m,)."""

    pastor_rate: float | None
    pastor_end: float
    linear: bool
    tails: tuple[float, ...] = ()


#: The stored gates (``phase`` only in version-1 mappings, which have no ``gate`` key).
GATES: dict[str, Gate] = {
    "phase": Gate(None, 1.0, False),
    "linear": Gate(0.0, 1.0, True),
    "linear_half": Gate(0.0, 0.5, True),
    "linear_phase": Gate(None, 1.0, True),
    "linear_fast": Gate(15.0, 1.0, True),
    "linear_tail": Gate(15.0, 1.0, True, (24.0,)),
}


@dataclass(frozen=True)
class Signals:
    """``s``, the Pastor signal p and the forcing gate q with their u-derivatives.

    q has a kink at u = 1: ``dq`` is its derivative from the right (what a step starting
    there sees), ``dq_left`` from the left (what a step ending there sees). A grid node
    within 1e-9 of u = 1 is taken to be u = 1.
    """

    s: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    dq_left: np.ndarray


def check_gate(gate: str) -> str:
    """``gate`` if it is one of :data:`GATES`, else UsageError naming the known ones."""
    if gate not in GATES:
        raise UsageError(f"unknown gate {gate!r} (known: {', '.join(GATES)})")
    return gate


def _smoothstep(u: np.ndarray, end: float) -> tuple[np.ndarray, np.ndarray]:
    """``1 - 3 w^2 + 2 w^3`` for ``w = min(u / end, 1)``, and its u-derivative."""
    w = np.clip(u / end, 0.0, 1.0)
    return 1.0 - w * w * (3.0 - 2.0 * w), (-6.0 / end) * w * (1.0 - w)


def gate_signals(gate: str, alpha: float, u: np.ndarray) -> Signals:
    """The signals at normalized times ``u >= 0`` (module docstring)."""
    u = np.asarray(u, dtype=float)
    s = np.exp(-alpha * u)
    g = GATES[gate]
    if not g.linear:
        ds = -alpha * s
        return Signals(s, s, ds, s, ds, ds)
    p, dp = _smoothstep(u, g.pastor_end)
    rate = alpha if g.pastor_rate is None else g.pastor_rate
    if rate:
        decay = s if g.pastor_rate is None else np.exp(-rate * u)
        dp = decay * (dp - rate * p)
        p = decay * p
    u = np.where(np.abs(u - 1.0) <= 1e-9, 1.0, u)
    q = np.where(u < 1.0, 1.0 - u, 0.0)
    return Signals(s, p, dp, q, np.where(u < 1.0, -1.0, 0.0), np.where(u <= 1.0, -1.0, 0.0))


def gates_of_phase(gate: str, alpha: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """p and q at phases ``s`` (of a phase that may have been stopped)."""
    if not GATES[gate].linear:
        return s, s
    sig = gate_signals(gate, alpha, time_of_phase(alpha, s))
    return sig.p, sig.q


def time_of_phase(alpha: float, s: np.ndarray) -> np.ndarray:
    """``u = -ln(s) / alpha`` (inf at s = 0)."""
    with np.errstate(divide="ignore"):
        return -np.log(s) / alpha


def tail_signals(
    gate: str, u: np.ndarray, derivative: bool = True
) -> tuple[np.ndarray, np.ndarray | None]:
    """``u^k_j`` and their u-derivatives (None if not asked), (n, m) each, for the gate's
    tail powers (m may be 0); constant from u = 1 on, where q is 0."""
    k = np.asarray(GATES[gate].tails, dtype=float)
    w = np.minimum(np.asarray(u, dtype=float), 1.0)[:, None]
    values = w**k
    if not derivative:
        return values, None
    return values, np.where(w < 1.0, k * w ** (k - 1.0), 0.0)
