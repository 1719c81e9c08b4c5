"""Cartesian DMPs: a 3-D position DMP and a unit-quaternion orientation DMP in step.

Position (Ude et al. 2014, sec. II) is the discrete DMP of :mod:`dmpctl.core.discrete.fit`, three
transformation systems on the canonical system ``tau ds/dt = -alpha s``.

Orientation is a unit quaternion ``q`` (w, x, y, z, see :mod:`dmpctl.core.quaternion`)
driven to the goal orientation ``g`` through the logarithmic map. Ude et al. (2014, eq. 16)
attract ``q`` with ``K 2 log(g q*)`` and integrate ``tau dq/dt = 1/2 eta q``; here the same
attractor is written in the coordinates it is measured in, the rotation vector of ``q``
relative to the goal,

    e(t) = 2 log(q(t) g*)            so that       q(t) = exp(e(t) / 2) g,

and the transformation system acts on e (the formulation of Koutras & Doulgeri 2020, "A
correct formulation for the orientation dynamic movement primitives for robot control in
the Cartesian space"):

    pastor:    tau dv/dt = -K e - D v + K e0 s + K f(s),       tau de/dt = v
    ijspeert:  tau dv/dt = -K e - D v - e0 f(s)

that is, the discrete DMP with goal 0 and start ``e0 = 2 log(q0 g*)``, sharing the phase s,
the kernels and the time constant tau with the position. Consequences:

* the orientation system is linear, so it is integrated exactly (no step error) by the same
  machinery as the position (:func:`dmpctl.core.discrete.rollout.rollout`), vectorized in time, and a
  change of tau stretches position and orientation identically;
* ``q = exp(e / 2) g`` is unit-norm to rounding at every sample, and continuous in time, so it
  never flips sign; e -> 0 as s -> 0 from any start, so q reaches g;
* the world-frame angular velocity is ``omega = J_l(e) de/dt`` (left Jacobian of SO(3),
  :func:`dmpctl.core.quaternion.angular_velocity`); close to the goal ``omega ~ de/dt``, so
  near the goal this is Ude's system.

The winding (which way round a rotation goes) is taken from the continuous-sign
demonstration: a turn of 200 degrees is learned as 200 degrees, not -160. For a new goal the
sign of ``g`` is chosen so that the start-to-goal rotation ``g q0*`` lies in the hemisphere
of the learned one (``winding="learned"``) or is the shortest rotation (``"shortest"``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from dmpctl.core import quaternion as Q
from dmpctl.core.basis import DEFAULT_OVERLAP, Kernels
from dmpctl.core.canonical import DEFAULT_ALPHA
from dmpctl.core.demo import Demo
from dmpctl.core.discrete.fit import DEFAULT_RIDGE, learn
from dmpctl.core.discrete.rollout import rollout, rollout_batch
from dmpctl.core.discrete.model import DMP
from dmpctl.core.trajectory import Trajectory
from dmpctl.core.validation import check_batch, check_positive, check_vector
from dmpctl.errors import DataError, UsageError

MAPPING_VERSION = 1
#: Pose dimension names, in the order of CSV columns and of :meth:`PoseTrajectory.to_trajectory`.
POSE_NAMES = ("x", "y", "z", "qw", "qx", "qy", "qz")
#: Names of the internal 6-D DMP: position and the rotation vector relative to the goal.
INTERNAL_NAMES = ("x", "y", "z", "rx", "ry", "rz")
WINDINGS = ("learned", "shortest")
#: A demonstration may turn by at most this angle (rad) away from its goal orientation: the
#: rotation vector is singular at a full turn (2 pi).
MAX_TURN = 2.0 * np.pi - 0.1
#: Default stiffness (D = 2 sqrt(K) = 40), stiffer than the discrete default 156.25. It does
#: not change reproduction (the forcing term compensates), but the transformation system
#: settles e^-20 instead of e^-12.5 by the end of the movement, so after a new goal the
#: remaining error at t = tau is ~6e-6 instead of ~2e-4 per radian of goal change: a goal
#: orientation 180 degrees from the learned one is reached within 4e-5 rad, not 1.3e-3.
DEFAULT_CARTESIAN_K = 400.0


@dataclass(frozen=True)
class PoseTrajectory:
    """One Cartesian rollout.

    Parameters
    ----------
    t : array, shape (n_steps,)
        Seconds from the start.
    position, velocity, acceleration : array, shape (n_steps, 3)
        Position (m), velocity (per s), acceleration (per s^2).
    orientation : array, shape (n_steps, 4)
        Unit quaternions w, x, y, z, continuous in sign.
    angular_velocity, angular_acceleration : array, shape (n_steps, 3)
        World frame, rad/s and rad/s^2 (``dq/dt = 1/2 omega q``).
    """

    t: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    acceleration: np.ndarray
    angular_acceleration: np.ndarray

    @property
    def n_steps(self) -> int:
        return self.t.shape[0]

    def to_trajectory(self) -> Trajectory:
        """As a :class:`Trajectory` with dims x, y, z, qw, qx, qy, qz (CSV output).

        The quaternion columns' velocities and accelerations are ``dq/dt = 1/2 omega q`` and
        ``d2q/dt2 = 1/2 (alpha q + omega dq/dt)``.
        """
        dq, ddq = Q.quaternion_derivatives(
            self.orientation, self.angular_velocity, self.angular_acceleration
        )
        return Trajectory(
            self.t,
            np.concatenate([self.position, self.orientation], axis=-1),
            np.concatenate([self.velocity, dq], axis=-1),
            np.concatenate([self.acceleration, ddq], axis=-1),
            POSE_NAMES,
        )


@dataclass(frozen=True)
class PoseBatchTrajectory:
    """Many Cartesian rollouts on one time grid: the fields of :class:`PoseTrajectory` with a
    leading run axis, e.g. ``position (n_runs, n_steps, 3)``, ``orientation (n_runs, n_steps,
    4)``; ``t (n_steps,)``."""

    t: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    acceleration: np.ndarray
    angular_acceleration: np.ndarray

    @property
    def n_runs(self) -> int:
        return self.position.shape[0]

    def run(self, i: int) -> PoseTrajectory:
        """Run ``i`` as a :class:`PoseTrajectory`."""
        return PoseTrajectory(
            self.t,
            self.position[i],
            self.orientation[i],
            self.velocity[i],
            self.angular_velocity[i],
            self.acceleration[i],
            self.angular_acceleration[i],
        )


@dataclass(frozen=True)
class CartesianDMP:
    """A Cartesian DMP: position and orientation on one canonical system.

    Parameters
    ----------
    dmp : DMP
        The internal 6-D discrete DMP over ``x, y, z`` and the rotation vector
        ``e = 2 log(q g*)`` (``rx, ry, rz``, rad). Its start and goal for e are
        ``2 log(q0 q_goal*)`` and 0, and its v0 for e is ``J_l(e0)^-1 omega0``.
    q0, q_goal : array, shape (4,)
        Start and goal orientation of the demonstration (w, x, y, z), with the signs of the
        continuous demonstration: ``q_goal q0*`` carries the learned winding.
    omega0 : array, shape (3,)
        Initial angular velocity of the demonstration, world frame, rad/s.
    units : tuple of str, length 7
        Units of ``x y z qw qx qy qz``.
    """

    dmp: DMP
    q0: np.ndarray
    q_goal: np.ndarray
    omega0: np.ndarray
    units: tuple[str, ...] = ("m", "m", "m", "", "", "", "")

    @property
    def kind(self) -> str:
        return "cartesian"

    @property
    def names(self) -> tuple[str, ...]:
        """``x y z qw qx qy qz``: the pose coordinates (7, for 6 degrees of freedom)."""
        return POSE_NAMES

    @property
    def n_dims(self) -> int:
        """7: the pose coordinates x, y, z, qw, qx, qy, qz."""
        return len(POSE_NAMES)

    @property
    def n_kernels(self) -> int:
        return self.dmp.n_kernels

    @property
    def tau(self) -> float:
        """Duration of the demonstration, seconds (the time constant)."""
        return self.dmp.tau

    @property
    def dt(self) -> float:
        return self.dmp.dt

    @property
    def x0(self) -> np.ndarray:
        """Start position (3,)."""
        return self.dmp.x0[:3]

    @property
    def goal(self) -> np.ndarray:
        """Goal position (3,)."""
        return self.dmp.goal[:3]

    @property
    def v0(self) -> np.ndarray:
        """Initial linear velocity (3,), per second."""
        return self.dmp.v0[:3]

    @property
    def position(self) -> DMP:
        """The position part as a 3-D :class:`DMP` (same kernels, phase and tau)."""
        d = self.dmp
        return replace(
            d,
            weights=d.weights[:, :3],
            x0=d.x0[:3],
            goal=d.goal[:3],
            v0=d.v0[:3],
            names=POSE_NAMES[:3],
            units=self.units[:3],
        )

    def to_mapping(self) -> dict:
        """Plain arrays, numbers and strings: what the HDF5 library stores.

        ``weights`` is (n_kernels, 6): columns x, y, z, rx, ry, rz (position and rotation
        vector relative to the goal). ``x0, goal, v0`` are the position's (3,);
        ``q0, q_goal`` (4,) and ``omega0`` (3,) the orientation's.
        """
        d = self.dmp
        return {
            "version": MAPPING_VERSION,
            "formulation": d.formulation,
            "weights": np.array(d.weights, dtype=float),
            "centers": np.array(d.kernels.centers, dtype=float),
            "widths": np.array(d.kernels.widths, dtype=float),
            "placement": d.kernels.placement,
            "K": float(d.K),
            "D": float(d.D),
            "alpha": float(d.alpha),
            "x0": np.array(d.x0[:3], dtype=float),
            "goal": np.array(d.goal[:3], dtype=float),
            "v0": np.array(d.v0[:3], dtype=float),
            "q0": np.array(self.q0, dtype=float),
            "q_goal": np.array(self.q_goal, dtype=float),
            "omega0": np.array(self.omega0, dtype=float),
            "tau": float(d.tau),
            "dt": float(d.dt),
            "names": POSE_NAMES,
            "units": tuple(self.units),
            "regression": d.regression,
        }

    @classmethod
    def from_mapping(cls, m, where: str = "") -> CartesianDMP:
        """Rebuild from :meth:`to_mapping`'s output; DataError names what is wrong."""
        pre = f"{where}: " if where else ""
        required = (
            "formulation weights centers widths K D alpha x0 goal v0 q0 q_goal omega0 tau dt "
            "names units"
        ).split()
        missing = [k for k in required if k not in m]
        if missing:
            raise DataError(f"{pre}cartesian primitive is missing {', '.join(missing)}")
        version = m.get("version", MAPPING_VERSION)
        if version != MAPPING_VERSION:
            raise DataError(f"{pre}unsupported cartesian primitive version {version!r}")
        w = np.asarray(m["weights"], dtype=float)
        if w.ndim != 2 or w.shape[1] != 6:
            raise DataError(f"{pre}weights must have shape (n_kernels, 6), got {w.shape}")
        n_k = w.shape[0]
        arrays = {}
        for key, shape in (
            ("centers", (n_k,)),
            ("widths", (n_k,)),
            ("x0", (3,)),
            ("goal", (3,)),
            ("v0", (3,)),
            ("q0", (4,)),
            ("q_goal", (4,)),
            ("omega0", (3,)),
        ):
            a = np.asarray(m[key], dtype=float)
            if a.shape != shape:
                raise DataError(f"{pre}{key} must have shape {shape}, got {a.shape}")
            if not np.isfinite(a).all():
                raise DataError(f"{pre}{key} contains NaN or inf")
            arrays[key] = a
        if not np.isfinite(w).all():
            raise DataError(f"{pre}weights contains NaN or inf")
        for key in ("q0", "q_goal"):
            if abs(np.linalg.norm(arrays[key]) - 1.0) > 1e-6:
                raise DataError(f"{pre}{key} must be a unit quaternion")
        names = tuple(str(x) for x in m["names"])
        if names != POSE_NAMES:
            raise DataError(f"{pre}names must be {' '.join(POSE_NAMES)}, got {' '.join(names)}")
        units = tuple(str(x) for x in m["units"])
        if len(units) != 7:
            raise DataError(f"{pre}units must have 7 entries, got {len(units)}")
        try:
            scalars = {k: float(m[k]) for k in ("K", "D", "alpha", "tau", "dt")}
        except (TypeError, ValueError):
            raise DataError(f"{pre}K, D, alpha, tau and dt must be numbers") from None
        for k, v in scalars.items():
            if not np.isfinite(v) or v <= 0:
                raise DataError(f"{pre}{k} must be positive and finite, got {v!r}")
        formulation = str(m["formulation"])
        try:
            dmp = _internal_dmp(
                weights=w,
                kernels=Kernels(arrays["centers"], arrays["widths"], str(m.get("placement", ""))),
                formulation=formulation,
                x0=arrays["x0"],
                goal=arrays["goal"],
                v0=arrays["v0"],
                q0=arrays["q0"],
                q_goal=arrays["q_goal"],
                omega0=arrays["omega0"],
                units=units,
                regression=str(m.get("regression", "ridge")),
                **scalars,
            )
        except UsageError as e:
            raise DataError(f"{pre}{e}") from None
        return cls(dmp, arrays["q0"], arrays["q_goal"], arrays["omega0"], units)


