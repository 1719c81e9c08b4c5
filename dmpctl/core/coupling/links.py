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

Only the kinematics is needed, as arrays: :class:`ArmGeometry` carries a vectorized
evaluator ``frames(q) -> ArmFrames`` built outside core (:mod:`dmpctl.robot.links`) and the
static layout (which joints move which point). Everything is batched over runs.

:class:`ToolField` is the end-effector-only baseline: the dynamic potential field of Park
et al. (:mod:`.park`) on the tool point, mapped to the joints by ``J_p^+``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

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
    """A vectorized kinematics evaluator and the layout of its control points.

    frames : ``q (R, n) -> ArmFrames``; point_radii (m,); point_links (m,) the index in
    ``link_names`` of each point's link; support (m, n) bool: joint k moves point i;
    ee_support (n,) bool: joint k moves the end effector; prismatic (n,) bool.
    """

    frames: Callable[[np.ndarray], ArmFrames]
    point_radii: np.ndarray
    point_links: np.ndarray
    link_names: tuple[str, ...]
    support: np.ndarray
    ee_support: np.ndarray
    prismatic: np.ndarray

    @property
    def n_joints(self) -> int:
        return self.support.shape[1]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis (3) of broadcastable arrays (numpy's cross is slower)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _motion(fr: ArmFrames, geo: ArmGeometry, p: np.ndarray, moved: np.ndarray) -> np.ndarray:
    """Positional Jacobians ``(..., n, 3)`` (one row per joint) of points ``p (R, ..., 3)``.

    ``moved (R or 1, ..., n)`` masks the joints that move each point.
    """
    extra = p.ndim - 2
    axes = fr.axes.reshape(fr.axes.shape[:1] + (1,) * extra + fr.axes.shape[1:])
    origins = fr.origins.reshape(axes.shape)
    rows = _cross(axes, p[..., None, :] - origins)
    if geo.prismatic.any():
        rows = np.where(geo.prismatic[:, None], axes, rows)
    return rows * moved[..., None]


def ee_jacobian(fr: ArmFrames, geo: ArmGeometry) -> np.ndarray:
    """(R, 6, n) Jacobian of the end effector's linear and angular velocity."""
    lin = _motion(fr, geo, fr.ee_position, geo.ee_support[None])
    ang = fr.axes * (geo.ee_support & ~geo.prismatic)[None, :, None]
    return np.concatenate([lin, ang], axis=2).transpose(0, 2, 1)


def damped_pinv(J: np.ndarray, damping: float) -> np.ndarray:
    """``J^T (J J^T + damping^2 I)^-1`` of Jacobians ``J (R, r, n)``: (R, n, r)."""
    JJ = J @ J.transpose(0, 2, 1)
    JJ += damping * damping * np.eye(J.shape[1])
    return np.linalg.solve(JJ, J).transpose(0, 2, 1)


def point_clearance(fr: ArmFrames, geo: ArmGeometry, obstacles: Obstacles) -> np.ndarray:
    """(R, m, k) distance of every control point's sphere to every obstacle's surface."""
    diff = fr.points[:, :, None, :] - obstacles.centers[None, None]
    dist = np.sqrt((diff * diff).sum(axis=-1))
    return dist - obstacles.radii - geo.point_radii[:, None]


def distance_jacobians(fr: ArmFrames, geo: ArmGeometry, obstacles: Obstacles, margin: float):
    """The runs with a control point within ``margin`` of an obstacle (indices, (r,)), and
    for them and every obstacle j the nearest point's distance ``d (r, k)`` and the rate of
    that distance ``J_n,j = n_j^T J_c (r, k, n)``."""
    d_all = point_clearance(fr, geo, obstacles)  # (R, m_points, k)
    nearest = d_all.argmin(axis=1)  # (R, k)
    d = np.take_along_axis(d_all, nearest[:, None], axis=1)[:, 0]
    near = np.flatnonzero((d < margin).any(axis=1))
    d, nearest = d[near], nearest[near]
    p = np.take_along_axis(fr.points[near], nearest[..., None], axis=1)  # (r, k, 3)
    normal = p - obstacles.centers[None]
    normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-12)
    sub = ArmFrames(p, fr.origins[near], fr.axes[near], fr.ee_position, fr.ee_rotation)
    rows = _motion(sub, geo, p, geo.support[nearest])  # (r, k, n, 3)
    return near, d, (rows * normal[:, :, None, :]).sum(axis=-1)


