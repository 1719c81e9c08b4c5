r"""A Cartesian rollout executed in joint space: differential inverse kinematics.

For each sample k of a tool path (positions ``p_k``, rotations ``R_k``) the joints
follow from the previous sample's ``q`` by damped least squares, iterated until the pose
is reached (closed-loop: the error, not the path's velocity, drives every step)::

    e = [p_k - p(q); 1/2 sum_i r_i x r_{k,i}]            (r_i: the columns of R(q))
    dq = J^+ e + N z,   J^+ = J^T (J J^T + lambda^2 I)^-1,   N = I - J^+ J

``z`` is the secondary task in the Jacobian's null space (it leaves the pose alone):

* joint limits (Liegeois 1977): ``z = -alpha grad H``, ``H = sum_j ((q_j - c_j) /
  (u_j - l_j))^2`` (c the middle of the range [l, u]), pushing away from the limits;
* with obstacles (:class:`dmpctl.robot.avoid.ArmAvoidance`), Maciejewski and Klein's
  secondary task as in :mod:`dmpctl.core.coupling.links`: for each obstacle the nearest
  control point within the margin m is moved out along its normal,
  ``(J_n N)^+ beta (m - d)``.

Each step is at most :data:`MAX_STEP` rad per joint; a joint is then clipped into its
limits (a last resort: the pose error it costs is reported). The first sample starts
from the start configuration and may need many iterations; the error of each sample
(position in metres, rotation angle in radians) is what remains after the iterations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmpctl.core.coupling.links import (
    damped_pinv,
    distance_jacobians,
    ee_jacobian,
    null_space_push,
)
from dmpctl.robot.arm import Arm

#: Damping lambda, joint-limit gain alpha, obstacle gain beta (per iteration).
DAMPING = 1e-3
LIMIT_GAIN = 0.05
OBSTACLE_GAIN = 0.3
#: Largest joint change of one iteration (rad or m); iterations per sample (the first: 50x).
MAX_STEP = 0.2
ITERATIONS = 8
#: Pose error below which a sample's iterations stop (m; rad).
TOLERANCE = 1e-7


@dataclass(frozen=True)
class JointPath:
    """q (n, n_joints) per sample; position_error (n,) metres and rotation_error (n,)
    radians of the tool against the path asked for."""

    q: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray

    def summary(self) -> dict:
        return {
            "ik_max_position_error": float(self.position_error.max()),
            "ik_max_rotation_error": float(self.rotation_error.max()),
        }


def _pose_error(fr, p: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(6,) ``[p - p(q); 1/2 sum r_i x r_ref_i]`` of one configuration."""
    Rq = fr.ee_rotation[0]
    rot = 0.5 * np.cross(Rq.T, R.T).sum(axis=0)
    return np.concatenate([p - fr.ee_position[0], rot])


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def follow(
    arm: Arm,
    positions: np.ndarray,
    rotations: np.ndarray,
    q0: np.ndarray,
    avoid=None,
) -> JointPath:
    """Joints of ``arm`` along tool ``positions (n, 3)`` and ``rotations (n, 3, 3)`` (the
    robot's base frame) from the start configuration ``q0 (n_joints,)``; ``avoid``: an
    :class:`dmpctl.robot.avoid.ArmAvoidance` whose obstacles the links keep clear of."""
    from dmpctl.robot.links import arm_geometry

    geo = avoid.geometry if avoid is not None else arm_geometry(arm)
    joints = [arm.robot.joint(n) for n in arm.joints]
    lower = np.array([j.lower for j in joints])
    upper = np.array([j.upper for j in joints])
    finite = np.isfinite(lower) & np.isfinite(upper)
    mid = np.where(finite, (lower + upper) / 2, 0.0)
    span = np.where(finite, upper - lower, np.inf)
    q = np.clip(np.asarray(q0, dtype=float), lower, upper)
    n = positions.shape[0]
    out = np.empty((n, q.shape[0]))
    pos_err, rot_err = np.empty(n), np.empty(n)
    for k in range(n):
        for _ in range(ITERATIONS * (50 if k == 0 else 1)):
            fr = geo.frames(q[None])
            e = _pose_error(fr, positions[k], rotations[k])
            J = ee_jacobian(fr, geo)
            Jp = damped_pinv(J, DAMPING)[0]
            N = np.eye(q.shape[0]) - Jp @ J[0]
            clear = np.zeros(q.shape[0]) if avoid is None else _clear(fr, geo, avoid, N)
            if np.abs(e).max() < TOLERANCE and not clear.any():
                break
            z = -LIMIT_GAIN * 2.0 * (q - mid) / (span * span)
            step = Jp @ e + N @ z + clear
            q = np.clip(q + np.clip(step, -MAX_STEP, MAX_STEP), lower, upper)
        fr = geo.frames(q[None])
        out[k] = q
        pos_err[k] = float(np.linalg.norm(positions[k] - fr.ee_position[0]))
        rot_err[k] = _angle(fr.ee_rotation[0], rotations[k])
    return JointPath(out, pos_err, rot_err)


def _clear(fr, geo, avoid, N: np.ndarray) -> np.ndarray:
    """The null-space step that moves the links out of the obstacles' margins (n,)."""
    m = avoid.margin_used
    near, d, Jn = distance_jacobians(fr, geo, avoid.term_obstacles, m)
    if near.size == 0:
        return np.zeros(N.shape[0])
    push = OBSTACLE_GAIN * np.maximum(m - d, 0.0)
    return null_space_push(Jn, N[None], push, 0.05).sum(axis=1)[0]


def rotations(quaternions: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of unit quaternions ``w, x, y, z`` (..., 4)."""
    q = np.asarray(quaternions, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def neutral(arm: Arm) -> np.ndarray:
    """The model's neutral configuration of ``arm``'s joints (0, or the nearest limit)."""
    from dmpctl.robot.kinematics import rest_value

    return np.array([rest_value(arm.robot.joint(n)) for n in arm.joints])


def in_joint_space(arm: Arm, rollout, q0: np.ndarray | None = None, avoid=None, limits=None):
    """A Cartesian ``rollout`` (:class:`dmpctl.core.primitive.Rollout` with an orientation)
    as a joint rollout of ``arm`` from ``q0`` (None: :func:`neutral`), and its summary:
    the IK's errors, the arm's limits judged (``limits``: :class:`dmpctl.core.batch.Limits`
    over the joints, the robot's added) and, with ``avoid``, the links' clearance.

    Velocities and accelerations are central differences of the joint samples.
    """
    from dmpctl.core.batch import Limits
    from dmpctl.core.primitive import Rollout
    from dmpctl.core.trajectory import Trajectory

    start = neutral(arm) if q0 is None else np.asarray(q0, dtype=float)
    t = rollout.path.t
    path = follow(arm, rollout.path.x, rotations(rollout.orientation), start, avoid)
    dq = np.gradient(path.q, t, axis=0)
    traj = Trajectory(t, path.q, dq, np.gradient(dq, t, axis=0), tuple(arm.joints))
    joints = Rollout(traj, traj, goal=path.q[-1])
    limits = arm.limits(limits or Limits.from_values(len(arm.joints)))
    summary: dict = {"duration": float(t[-1]), "dt": float(t[1] - t[0]), "n_steps": len(t)}
    summary["ik_error"] = path.summary()
    summary.update(arm.judged(traj, limits))
    if avoid is not None:
        from dmpctl.robot.avoid import clearance_summary

        summary.update(clearance_summary(avoid.columns(path.q[None])))
    return joints, summary