def _internal_dmp(
    *,
    weights: np.ndarray,
    kernels: Kernels,
    formulation: str,
    x0: np.ndarray,
    goal: np.ndarray,
    v0: np.ndarray,
    q0: np.ndarray,
    q_goal: np.ndarray,
    omega0: np.ndarray,
    units: tuple[str, ...],
    regression: str,
    K: float,
    D: float,
    alpha: float,
    tau: float,
    dt: float,
) -> DMP:
    """The 6-D DMP with e0 and its rate derived from q0, q_goal and omega0.

    ``x0, goal, v0`` (3,) are the position's; the rotation-vector start is
    ``e0 = 2 log(q0 q_goal*)`` (3,), its goal 0 and its initial rate ``J_l(e0)^-1 omega0``.
    """
    from dmpctl.core.formulation import formulation as get_formulation

    get_formulation(formulation, K)  # UsageError for an unknown name
    e0 = Q.to_rotation_vector(Q.qmul(q0, Q.qconj(q_goal)))
    de0 = Q.rotation_vector_rate(e0, omega0)
    return DMP(
        weights=weights,
        kernels=kernels,
        formulation=formulation,
        K=K,
        D=D,
        alpha=alpha,
        x0=np.concatenate([x0, e0]),
        goal=np.concatenate([goal, np.zeros(3)]),
        v0=np.concatenate([v0, de0]),
        tau=tau,
        dt=dt,
        names=INTERNAL_NAMES,
        units=tuple(units[:3]) + ("rad",) * 3,
        regression=regression,
    )