def null_space_push(Jn: np.ndarray, N: np.ndarray, a: np.ndarray, mu: float) -> np.ndarray:
    """``(J_n N)^+ a = N J_n^T a / (J_n N J_n^T + mu^2)`` per obstacle: (r, k, n) from
    ``J_n (r, k, n)``, ``N (r, n, n)`` and ``a (r, k)``."""
    r = Jn @ N  # N is symmetric
    return r * (a / ((r * r).sum(axis=-1) + mu * mu))[..., None]


@dataclass(frozen=True)
class EEReference:
    """The unperturbed end-effector path on a uniform grid ``t (n_t,)`` from 0: positions
    (R, n_t, 3), rotations (R, n_t, 3, 3), linear and angular velocities (R, n_t, 3)."""

    t: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray

    def at(self, t: float) -> tuple[np.ndarray, ...]:
        """The four at time ``t`` seconds (linear in t between samples, held past the end)."""
        dt = self.t[1] - self.t[0]
        s = min(max(t / dt, 0.0), self.t.shape[0] - 1.0)
        i = min(int(s), self.t.shape[0] - 2)
        w = s - i
        if w < 1e-9:
            return tuple(a[:, i] for a in self._arrays())
        return tuple((1.0 - w) * a[:, i] + w * a[:, i + 1] for a in self._arrays())

    def _arrays(self):
        return self.position, self.rotation, self.velocity, self.omega


