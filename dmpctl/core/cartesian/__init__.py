"""Cartesian DMPs: a 3-D position DMP and a unit-quaternion orientation DMP in step.

The kind ``cartesian`` of the registry (:data:`KIND`). Modules: ``coordinates`` (the map
between poses and the internal rotation vector), ``trajectory`` (rolled-out poses),
``model`` (what is learned, its stored mapping), ``demo`` (pose demonstrations), ``fit``
(learning), ``rollout`` (exact rollout, single and batched), ``quality`` (reproduction
errors), ``primitive`` (:class:`CartesianDMP`, the interface), ``kind`` (:data:`KIND`),
``options`` (the rollout options, without numpy), ``relative`` (goal-relative orientation).

Position (Ude et al. 2014, sec. II) is the discrete DMP of :mod:`dmpctl.core.discrete.fit`,
three transformation systems on the canonical system ``tau ds/dt = -alpha s``.

Orientation is a unit quaternion ``q`` (w, x, y, z, see :mod:`dmpctl.core.quaternion`)
driven to the goal orientation ``g`` through the logarithmic map. Ude et al. (2014, eq. 16)
attract ``q`` with ``K 2 log(g q*)`` and integrate ``tau dq/dt = 1/2 eta q``; here the same
attractor is written in the coordinates it is measured in, the rotation vector of ``q``
relative to the goal,

    e(t) = 2 log(q(t) g*)            so that       q(t) = exp(e(t) / 2) g,

and the transformation system acts on e (the formulation of Koutras & Doulgeri 2020, "A
correct formulation for the orientation dynamic movement primitives for robot control in
the Cartesian space"):

    pastor:    tau dv/dt = -K e - D v + K e0 p(u) + K f,       tau de/dt = v
    ijspeert:  tau dv/dt = -K e - D v - e0 f

that is, the discrete DMP with goal 0 and start ``e0 = 2 log(q0 g*)``, sharing the phase s,
the gates p and q of the forcing term (:mod:`dmpctl.core.gating`), the kernels and the time
constant tau with the position. A new goal orientation is reached goal-relatively by
default (:mod:`dmpctl.core.cartesian.relative`). Consequences:

* the orientation system is linear, so it is integrated exactly (no step error) by the same
  machinery as the position (:func:`dmpctl.core.discrete.rollout.rollout`), vectorized in
  time, and a change of tau stretches position and orientation identically;
* ``q = exp(e / 2) g`` is unit-norm to rounding at every sample, and continuous in time, so it
  never flips sign; the gates are 0 from tau on, so e -> 0 and q reaches g;
* the world-frame angular velocity is ``omega = J_l(e) de/dt`` (left Jacobian of SO(3),
  :func:`dmpctl.core.quaternion.angular_velocity`); close to the goal ``omega ~ de/dt``, so
  near the goal this is Ude's system.

The winding (which way round a rotation goes) is taken from the continuous-sign
demonstration: a turn of 200 degrees is learned as 200 degrees, not -160. For a new goal the
sign of ``g`` is chosen so that the start-to-goal rotation ``g q0*`` lies in the hemisphere
of the learned one (``winding="learned"``) or is the shortest rotation (``"shortest"``).
"""

from __future__ import annotations

from dmpctl.core.lazy import lazy_exports

#: Public name -> the module of this package that defines it (imported on first use, so
#: that the light ``options`` module does not pull in the numerical code).
#: module (absolute, or a submodule of this package) -> the names it exports here
_EXPORTS = {
    "coordinates": "INTERNAL_NAMES MAX_TURN POSE_NAMES POSITION_NAMES",
    "demo": "is_pose pose_columns",
    "fit": "DEFAULT_CARTESIAN_K learn_cartesian learn_kind",
    "kind": "KIND",
    "model": "MAPPING_VERSION CartesianModel",
    "primitive": "CartesianDMP",
    "quality": "CartesianFitQuality cartesian_reproduction_error",
    "relative": "DEFAULT_ORIENTATION ORIENTATIONS turn_map",
    "rollout": "WINDINGS orient_goal rollout_cartesian rollout_cartesian_batch",
    "trajectory": "PoseBatchTrajectory PoseTrajectory",
}


__getattr__, __dir__, __all__ = lazy_exports(globals(), _EXPORTS)