# -- learning ---------------------------------------------------------------------------------


def pose_columns(demo: Demo) -> list[int]:
    """Indices of ``x y z qw qx qy qz`` in ``demo.names``; DataError if any is missing."""
    missing = [n for n in POSE_NAMES if n not in demo.names]
    if missing:
        where = f"{demo.source}: " if demo.source else ""
        raise DataError(
            f"{where}a Cartesian demonstration needs the dimensions {' '.join(POSE_NAMES)} "
            f"(missing {' '.join(missing)}; got {' '.join(demo.names)})"
        )
    return [demo.names.index(n) for n in POSE_NAMES]


@dataclass(frozen=True)
class _PoseDemo:
    t: np.ndarray
    position: np.ndarray  # (n, 3)
    q: np.ndarray  # (n, 4), unit, continuous sign
    source: str
    units: tuple[str, ...]


def _pose_demo(demo: Demo, reference: np.ndarray | None) -> _PoseDemo:
    idx = pose_columns(demo)
    y = demo.y[:, idx]
    q = Q.qnormalize(y[:, 3:], "orientation", demo.source)
    q = Q.make_continuous(q, reference)
    units = tuple(demo.units[i] for i in idx)
    return _PoseDemo(demo.t, y[:, :3], q, demo.source, units)


def _rotation_demo(p: _PoseDemo) -> tuple[Demo, np.ndarray]:
    """The 6-D demo (position, e = 2 log(q g*)) and its initial angular velocity (3,)."""
    g = p.q[-1]
    e = Q.to_rotation_vector(Q.qmul(p.q, Q.qconj(g)))
    turn = np.sqrt((e * e).sum(axis=1))
    if turn.max() > MAX_TURN:
        k = int(np.argmax(turn))
        where = f"{p.source}: " if p.source else ""
        raise DataError(
            f"{where}the orientation turns {np.degrees(turn[k]):.1f} degrees away from the goal "
            f"orientation (sample {k}); at most {np.degrees(MAX_TURN):.0f} degrees are supported"
        )
    t = p.t - p.t[0]
    de0 = np.gradient(e, t, axis=0, edge_order=2)[0]
    omega0 = Q.angular_velocity(e[0], de0)
    units = p.units[:3] + ("rad",) * 3
    demo = Demo(p.t, np.hstack([p.position, e]), INTERNAL_NAMES, units, source=p.source)
    return demo, omega0