@dataclass(frozen=True)
class LinkAvoidance:
    """The coupling term of the module docstring (parameters as named there).

    geometry : ArmGeometry; obstacles : Obstacles in 3-D (the robot's base frame);
    margin : m > 0, metres; stiffness : w; servo : k; damping : lambda; point_damping : mu;
    critical : d_c / m in [0, 1); tau : set by the stepper (:meth:`bind`);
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
    tau: float | None = None
    reference: EEReference | None = None

    def __post_init__(self) -> None:
        obstacles = as_obstacles(self.obstacles)
        obstacles.check_dims(3)
        if obstacles.moving:
            raise UsageError("link avoidance takes static obstacles only")
        object.__setattr__(self, "obstacles", obstacles)
        for name in ("margin", "stiffness", "servo", "damping", "point_damping"):
            object.__setattr__(self, name, positive(getattr(self, name), name))
        if not 0.0 <= self.critical < 1.0:
            raise UsageError(f"critical must be in [0, 1), got {self.critical!r}")

    def bind(self, tau: float) -> LinkAvoidance:
        return replace(self, tau=positive(tau, "tau"))

    def with_unperturbed(self, t: np.ndarray, q: np.ndarray, dq: np.ndarray) -> LinkAvoidance:
        """The term holding the tool on the path of joint rollouts ``q, dq (R, n_t, n)``
        (per second) sampled at ``t (n_t,)``."""
        R, n_t, n = q.shape
        fr = self.geometry.frames(q.reshape(-1, n))
        J = ee_jacobian(fr, self.geometry)
        twist = (J @ dq.reshape(-1, n, 1))[..., 0].reshape(R, n_t, 6)
        ref = EEReference(
            np.asarray(t, dtype=float),
            fr.ee_position.reshape(R, n_t, 3),
            fr.ee_rotation.reshape(R, n_t, 3, 3),
            twist[..., :3],
            twist[..., 3:],
        )
        return replace(self, reference=ref)

    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """phi (R, n) at joint positions ``x`` and scaled velocities ``v`` (R, n)."""
        if self.tau is None:
            raise UsageError("link avoidance needs tau: bind it to the rollout first")
        geo, tau = self.geometry, self.tau
        dq = v / tau
        fr = geo.frames(x)
        J = ee_jacobian(fr, geo)
        Jp = damped_pinv(J, self.damping)
        acc, handover = self._secondary(fr, J, Jp, dq)
        if self.reference is not None:
            acc += (1.0 - handover)[:, None] * (Jp @ self._servo(fr, J, dq, t)[..., None])[..., 0]
        return acc * (tau * tau)

    def _secondary(self, fr, J, Jp, dq) -> tuple[np.ndarray, np.ndarray]:
        """The obstacles' joint accelerations (R, n) and the hand-over h (R,); only the
        runs with a point within the margin are evaluated (the others get 0)."""
        m = self.margin
        R, n = dq.shape
        acc, handover = np.zeros((R, n)), np.zeros(R)
        near, d, Jn = distance_jacobians(fr, self.geometry, self.obstacles, m)
        if near.size == 0:
            return acc, handover
        dq, J, Jp = dq[near], J[near], Jp[near]
        speed = (Jn * dq[:, None]).sum(axis=-1)
        w = self.stiffness
        inside = np.maximum(m - d, 0.0)
        a = w * w * inside + 2.0 * w * np.maximum(-speed, 0.0) * np.minimum(1.0, 4.0 * inside / m)
        N = np.eye(n) - Jp @ J
        null = null_space_push(Jn, N, a, self.point_damping)
        full = Jn * (a / ((Jn * Jn).sum(axis=-1) + self.point_damping**2))[..., None]
        dc = self.critical * m
        h = np.clip((dc - d) / dc, 0.0, 1.0) if dc > 0 else np.zeros_like(d)
        acc[near] = ((1.0 - h)[..., None] * null + h[..., None] * full).sum(axis=1)
        handover[near] = h.max(axis=1)
        return acc, handover

    def _servo(self, fr: ArmFrames, J: np.ndarray, dq: np.ndarray, t: float) -> np.ndarray:
        """The primary task's end-effector acceleration a_e (R, 6)."""
        p_r, R_r, v_r, w_r = self.reference.at(t)
        Rm = fr.ee_rotation
        e_rot = 0.5 * _cross(Rm.transpose(0, 2, 1), R_r.transpose(0, 2, 1)).sum(axis=1)
        e = np.concatenate([p_r - fr.ee_position, e_rot], axis=1)
        de = np.concatenate([v_r, w_r], axis=1) - (J @ dq[..., None])[..., 0]
        k = self.servo
        return k * k * e + 2.0 * k * de


@dataclass(frozen=True)
class ToolField:
    """End-effector-only avoidance: ``phi = J_p^+ phi_park(p, tau dp/dt)``, the Park field
    (:class:`dmpctl.core.coupling.park.DynamicPotentialField` ``field``, in metres) on the
    tool point ``p`` mapped to the joints by the damped inverse of its positional Jacobian."""

    geometry: ArmGeometry
    field: object
    damping: float = DEFAULT_DAMPING
    tau: float | None = None

    def bind(self, tau: float) -> ToolField:
        return replace(self, field=self.field.bind(tau), tau=tau)

    def __call__(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        fr = self.geometry.frames(x)
        Jp = ee_jacobian(fr, self.geometry)[:, :3]
        phi = self.field(fr.ee_position, (Jp @ v[..., None])[..., 0], t)
        return (damped_pinv(Jp, self.damping) @ phi[..., None])[..., 0]


def prepare(terms: tuple, unperturbed: Callable[[], tuple]) -> tuple:
    """``terms`` with the unperturbed rollout given to those that ask for it
    (``with_unperturbed(t, q, dq)``); ``unperturbed()`` computes it, once, if needed."""
    if not any(hasattr(term, "with_unperturbed") for term in terms):
        return terms
    t, q, dq = unperturbed()
    return tuple(
        term.with_unperturbed(t, q, dq) if hasattr(term, "with_unperturbed") else term
        for term in terms
    )
