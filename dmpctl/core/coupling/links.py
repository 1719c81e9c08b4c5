r"""Obstacles for a whole arm (Maciejewski and Klein 1985) as a joint-space coupling term.

A joint-space DMP over a robot's ``n`` joints ``q`` (``x = q``, ``v = tau dq/dt``) gets

.. math::

    \varphi = \tau^2 \Big[ \underbrace{(1 - h)\, J^+ a_e}_{\text{primary: the tool on course}}
    + \sum_j \underbrace{(1 - h_j)\, (J_{n,j} N)^+ a_j + h_j\, J_{n,j}^+ a_j}_{
    \text{secondary: the links clear of obstacle } j} \Big]

with, at the configuration ``q`` and joint velocity ``dq = v / tau``:

* ``J (6, n)`` the end effector's Jacobian (linear and angular velocity, base-frame axes),
  ``J^+ = J^T (J J^T + lambda^2 I)^-1`` its damped least-squares inverse and
  ``N = I - J^+ J`` the projector on (nearly) its null space: joint motion that leaves the
  end effector where it is.
* Control points ``c_i`` on the links (each with a radius ``rho_i``); for obstacle ``j``
  (center ``o_j``, radius ``R_j``) the nearest one, ``i* = argmin_i d_ij``,
  ``d_ij = ||c_i - o_j|| - R_j - rho_i``, its outward normal ``n_j = (c_i - o_j) / ||.||``
  and ``J_{n,j} = n_j^T J_{c_i} (1, n)``, the rate of the distance (``J_{c_i}`` the point's
  positional Jacobian: ``u_k x (c_i - p_k)`` for a revolute joint ``k`` of axis ``u_k``
  through ``p_k`` that moves the point, ``u_k`` for a prismatic one, 0 otherwise).
* The repulsion, an acceleration of the point along ``n_j`` that grows as the distance
  falls below the margin ``m``: a spring and, on approach, a damper,
  ``a_j = w^2 (m - d) + 2 w max(-J_{n,j} dq, 0) s``, ``s = min(1, 4 (m - d) / m)``
  (the damper fades in over the first quarter of the margin), 0 for ``d >= m``.
* The secondary task of Maciejewski and Klein: ``(J_{n,j} N)^+ = N J_{n,j}^T / (J_{n,j} N
  J_{n,j}^T + mu^2)``, the smallest null-space joint acceleration that gives the point the
  acceleration ``a_j`` away from the obstacle (damped by ``mu`` where the null space
  cannot move it: a point on the tool).
* Priority hand-over: below a critical distance ``d_c = critical m`` the links cannot be
  cleared in the null space alone, and the repulsion takes over from the primary task:
  ``h_j = clip((d_c - d) / d_c, 0, 1)``, ``h = max_j h_j``; then the end effector's path
  changes (``J_{n,j}^+ = J_{n,j}^T / (J_{n,j} J_{n,j}^T + mu^2)``, the whole arm).
* The primary task holds the end effector on the unperturbed rollout's path ``p_r(t),
  R_r(t)`` (velocities ``dp_r, w_r``) where one is known (:meth:`LinkAvoidance.
  with_unperturbed`, which the stepper calls), as closed-loop inverse kinematics:
  ``a_e = k^2 e + 2 k de``, ``e = [p_r - p; 1/2 sum_i r_i x r_{r,i}]`` (``r_i`` the columns
  of the rotations), ``de = [dp_r - J_p dq; w_r - J_w dq]``. The null-space push alone
  keeps the tool on course only to first order: the self-motion manifold is curved.

* Joint limits (where the robot has them): a repulsion inside a band ``b`` (a fraction
  of the joint's range) at each limit, the wanted joint acceleration ``g = w_l^2 (d_lo -
  d_hi)`` plus an approach damper (depths ``d_lo = max(lo + b - q, 0)``, ``d_hi = max(q -
  hi + b, 0)``), reached in the null space like an obstacle's push: ``(e_k^T N)^+ g``
  (:func:`dmpctl.core.coupling.armkernels._limits`). Where a limit and an obstacle both
  need the null space (the Panda has one redundant joint) the hand-over above lets the
  tool give way.

Only the kinematics is needed, as arrays: :class:`ArmGeometry` carries the chain (fixed
joint transforms, axes, types, control points per link) built outside core
(:mod:`dmpctl.robot.links`) and the static layout (which joints move which point). The
math is compiled (:mod:`.armkernels`, numba), evaluated run by run: the terms' ``__call__``
and the compiled rollout (:mod:`.compiled`) run the same kernels.

:class:`ToolField` is the end-effector-only baseline: the dynamic potential field of Park
et al. (:mod:`.park`) on the tool point, mapped to the joints by ``J_p^+``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from dmpctl.core.coupling import kernel_arrays
from dmpctl.core.coupling.obstacles import Obstacles, as_obstacles, positive
from dmpctl.errors import UsageError

#: Damping of the end effector's least-squares inverse (lambda) and of a point's (mu, m/rad:
#: it bounds a point's joint acceleration by ``a / (2 mu)``).
DEFAULT_DAMPING = 0.02
DEFAULT_POINT_DAMPING = 0.1
#: Natural frequencies (rad/s) of the repulsion's spring (w) and of the primary servo (k).
DEFAULT_STIFFNESS = 10.0
DEFAULT_SERVO = 20.0
#: The critical distance, as a fraction of the margin, below which the tool gives way.
DEFAULT_CRITICAL = 0.25
#: The joint-limit band, as a fraction of each joint's range, and its spring (rad/s).
DEFAULT_LIMIT_BAND = 0.03
DEFAULT_LIMIT_STIFFNESS = 10.0
#: Indices of the parameter vector of an arm term (:mod:`.armkernels`).
_MARGIN, _STIFF, _SERVO, _DAMP, _PDAMP, _CRIT, _TAU, _REF_DT, _HAS_REF, _LIMIT_W = range(10)
_LAM, _BETA, _EPS, _KIND = 10, 11, 12, 13
LINKS, TOOL = 1.0, 2.0


@dataclass(frozen=True)
class ArmFrames:
    """The kinematics of R configurations (base frame).

    points (R, m, 3): control points; origins (R, n, 3) and axes (R, n, 3): each joint's
    origin and unit axis; ee_position (R, 3), ee_rotation (R, 3, 3): the end effector.
    """

    points: np.ndarray
    origins: np.ndarray
    axes: np.ndarray
    ee_position: np.ndarray
    ee_rotation: np.ndarray


@dataclass(frozen=True)
class ArmGeometry:
    """An arm's kinematic chain as arrays and the layout of its control points.

    chain : the tuple of :mod:`.armkernels` (parents, constants, prismatic, columns, rest,
    driven, point_joints, point_local, ee_joint, ee_local); point_radii (m,); point_links
    (m,) the index in ``link_names`` of each point's link; support (m, n) bool: joint k
    moves point i; ee_support (n,) bool: joint k moves the end effector; prismatic (n,)
    bool; lower, upper (n,): the joints' position limits (+-inf: none).
    """

    chain: tuple
    point_radii: np.ndarray
    point_links: np.ndarray
    link_names: tuple[str, ...]
    support: np.ndarray
    ee_support: np.ndarray
    prismatic: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @property
    def n_joints(self) -> int:
        return self.support.shape[1]

    @property
    def layout(self) -> tuple:
        return self.point_radii, self.support, self.ee_support, self.prismatic

    def frames(self, q: np.ndarray) -> ArmFrames:
        """The kinematics at configurations ``q (R, n)``."""
        from dmpctl.core.coupling.armkernels import frames_batch

        origins, axes, points, ee = frames_batch(self.chain, _rows(q))
        return ArmFrames(points, origins, axes, ee[:, :, 3], ee[:, :, :3])

    def ee_jacobian(self, q: np.ndarray) -> tuple[ArmFrames, np.ndarray]:
        """The kinematics and the end effector's Jacobians (R, 6, n) (linear and angular
        velocity, base-frame axes) at ``q (R, n)``."""
        from dmpctl.core.coupling.armkernels import ee_jacobians_batch

        q = _rows(q)
        origins, axes, points, ee, J = ee_jacobians_batch(
            self.chain, self.ee_support, self.prismatic, q
        )
        return ArmFrames(points, origins, axes, ee[:, :, 3], ee[:, :, :3]), J

    def ee_motion(self, q: np.ndarray, dq: np.ndarray) -> tuple:
        """The end effector's positions (R, 3), rotations (R, 3, 3), linear and angular
        velocities (R, 3) at configurations and joint velocities ``q, dq (R, n)``."""
        from dmpctl.core.coupling.armkernels import ee_motion_batch

        c = self.chain  # without the control points (the same types: no other compilation)
        tip = c[:6] + (c[6][:0], c[7][:0]) + c[8:]
        return ee_motion_batch(tip, self.ee_support, self.prismatic, _rows(q), _rows(dq))

    def clearances(self, q: np.ndarray, obstacles: Obstacles) -> np.ndarray:
        """(R, m, k) distance of every control point's sphere to every obstacle's surface."""
        from dmpctl.core.coupling.armkernels import point_distances_batch

        return point_distances_batch(
            self.chain, _rows(q), self.point_radii, obstacles.centers, obstacles.radii
        )

    def clearing_step(self, q, N, obstacles: Obstacles, margin: float, gain: float, mu: float):
        """:func:`dmpctl.core.coupling.armkernels.clearing_step` at ``q (n,)``: (n,)."""
        from dmpctl.core.coupling.armkernels import clearing_step

        c, r = obstacles.centers, obstacles.radii
        q = np.ascontiguousarray(q, dtype=float)
        N = np.ascontiguousarray(N, dtype=float)
        return clearing_step(self.chain, self.layout, c, r, q, N, margin, gain, mu)


def _rows(q) -> np.ndarray:
    q = np.ascontiguousarray(q, dtype=float)
    if q.ndim != 2:
        raise UsageError(f"joint configurations must have shape (n_runs, n_joints), got {q.shape}")
    return q


def damped_pinv(J: np.ndarray, damping: float) -> np.ndarray:
    """``J^T (J J^T + damping^2 I)^-1`` of Jacobians ``J (R, r, n)``: (R, n, r)."""
    from dmpctl.core.coupling.armkernels import damped_pinv_batch

    return damped_pinv_batch(np.ascontiguousarray(J, dtype=float), float(damping))


@dataclass(frozen=True)
class EEReference:
    """The unperturbed end-effector path on a uniform grid ``t (n_t,)`` from 0: positions
    (R, n_t, 3), rotations (R, n_t, 3, 3), linear and angular velocities (R, n_t, 3);
    read linearly between samples, held past the end."""

    t: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray

    @property
    def arrays(self) -> tuple:
        return self.position, self.rotation, self.velocity, self.omega


def _no_reference() -> tuple:
    return np.zeros((1, 2, 3)), np.zeros((1, 2, 3, 3)), np.zeros((1, 2, 3)), np.zeros((1, 2, 3))


@dataclass(frozen=True)
class LinkAvoidance:
    """The coupling term of the module docstring (parameters as named there).

    geometry : ArmGeometry; obstacles : Obstacles in 3-D (the robot's base frame);
    margin : m > 0, metres; stiffness : w; servo : k; damping : lambda; point_damping : mu;
    critical : d_c / m in [0, 1); limit_band : b as a fraction of each joint's range (0:
    no joint-limit term), limit_stiffness : w_l; tau : set by the stepper (:meth:`bind`);
    reference : the unperturbed path (:meth:`with_unperturbed`), None: no primary servo.
    """

    geometry: ArmGeometry
    obstacles: Obstacles
    margin: float
    stiffness: float = DEFAULT_STIFFNESS
    servo: float = DEFAULT_SERVO
    damping: float = DEFAULT_DAMPING
    point_damping: float = DEFAULT_POINT_DAMPING
    critical: float = DEFAULT_CRITICAL
    limit_band: float = DEFAULT_LIMIT_BAND
    limit_stiffness: float = DEFAULT_LIMIT_STIFFNESS
    tau: float | None = None
    reference: EEReference | None = None

    def __post_init__(self) -> None:
        obstacles = as_obstacles(self.obstacles)
        obstacles.check_dims(3)
        if obstacles.moving:
            raise UsageError("link avoidance takes static obstacles only")
        object.__setattr__(self, "obstacles", obstacles)
        positives = ("margin", "stiffness", "servo", "damping", "point_damping", "limit_stiffness")
        for name in positives:
            object.__setattr__(self, name, positive(getattr(self, name), name))
        if not 0.0 <= self.critical < 1.0:
            raise UsageError(f"critical must be in [0, 1), got {self.critical!r}")
        if not 0.0 <= self.limit_band < 0.5:
            raise UsageError(f"limit_band must be in [0, 0.5), got {self.limit_band!r}")

    def bind(self, tau: float) -> LinkAvoidance:
        return replace(self, tau=positive(tau, "tau"))

    def with_unperturbed(self, t: np.ndarray, q: np.ndarray, dq: np.ndarray) -> LinkAvoidance:
        """The term holding the tool on the path of joint rollouts ``q, dq (R, n_t, n)``
        (per second) sampled at ``t (n_t,)``."""
        R, n_t, n = q.shape
        p, rotation, velocity, omega = self.geometry.ee_motion(q.reshape(-1, n), dq.reshape(-1, n))
        ref = EEReference(
            np.asarray(t, dtype=float),
            p.reshape(R, n_t, 3),
            rotation.reshape(R, n_t, 3, 3),
            velocity.reshape(R, n_t, 3),
            omega.reshape(R, n_t, 3),
        )
        return replace(self, reference=ref)

    def compiled(self, n_dims: int | None = None) -> tuple:
        """The arm tuple of :mod:`.armkernels` (chain, layout, obstacles, parameters,
        reference, limits) for the compiled kernels."""
        if self.tau is None:
            raise UsageError("link avoidance needs tau: bind it to the rollout first")
        geo, ref = self.geometry, self.reference
        params = np.zeros(14)
        params[[_MARGIN, _STIFF, _SERVO, _DAMP, _PDAMP, _CRIT, _TAU, _LIMIT_W, _KIND]] = (
            self.margin, self.stiffness, self.servo, self.damping, self.point_damping,
            self.critical, self.tau, self.limit_stiffness, LINKS,
        )  # fmt: skip
        if ref is not None:
            params[_REF_DT], params[_HAS_REF] = ref.t[1] - ref.t[0], 1.0
        arrays = _no_reference() if ref is None else ref.arrays
        span = geo.upper - geo.lower
        band = np.where(np.isfinite(span), self.limit_band * span, 0.0)
        obstacles = (self.obstacles.centers, self.obstacles.radii)
        return (geo.chain, geo.layout, obstacles, params, arrays, (geo.lower, geo.upper, band))

    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """phi (R, n) at joint positions ``x`` and scaled velocities ``v`` (R, n): the
        compiled kernel :func:`dmpctl.core.coupling.armkernels.links_at`, run r with the
        reference's run r."""
        return _arm_call(self.compiled(), x, v, t)