def _mean_quaternion(qs: np.ndarray) -> np.ndarray:
    """Normalized sum of quaternions (n, 4) whose signs agree: a mean for nearby ones."""
    return Q.qnormalize(qs.sum(axis=0))


def learn_cartesian(
    demos: Demo | Sequence[Demo],
    n_kernels: int = 50,
    *,
    formulation: str = "pastor",
    placement: str = "time",
    regression: str = "ridge",
    K: float = DEFAULT_CARTESIAN_K,
    D: float | None = None,
    alpha: float = DEFAULT_ALPHA,
    overlap: float = DEFAULT_OVERLAP,
    ridge: float = DEFAULT_RIDGE,
) -> CartesianDMP:
    """Learn a Cartesian DMP from pose demonstrations.

    Each demonstration's quaternions are normalized and made continuous in sign (the first
    demo's first quaternion keeps its sign; later demos start in its hemisphere), the goal
    is its last orientation ``g``, and ``e(t) = 2 log(q(t) g*)`` is learned together with the
    position as one 6-D discrete DMP (:func:`dmpctl.core.discrete.fit.learn`: shared kernels, phase
    and duration; see the module docstring for the equations).

    Parameters
    ----------
    demos : Demo or sequence of Demo
        Each with the dimensions ``x y z qw qx qy qz`` (any order; as read by
        :func:`dmpctl.io.read_demos` from CSV or from PoseStamped / PoseInFrame MCAP topics).
    n_kernels : int
        Kernels per dimension (shared by position and orientation).
    formulation, placement, regression, D, alpha, overlap, ridge
        As in :func:`dmpctl.core.discrete.fit.learn`.
    K : float
        Stiffness, default :data:`DEFAULT_CARTESIAN_K` (400; see there why not 156.25).

    Returns
    -------
    CartesianDMP
        Start/goal position and orientation, and initial velocities, are the demos' means.
    """
    demos = [demos] if isinstance(demos, Demo) else list(demos)
    if not demos:
        raise UsageError("no demonstrations to learn from")
    poses: list[_PoseDemo] = []
    for d in demos:
        poses.append(_pose_demo(d, poses[0].q[0] if poses else None))
    rot = [_rotation_demo(p) for p in poses]
    dmp6 = learn(
        [r[0] for r in rot],
        n_kernels,
        formulation=formulation,
        placement=placement,
        regression=regression,
        K=K,
        D=D,
        alpha=alpha,
        overlap=overlap,
        ridge=ridge,
    )
    q0 = _mean_quaternion(np.array([p.q[0] for p in poses]))
    # Goals in the hemisphere of the first demo's goal, so their winding is averaged.
    goals = np.array([p.q[-1] for p in poses])
    goals *= np.where(goals @ goals[0] < 0, -1.0, 1.0)[:, None]
    q_goal = _mean_quaternion(goals)
    omega0 = np.mean([r[1] for r in rot], axis=0)
    units = poses[0].units[:3] + ("",) * 4
    dmp = _internal_dmp(
        weights=dmp6.weights,
        kernels=dmp6.kernels,
        formulation=dmp6.formulation,
        x0=dmp6.x0[:3],
        goal=dmp6.goal[:3],
        v0=dmp6.v0[:3],
        q0=q0,
        q_goal=q_goal,
        omega0=omega0,
        units=units,
        regression=dmp6.regression,
        K=dmp6.K,
        D=dmp6.D,
        alpha=dmp6.alpha,
        tau=dmp6.tau,
        dt=dmp6.dt,
    )
    return CartesianDMP(dmp, q0, q_goal, omega0, units)


