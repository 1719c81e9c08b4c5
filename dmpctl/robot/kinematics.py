"""Forward kinematics of one frame for many configurations at once, and Jacobians.

The pose of frame ``f`` in the robot's base frame is a product of constant
placements and joint motions along the chain from the base to ``f``::

    base_from_f(q) = P_1 M_1(q_1) P_2 M_2(q_2) ... P_k M_k(q_k) F

``P_j`` is joint ``j``'s placement in its parent joint's frame (its URDF origin,
with the fixed joints before it folded in, as Pinocchio builds it), ``F`` the
frame's placement in the last joint's frame, and ``M_j`` the joint's motion
along its unit axis ``u_j``: a rotation by ``q`` about it or a translation ``q u_j``.
With ``A_j`` a rotation that takes the z axis to ``u_j``, ``M_j(q) = A_j Z(q) A_j^T``
(``Z``: the motion about or along z), so the product is one of constants and
z-motions::

    base_from_f(q) = C_0 Z(q_1) C_1 Z(q_2) ... Z(q_k) C_k,
    C_0 = P_1 A_1,  C_j = A_j^T P_{j+1} A_{j+1},  C_k = A_k^T F

:func:`base_from_frame` evaluates it for every configuration of an ``(..., n_joints)``
array at once: a product with ``C_j`` is one matrix product over all configurations
(the poses stacked as rows), and ``Z(q)`` mixes two columns
(``x' = cos q x + sin q y``, ``y' = -sin q x + cos q y``) or adds ``q z`` to the
translation. :func:`base_from_frame_pinocchio` calls Pinocchio's
``framesForwardKinematics`` once per configuration, the reference the tests
hold it to (and the slower one for batches: bench/bench_robot.py). Joints of
the robot that the configuration does not give are held at their rest value
(:func:`rest_value`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.robot.model import Joint, RobotModel, pinocchio

_PIN_MODELS: dict[str, object] = {}


def pin_model(robot: RobotModel):
    """Pinocchio's model of ``robot`` (built once per URDF)."""
    model = _PIN_MODELS.get(robot.sha256)
    if model is None:
        model = pinocchio().buildModelFromXML(robot.urdf)
        _PIN_MODELS[robot.sha256] = model
    return model


def rest_value(joint: Joint) -> float:
    """Where a joint the primitive does not move is held: 0, or the nearest limit."""
    return float(min(max(0.0, joint.lower), joint.upper))


@dataclass(frozen=True)
class Chain:
    """The constants of the product above for one frame.

    constants : (k + 1, 4, 4) ``C_0 ... C_k``; prismatic : (k,) bool; columns : (k,)
    index of each joint in a configuration vector, -1 where it is held at ``rest`` (k,).
    """

    robot: str
    frame: str
    constants: np.ndarray
    prismatic: np.ndarray
    columns: np.ndarray
    rest: np.ndarray


def chain(robot: RobotModel, joints: Sequence[str], frame: str) -> Chain:
    """The chain from ``robot``'s base to ``frame``, for configurations of ``joints``."""
    pin = pinocchio()
    robot.chain(frame)  # DataError naming the links for an unknown frame
    robot.check_joints(joints)
    model = pin_model(robot)
    fid = model.getFrameId(frame, pin.FrameType.BODY)
    f = model.frames[fid]
    support = [j for j in model.supports[f.parentJoint] if j > 0]
    k = len(support)
    placements, axes = np.empty((k, 4, 4)), np.empty((k, 3))
    prismatic, columns, rest = np.zeros(k, bool), np.full(k, -1), np.zeros(k)
    for i, jid in enumerate(support):
        joint = robot.joint(model.names[jid])
        placements[i] = model.jointPlacements[jid].homogeneous
        axes[i] = joint.axis
        prismatic[i] = joint.type == "prismatic"
        if joint.name in joints:
            columns[i] = list(joints).index(joint.name)
        rest[i] = rest_value(joint)
    aligned = [z_to(u) for u in axes]
    constants = [placements[0] @ aligned[0]] if k else []
    for i in range(1, k):
        constants.append(aligned[i - 1].T @ placements[i] @ aligned[i])
    tip = f.placement.homogeneous
    constants.append(aligned[-1].T @ tip if k else tip)
    return Chain(robot.name, frame, np.array(constants), prismatic, columns, rest)


def z_to(u: np.ndarray) -> np.ndarray:
    """(4, 4) rotation taking the z axis to the unit vector ``u`` (Rodrigues about z x u)."""
    u = np.asarray(u, dtype=float)
    A = np.eye(4)
    axis, c = np.cross([0.0, 0.0, 1.0], u), float(u[2])
    s = float(np.linalg.norm(axis))
    if s < 1e-12:  # along z: the identity, or half a turn about x
        if c < 0:
            A[1, 1] = A[2, 2] = -1.0
        return A
    k = axis / s
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    A[:3, :3] = np.eye(3) + s * kx + (1.0 - c) * (kx @ kx)
    return A


#: Configurations evaluated at once: a block's arrays stay in the cache (measured in
#: bench/bench_robot.py: larger blocks are slower per configuration).
BLOCK = 2048