def _arm_call(arm: tuple, x, v, t: float) -> np.ndarray:
    from dmpctl.core.coupling.armkernels import arm_field_batch

    x, v = _rows(x), _rows(v)
    return arm_field_batch(x, v, float(t), kernel_arrays(arm))


@dataclass(frozen=True)
class ToolField:
    """End-effector-only avoidance: ``phi = J_p^+ phi_park(p, tau dp/dt)``, the Park field
    (:class:`dmpctl.core.coupling.park.DynamicPotentialField` ``field``, in metres, static
    obstacles) on the tool point ``p`` mapped to the joints by the damped inverse of its
    positional Jacobian (:func:`dmpctl.core.coupling.armkernels.tool_at`)."""

    geometry: ArmGeometry
    field: object
    damping: float = DEFAULT_DAMPING
    tau: float | None = None

    def bind(self, tau: float) -> ToolField:
        return replace(self, field=self.field.bind(tau), tau=tau)

    def compiled(self, n_dims: int | None = None) -> tuple:
        """The arm tuple of :mod:`.armkernels` for :func:`.armkernels.tool_at`."""
        geo, point = self.geometry, self.field.compiled(3)
        if point.velocities.any():
            raise UsageError("the tool field takes static obstacles only")
        params = np.zeros(14)
        lam, beta, eps, tau = point.params
        params[[_DAMP, _TAU, _LAM, _BETA, _EPS, _KIND]] = (self.damping, tau, lam, beta, eps, TOOL)
        obstacles = (point.centers, point.radii)
        limits = (geo.lower, geo.upper, np.zeros_like(geo.lower))
        return (geo.chain, geo.layout, obstacles, params, _no_reference(), limits)

    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        return _arm_call(self.compiled(), x, v, t)


def prepare(terms: tuple, unperturbed) -> tuple:
    """``terms`` with the unperturbed rollout given to those that ask for it
    (``with_unperturbed(t, q, dq)``); ``unperturbed()`` computes it, once, if needed."""
    if not any(hasattr(term, "with_unperturbed") for term in terms):
        return terms
    t, q, dq = unperturbed()
    return tuple(
        term.with_unperturbed(t, q, dq) if hasattr(term, "with_unperturbed") else term
        for term in terms
    )