# -- rollout ----------------------------------------------------------------------------------


def _check_quaternions(q, what: str) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[1] != 4:
        raise UsageError(f"{what} must have shape (4,) or (n_runs, 4) (w, x, y, z), got {q.shape}")
    try:
        return Q.qnormalize(q, what)
    except DataError as e:
        raise UsageError(str(e)) from None


def orient_goal(dmp: CartesianDMP, q0: np.ndarray, q_goal: np.ndarray, winding: str) -> np.ndarray:
    """The sign of each goal ``q_goal (R, 4)`` to use from starts ``q0 (R, 4)``.

    The start-to-goal rotation ``p = q_goal q0*`` can be taken the short way (at most 180
    degrees) or the long way round (the other sign of p, 360 degrees minus that, about the
    opposite axis).

    * ``"shortest"``: always the short way.
    * ``"learned"`` (default): the long way only when it is within 90 degrees of the
      learned start-to-goal rotation (quaternion dot product >= cos 45 degrees) and turns by
      at most :data:`MAX_TURN`; otherwise the short way. A demonstrated turn of 200 degrees
      thus generalizes to a goal 10 degrees further as a turn of 210 degrees, not -150, while
      a goal at the start stays where it is (not a full turn).
    """
    if winding not in WINDINGS:
        raise UsageError(f"unknown winding {winding!r} (known: {', '.join(WINDINGS)})")
    p = Q.qmul(q_goal, Q.qconj(q0))
    sign = np.where(p[:, 0] < 0, -1.0, 1.0)  # makes p the short way (w >= 0)
    if winding == "learned":
        long_way = -sign[:, None] * p
        ref = Q.qmul(dmp.q_goal, Q.qconj(dmp.q0))
        turn = 2.0 * np.arctan2(np.linalg.norm(long_way[:, 1:], axis=1), long_way[:, 0])
        use_long = (long_way @ ref >= np.cos(np.pi / 4)) & (turn <= MAX_TURN)
        sign = np.where(use_long, -sign, sign)
    return sign[:, None] * q_goal