def base_from_frame(c: Chain, q: np.ndarray) -> np.ndarray:
    """(..., 4, 4) poses of ``c.frame`` in the base frame for configurations ``q`` (..., n)."""
    q = np.asarray(q, dtype=float)
    flat = q.reshape(-1, q.shape[-1])
    out = np.zeros((flat.shape[0], 4, 4))
    out[:, 3, 3] = 1.0
    for lo in range(0, flat.shape[0], BLOCK):
        out[lo : lo + BLOCK, :3] = _top_rows(c, flat[lo : lo + BLOCK])
    return out.reshape(q.shape[:-1] + (4, 4))


def _top_rows(c: Chain, q: np.ndarray) -> np.ndarray:
    """(n, 3, 4): the top three rows of the poses for configurations ``q`` (n, n_joints)."""
    n = q.shape[0]
    # the poses' rows stacked, (n * 3, 4): a product with C_j is one matrix product
    T = np.tile(c.constants[0][:3], (n, 1)).reshape(n, 3, 4)
    for i in range(c.prismatic.shape[0]):
        col = c.columns[i]
        qi = q[:, col] if col >= 0 else np.full(n, c.rest[i])
        if c.prismatic[i]:
            T[:, :, 3] += qi[:, None] * T[:, :, 2]
        else:
            cs, sn = np.cos(qi)[:, None], np.sin(qi)[:, None]
            x, y = T[:, :, 0].copy(), T[:, :, 1]
            T[:, :, 0] = cs * x + sn * y
            T[:, :, 1] = cs * y - sn * x
        T = (T.reshape(-1, 4) @ c.constants[i + 1]).reshape(n, 3, 4)
    return T


def _pin_configuration(robot: RobotModel, model, joints: Sequence[str]):
    """A function q (n,) of ``joints`` -> Pinocchio's configuration vector (nq,)."""
    base = np.zeros(model.nq)
    slots = []
    for jid in range(1, model.njoints):
        jm, joint = model.joints[jid], robot.joint(model.names[jid])
        value = rest_value(joint)
        col = list(joints).index(joint.name) if joint.name in joints else -1
        if jm.nq == 2:  # a continuous joint: cos, sin
            base[jm.idx_q : jm.idx_q + 2] = math.cos(value), math.sin(value)
        else:
            base[jm.idx_q] = value
        if col >= 0:
            slots.append((jm.idx_q, jm.nq, col))

    def configuration(q: np.ndarray) -> np.ndarray:
        out = base.copy()
        for iq, nq, col in slots:
            if nq == 2:
                out[iq], out[iq + 1] = math.cos(q[col]), math.sin(q[col])
            else:
                out[iq] = q[col]
        return out

    return configuration


def base_from_frame_pinocchio(
    robot: RobotModel, joints: Sequence[str], frame: str, q: np.ndarray
) -> np.ndarray:
    """(N, 4, 4) poses of ``frame`` for configurations ``q`` (N, n): one Pinocchio call each."""
    pin = pinocchio()
    model = pin_model(robot)
    data = model.createData()
    fid = model.getFrameId(frame, pin.FrameType.BODY)
    configuration = _pin_configuration(robot, model, joints)
    q = np.asarray(q, dtype=float).reshape(-1, len(joints))
    out = np.empty((q.shape[0], 4, 4))
    for i in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, configuration(q[i]))
        out[i] = data.oMf[fid].homogeneous
    return out


def jacobian(robot: RobotModel, joints: Sequence[str], frame: str, q: np.ndarray) -> np.ndarray:
    """(6, n) Jacobian of ``frame``'s linear and angular velocity (base-frame axes) in
    ``joints``: ``[v; w] = J dq/dt`` at configuration ``q`` (n,)."""
    pin = pinocchio()
    model = pin_model(robot)
    data = model.createData()
    fid = model.getFrameId(frame, pin.FrameType.BODY)
    full = _pin_configuration(robot, model, joints)(np.asarray(q, dtype=float))
    J = pin.computeFrameJacobian(model, data, full, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    cols = [model.joints[model.getJointId(n)].idx_v for n in joints]
    return np.asarray(J)[:, cols]


def quaternions(R: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions w, x, y, z (w >= 0) of rotation matrices ``R`` (..., 3, 3).

    Shepperd's method: from the largest of the four squared components, so that no
    division is by a small number.
    """
    R = np.asarray(R, dtype=float)
    t = np.trace(R, axis1=-2, axis2=-1)
    d = np.stack([t, R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]], axis=-1)
    k = np.argmax(d, axis=-1)
    r = lambda i, j: R[..., i, j]  # noqa: E731
    cand = np.stack(
        [
            np.stack([1 + t, r(2, 1) - r(1, 2), r(0, 2) - r(2, 0), r(1, 0) - r(0, 1)], -1),
            np.stack(
                [r(2, 1) - r(1, 2), 1 + 2 * r(0, 0) - t, r(0, 1) + r(1, 0), r(0, 2) + r(2, 0)], -1
            ),
            np.stack(
                [r(0, 2) - r(2, 0), r(0, 1) + r(1, 0), 1 + 2 * r(1, 1) - t, r(1, 2) + r(2, 1)], -1
            ),
            np.stack(
                [r(1, 0) - r(0, 1), r(0, 2) + r(2, 0), r(1, 2) + r(2, 1), 1 + 2 * r(2, 2) - t], -1
            ),
        ],
        axis=-2,
    )
    q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)