def _pose_states(e: np.ndarray, de: np.ndarray, dde: np.ndarray, g: np.ndarray):
    """Orientation, angular velocity and acceleration from rotation-vector states.

    ``q = exp(e / 2) g`` and ``omega, alpha`` of
    :func:`dmpctl.core.quaternion.angular_velocity_acceleration`, fused for speed: one
    cos and one sin of the half angle give both the exponential and the Jacobian
    coefficients (``a = (1 - cos t) / t^2 = 2 (sin(t/2) / t)^2`` has no cancellation; b and
    the derivatives use their series below 1e-2 rad).

    Parameters
    ----------
    e, de, dde : array, shape (..., 3)
        Rotation vectors relative to the goal and their first and second time derivatives.
    g : array, shape (4,) or broadcastable to (..., 4)
        Goal orientations.

    Returns
    -------
    q : array, shape (..., 4)
    omega, alpha : arrays, shape (..., 3)
    """

    def comp(v):
        c = v.T.copy() if v.ndim == 2 else np.ascontiguousarray(np.moveaxis(v, -1, 0))
        return c[0], c[1], c[2]

    e0, e1, e2 = comp(e)
    d0, d1, d2 = comp(de)
    f0, f1, f2 = comp(dde)
    t2 = e0 * e0 + e1 * e1 + e2 * e2
    theta = np.sqrt(t2)
    half = 0.5 * theta
    ch, sh = np.cos(half), np.sin(half)
    small = theta < 1e-2
    any_small = bool(small.any())
    ts = np.where(small, 1.0, theta) if any_small else theta
    so = sh / ts  # sin(theta / 2) / theta
    sin_t = 2.0 * sh * ch
    a = 2.0 * so * so
    b = (ts - sin_t) / (ts * ts * ts)
    a1 = (sin_t / ts - 2.0 * a) / (ts * ts)
    b1 = (a - 3.0 * b) / (ts * ts)
    if any_small:
        z2 = t2[small]
        z4 = z2 * z2
        so[small] = 0.5 - z2 / 48 + z4 / 3840
        a[small] = 0.5 - z2 / 24 + z4 / 720
        b[small] = 1 / 6 - z2 / 120 + z4 / 5040
        a1[small] = -1 / 12 + z2 / 180 - z4 / 6720
        b1[small] = -1 / 60 + z2 / 1260 - z4 / 60480
    # q = p g with p = exp(e / 2) = (ch, so e)
    px, py, pz = so * e0, so * e1, so * e2
    g = np.asarray(g, dtype=float)
    gw, gx, gy, gz = (g[..., i] for i in range(4))
    shape = theta.shape
    q = np.empty(shape + (4,))
    q[..., 0] = ch * gw - px * gx - py * gy - pz * gz
    q[..., 1] = ch * gx + px * gw + py * gz - pz * gy
    q[..., 2] = ch * gy - px * gz + py * gw + pz * gx
    q[..., 3] = ch * gz + px * gy - py * gx + pz * gw
    # omega = de + a (e x de) + b (e x (e x de))
    c0, c1, c2 = e1 * d2 - e2 * d1, e2 * d0 - e0 * d2, e0 * d1 - e1 * d0
    k0, k1, k2 = e1 * c2 - e2 * c1, e2 * c0 - e0 * c2, e0 * c1 - e1 * c0
    omega = np.empty(shape + (3,))
    omega[..., 0] = d0 + a * c0 + b * k0
    omega[..., 1] = d1 + a * c1 + b * k1
    omega[..., 2] = d2 + a * c2 + b * k2
    # alpha = dde + a' c + a (e x dde) + b' k + b (de x c + e x (e x dde))
    edot = e0 * d0 + e1 * d1 + e2 * d2
    da, db = a1 * edot, b1 * edot
    m0, m1, m2 = e1 * f2 - e2 * f1, e2 * f0 - e0 * f2, e0 * f1 - e1 * f0
    n0 = d1 * c2 - d2 * c1 + e1 * m2 - e2 * m1
    n1 = d2 * c0 - d0 * c2 + e2 * m0 - e0 * m2
    n2 = d0 * c1 - d1 * c0 + e0 * m1 - e1 * m0
    alpha = np.empty(shape + (3,))
    alpha[..., 0] = f0 + da * c0 + a * m0 + db * k0 + b * n0
    alpha[..., 1] = f1 + da * c1 + a * m1 + db * k1 + b * n1
    alpha[..., 2] = f2 + da * c2 + a * m2 + db * k2 + b * n2
    return q, omega, alpha


def rollout_cartesian(
    dmp: CartesianDMP,
    *,
    x0=None,
    goal=None,
    q0=None,
    q_goal=None,
    duration: float | None = None,
    dt: float | None = None,
    v0=None,
    omega0=None,
    t_end: float | None = None,
    winding: str = "learned",
) -> PoseTrajectory:
    """Roll out a Cartesian DMP exactly, to a new goal pose if given.

    Parameters
    ----------
    dmp : CartesianDMP
    x0, goal : array, shape (3,), optional
        Start and goal position; default the learned ones.
    q0, q_goal : array, shape (4,), optional
        Start and goal orientation (w, x, y, z; normalized here; the goal's sign is chosen
        by ``winding``); default the learned ones.
    duration : float, optional
        The time constant tau, seconds (default: the demonstration's duration). Position and
        orientation are stretched together.
    dt : float, optional
        Output step, seconds (default: the demonstration's; adjusted to land on the duration).
    v0, omega0 : array, shape (3,), optional
        Initial linear and angular (world frame) velocity per second; default the learned
        ones scaled by learned duration / duration.
    t_end : float, optional
        Roll out until this time (default: the duration).
    winding : {"learned", "shortest"}
        How a new goal orientation is reached (see :func:`orient_goal`).

    Returns
    -------
    PoseTrajectory
        ``q(t) = exp(e(t) / 2) g`` with e from the 6-D exact rollout: unit-norm to rounding,
        continuous in sign, at the goal orientation when the phase has decayed.
    """
    d = dmp.dmp
    x0 = d.x0[:3] if x0 is None else check_vector(x0, 3, "start")
    goal = d.goal[:3] if goal is None else check_vector(goal, 3, "goal")
    duration = d.tau if duration is None else check_positive(duration, "duration")
    scale = d.tau / duration
    v0 = d.v0[:3] * scale if v0 is None else check_vector(v0, 3, "v0")
    if q0 is None and q_goal is None and omega0 is None:
        e0, de0, g = d.x0[3:], d.v0[3:] * scale, dmp.q_goal
    else:
        qs = dmp.q0[None] if q0 is None else _check_quaternions(q0, "start orientation")
        qg = dmp.q_goal[None] if q_goal is None else _check_quaternions(q_goal, "goal orientation")
        if qs.shape[0] != 1 or qg.shape[0] != 1:
            raise UsageError("rollout_cartesian takes one start and one goal orientation")
        g = orient_goal(dmp, qs, qg, winding)[0]
        w0 = dmp.omega0 * scale if omega0 is None else check_vector(omega0, 3, "omega0")
        e0 = Q.to_rotation_vector(Q.qmul(qs[0], Q.qconj(g)))
        de0 = Q.rotation_vector_rate(e0, w0)
    tr = rollout(
        d,
        x0=np.concatenate([x0, e0]),
        goal=np.concatenate([goal, np.zeros(3)]),
        duration=duration,
        dt=dt,
        v0=np.concatenate([v0, de0]),
        t_end=t_end,
    )
    q, omega, alpha = _pose_states(tr.x[:, 3:], tr.v[:, 3:], tr.a[:, 3:], g)
    return PoseTrajectory(tr.t, tr.x[:, :3], q, tr.v[:, :3], omega, tr.a[:, :3], alpha)


def rollout_cartesian_batch(
    dmp: CartesianDMP,
    *,
    x0=None,
    goals=None,
    q0=None,
    q_goals=None,
    duration: float | None = None,
    dt: float | None = None,
    v0=None,
    omega0=None,
    t_end: float | None = None,
    winding: str = "learned",
) -> PoseBatchTrajectory:
    """Many Cartesian rollouts at one duration, vectorized (see :func:`rollout_cartesian`).

    Parameters
    ----------
    x0, goals, v0, omega0 : array, shape (n_runs, 3) or (3,), optional
        Per-run start and goal positions and initial velocities; a (3,) vector is shared.
    q0, q_goals : array, shape (n_runs, 4) or (4,), optional
        Per-run start and goal orientations (w, x, y, z).
    duration, dt, t_end, winding
        As in :func:`rollout_cartesian`.

    Returns
    -------
    PoseBatchTrajectory
    """
    d = dmp.dmp
    duration = d.tau if duration is None else check_positive(duration, "duration")
    scale = d.tau / duration
    x0 = d.x0[None, :3] if x0 is None else check_batch(x0, 3, "starts")
    goals = d.goal[None, :3] if goals is None else check_batch(goals, 3, "goals")
    v0 = (d.v0[:3] * scale)[None] if v0 is None else check_batch(v0, 3, "v0")
    w0 = (dmp.omega0 * scale)[None] if omega0 is None else check_batch(omega0, 3, "omega0")
    qs = dmp.q0[None] if q0 is None else _check_quaternions(q0, "start orientations")
    qg = dmp.q_goal[None] if q_goals is None else _check_quaternions(q_goals, "goal orientations")
    arrays = (x0, goals, v0, w0, qs, qg)
    runs = {a.shape[0] for a in arrays if a.shape[0] != 1}
    if len(runs) > 1:
        raise UsageError(
            "starts, goals, orientations and velocities have different numbers of runs: "
            + ", ".join(str(a.shape[0]) for a in arrays)
        )
    R = runs.pop() if runs else 1
    x0, goals, v0, w0, qs, qg = (np.broadcast_to(a, (R, a.shape[1])) for a in arrays)
    g = orient_goal(dmp, qs, qg, winding)
    e0 = Q.to_rotation_vector(Q.qmul(qs, Q.qconj(g)))
    de0 = Q.rotation_vector_rate(e0, w0)
    tr = rollout_batch(
        d,
        x0=np.concatenate([x0, e0], axis=1),
        goals=np.concatenate([goals, np.zeros_like(goals)], axis=1),
        duration=duration,
        dt=dt,
        v0=np.concatenate([v0, de0], axis=1),
        t_end=t_end,
    )
    q, omega, alpha = _pose_states(tr.x[..., 3:], tr.v[..., 3:], tr.a[..., 3:], g[:, None, :])
    return PoseBatchTrajectory(tr.t, tr.x[..., :3], q, tr.v[..., :3], omega, tr.a[..., :3], alpha)


# -- quality ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class CartesianFitQuality:
    """Errors of the rollout at a demo's own start, goal, duration and grid.

    Position errors in the demo's position unit (Euclidean distance per sample), angle
    errors in radians (:func:`dmpctl.core.quaternion.qdist`). ``rmse``, ``max_error`` and
    ``final_error`` are the position ones, so the record has the keys of
    :class:`dmpctl.core.quality.FitQuality`.
    """

    position_rmse: float
    position_max_error: float
    position_final_error: float
    angle_rmse: float
    angle_max_error: float
    angle_final_error: float

    @property
    def rmse(self) -> float:
        return self.position_rmse

    @property
    def max_error(self) -> float:
        return self.position_max_error

    @property
    def final_error(self) -> float:
        return self.position_final_error

    def to_dict(self) -> dict:
        return {
            "rmse": self.position_rmse,
            "max_error": self.position_max_error,
            "final_error": self.position_final_error,
            "angle_rmse": self.angle_rmse,
            "angle_max_error": self.angle_max_error,
            "angle_final_error": self.angle_final_error,
        }


def cartesian_reproduction_error(dmp: CartesianDMP, demo: Demo) -> CartesianFitQuality:
    """Roll ``dmp`` out from the demo's start pose to its goal pose over its duration.

    Uses the demo's initial velocities and as many uniform steps as it has samples; a
    non-uniformly sampled demo is compared at its own times (linear interpolation of the
    position, normalized linear interpolation of the quaternions).
    """
    p = _pose_demo(demo, None)
    t = p.t - p.t[0]
    T = float(t[-1])
    v0 = np.gradient(p.position, t, axis=0, edge_order=2)[0]
    _, omega0 = _rotation_demo(p)
    traj = rollout_cartesian(
        dmp,
        x0=p.position[0],
        goal=p.position[-1],
        q0=p.q[0],
        q_goal=p.q[-1],
        duration=T,
        dt=T / (len(t) - 1),
        v0=v0,
        omega0=omega0,
    )
    pos, q = traj.position, traj.orientation
    if traj.n_steps != len(t) or not np.allclose(traj.t, t, rtol=0, atol=1e-9 * T):
        pos = np.stack([np.interp(t, traj.t, traj.position[:, i]) for i in range(3)], axis=1)
        q = np.stack([np.interp(t, traj.t, traj.orientation[:, i]) for i in range(4)], axis=1)
        q = Q.qnormalize(q)
    dist = np.sqrt(((pos - p.position) ** 2).sum(axis=1))
    ang = Q.qdist(q, p.q)
    return CartesianFitQuality(
        position_rmse=float(np.sqrt(np.mean(dist * dist))),
        position_max_error=float(dist.max()),
        position_final_error=float(dist[-1]),
        angle_rmse=float(np.sqrt(np.mean(ang * ang))),
        angle_max_error=float(ang.max()),
        angle_final_error=float(ang[-1]),
    )
