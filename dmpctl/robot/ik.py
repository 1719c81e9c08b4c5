r"""A Cartesian rollout executed in joint space: differential inverse kinematics.

For each sample k of a tool path (positions ``p_k``, rotations ``R_k``) the joints
follow from the previous sample's ``q`` by damped least squares, iterated until the pose
is reached (closed-loop: the error, not the path's velocity, drives every step)::

    e = [p_k - p(q); 1/2 sum_i r_i x r_{k,i}]            (r_i: the columns of R(q))
    dq = J^+ e + N z,   J^+ = J^T (J J^T + lambda^2 I)^-1,   N = I - J^+ J

``z`` is the secondary task in the Jacobian's null space (it leaves the pose alone):

* joint limits (Liegeois 1977): ``z = -alpha w_k grad H``, ``H = sum_j ((q_j - c_j) /
  (u_j - l_j))^2`` (c the middle of the range [l, u]), pushing away from the limits.
  ``w_k = min(1, |e_k| / s)`` with ``e_k`` the pose error of sample k's first iteration
  (the tool's step from the previous sample, m and rad) and ``s`` = :data:`REST_STEP`:
  at full strength while the tool moves at least ``s`` a sample, below that in
  proportion to its motion, so the null-space motion comes to rest when the tool does
  (a gradient step every iteration would drift the joints along the self-motion for as
  long as the tool creeps into its goal);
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

from dmpctl.core.coupling.links import damped_pinv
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
#: The tool's step per sample (m; rad) from which the joint-limit term acts at full
#: strength (w_k above): 1 mm a sample is 0.1 m/s at the 10 ms of the shipped primitives.
REST_STEP = 1e-3
#: Pose error (m; rad) beyond which the joints do not execute the pose: the run counts as
#: broken (exit 3), as for a broken limit.
REACH = (1e-3, 1e-2)
#: Start configurations tried beyond the seed and the middle of the ranges
#: (:func:`start_configurations`).
RESTARTS = 16
#: The summary columns of the tracking error per run (m; rad), as ``--json``'s ``ik_error``.
IK_COLUMNS = ("ik_max_position_error", "ik_max_rotation_error")


@dataclass(frozen=True)
class JointPath:
    """q (n, n_joints) per sample; position_error (n,) metres and rotation_error (n,)
    radians of the tool against the path asked for (:func:`follow_runs`: a leading run
    axis on each)."""

    q: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray

    def summary(self) -> dict:
        return {
            "ik_max_position_error": float(self.position_error.max()),
            "ik_max_rotation_error": float(self.rotation_error.max()),
        }

    def missed(self, t: np.ndarray) -> str | None:
        """Where the joints miss the pose by more than :data:`REACH` (of :func:`follow`'s
        path, sample times ``t``), in words; None where they reach it everywhere."""
        off = np.maximum(self.position_error / REACH[0], self.rotation_error / REACH[1])
        if off.max() <= 1.0:
            return None
        k = int(np.argmax(off > 1.0))
        return (
            f"the joints do not reach the tool's pose from t = {t[k]:.6g} s "
            f"({self.position_error[k]:.3g} m, {self.rotation_error[k]:.3g} rad off; "
            f"at most {REACH[0]:g} m, {REACH[1]:g} rad)"
        )

    def columns(self) -> dict[str, np.ndarray]:
        """Per run (of :func:`follow_runs`): the largest errors, :data:`IK_COLUMNS`."""
        errors = (self.position_error.max(axis=-1), self.rotation_error.max(axis=-1))
        return dict(zip(IK_COLUMNS, errors, strict=True))


def _pose_errors(fr, p: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(r, 6) ``[p - p(q); 1/2 sum r_i x r_ref_i]`` of r configurations."""
    Rq = fr.ee_rotation
    rot = 0.5 * np.cross(Rq.transpose(0, 2, 1), R.transpose(0, 2, 1)).sum(axis=1)
    return np.concatenate([p - fr.ee_position, rot], axis=1)


def _angles(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """(r,) angles of the rotations ``Ra^T Rb`` of r pairs (r, 3, 3)."""
    c = (np.einsum("rij,rij->r", Ra, Rb) - 1.0) / 2.0  # trace(Ra^T Rb)
    return np.arccos(np.clip(c, -1.0, 1.0))


def follow(
    arm: Arm,
    positions: np.ndarray,
    rotations: np.ndarray,
    q0,
    avoid=None,
    rest_step: float = REST_STEP,
) -> JointPath:
    """Joints of ``arm`` along tool ``positions (n, 3)`` and ``rotations (n, 3, 3)`` (the
    robot's base frame) from the start configuration ``q0 (n_joints,)``; ``avoid``: an
    :class:`dmpctl.robot.avoid.ArmAvoidance` whose obstacles the links keep clear of;
    ``rest_step``: :data:`REST_STEP` (0: the joint-limit term at full strength always)."""
    q0 = np.asarray(q0)[None]
    path = follow_runs(arm, positions[None], rotations[None], q0, avoid, rest_step)
    return JointPath(path.q[0], path.position_error[0], path.rotation_error[0])


def follow_runs(
    arm: Arm,
    positions: np.ndarray,
    rotations: np.ndarray,
    q0: np.ndarray,
    avoid=None,
    rest_step: float = REST_STEP,
) -> JointPath:
    """:func:`follow` of R runs at once: ``positions (R, n, 3)``, ``rotations (R, n, 3, 3)``,
    ``q0 (R or 1, n_joints)``; a :class:`JointPath` with a leading run axis.

    Each run iterates until its own pose is reached (the others go on without it), so a
    run's joints do not depend on which runs share its batch.
    """
    from dmpctl.robot.links import arm_geometry

    geo = avoid.geometry if avoid is not None else arm_geometry(arm)
    lower, upper = _bounds(arm)
    finite = np.isfinite(lower) & np.isfinite(upper)
    lo, hi = np.where(finite, lower, 0.0), np.where(finite, upper, 0.0)  # no inf - inf
    mid = (lo + hi) / 2
    span = np.where(finite, hi - lo, np.inf)
    R, n = positions.shape[:2]
    d = lower.shape[0]
    q = np.clip(np.broadcast_to(np.asarray(q0, dtype=float), (R, d)), lower, upper)
    out = np.empty((R, n, d))
    pos_err, rot_err = np.empty((R, n)), np.empty((R, n))
    for k in range(n):
        idx = np.arange(R)  # the runs still iterating on sample k
        w = None  # per run: the joint-limit term's weight w_k
        for _ in range(ITERATIONS * (50 if k == 0 else 1)):
            qa = q[idx]
            fr, J = geo.ee_jacobian(qa)
            e = _pose_errors(fr, positions[idx, k], rotations[idx, k])
            if w is None:  # the tool's step to sample k
                step_k = np.linalg.norm(e, axis=1)
                w = np.minimum(1.0, step_k / rest_step) if rest_step > 0 else np.ones(R)
            Jp = damped_pinv(J, DAMPING)
            N = np.eye(d) - Jp @ J
            clear = np.zeros_like(qa) if avoid is None else _clear(qa, geo, avoid, N)
            go = (np.abs(e).max(axis=1) >= TOLERANCE) | clear.any(axis=1)
            if not go.any():
                break
            idx, qa, e, Jp, N, clear = idx[go], qa[go], e[go], Jp[go], N[go], clear[go]
            z = -LIMIT_GAIN * w[idx, None] * 2.0 * (qa - mid) / (span * span)
            step = (Jp @ e[..., None])[..., 0] + (N @ z[..., None])[..., 0] + clear
            q[idx] = np.clip(qa + np.clip(step, -MAX_STEP, MAX_STEP), lower, upper)
        fr = geo.frames(q)
        out[:, k] = q
        pos_err[:, k] = np.linalg.norm(positions[:, k] - fr.ee_position, axis=1)
        rot_err[:, k] = _angles(fr.ee_rotation, rotations[:, k])
    return JointPath(out, pos_err, rot_err)


def _clear(q: np.ndarray, geo, avoid, N: np.ndarray) -> np.ndarray:
    """The null-space steps (r, n) that move the links out of the obstacles' margins, of
    r configurations ``q (r, n)`` whose null-space projectors are ``N (r, n, n)``."""
    out = np.zeros_like(q)
    for i in range(q.shape[0]):  # one configuration at a time (a compiled step)
        out[i] = geo.clearing_step(
            q[i], N[i], avoid.term_obstacles, avoid.margin_used, OBSTACLE_GAIN, 0.05
        )
    return out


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


def start_configurations(arm: Arm, positions, rotations, seed) -> np.ndarray:
    """Joints (R, n_joints) of ``arm`` that put the tool at ``positions (R, 3)``,
    ``rotations (R, 3, 3)``: the starts of R runs that are given no start configuration.

    The IK from ``seed`` (n_joints,) can stall with every joint at a limit (the Panda's
    neutral pose is stretched out, a singularity), so it restarts as IK solvers do: from
    the middle of the joints' ranges, then from :data:`RESTARTS` points spread over them
    (an unscrambled Halton sequence: the same on every run). Each run keeps the first
    solution within :data:`REACH`, else the one with the smallest error; runs are solved
    together, each on its own (:func:`follow_runs`), so a run's start does not depend on
    the runs beside it.
    """
    from scipy.stats import qmc

    lower, upper = _bounds(arm)
    lo, hi = np.where(np.isfinite(lower), lower, -np.pi), np.where(np.isfinite(upper), upper, np.pi)
    spread = qmc.Halton(d=lo.shape[0], scramble=False).random(RESTARTS + 1)[1:]
    seeds = [np.asarray(seed, dtype=float), (lo + hi) / 2, *(lo + spread * (hi - lo))]
    p, R = np.asarray(positions)[:, None], np.asarray(rotations)[:, None]
    out = np.empty((p.shape[0], lo.shape[0]))
    best = np.full(p.shape[0], np.inf)
    todo = np.arange(p.shape[0])
    for q in seeds:
        path = follow_runs(arm, p[todo], R[todo], q[None])
        err = np.maximum(path.position_error[:, 0] / REACH[0], path.rotation_error[:, 0] / REACH[1])
        better = err < best[todo]
        out[todo[better]], best[todo[better]] = path.q[better, 0], err[better]
        todo = todo[err > 1.0]
        if not todo.size:
            break
    return out


def _bounds(arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    joints = [arm.robot.joint(n) for n in arm.joints]
    return np.array([j.lower for j in joints]), np.array([j.upper for j in joints])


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

    t, Rs = rollout.path.t, rotations(rollout.orientation)
    if q0 is None:
        start = start_configurations(arm, rollout.path.x[:1], Rs[:1], neutral(arm))[0]
    else:
        start = np.asarray(q0, dtype=float)
    path = follow(arm, rollout.path.x, Rs, start, avoid)
    dq = np.gradient(path.q, t, axis=0)
    traj = Trajectory(t, path.q, dq, np.gradient(dq, t, axis=0), tuple(arm.joints))
    joints = Rollout(traj, traj, goal=path.q[-1])
    limits = arm.limits(limits or Limits.from_values(len(arm.joints)))
    summary: dict = {"duration": float(t[-1]), "dt": float(t[1] - t[0]), "n_steps": len(t)}
    summary["ik_error"] = path.summary()
    if (missed := path.missed(t)) is not None:
        summary["ik_missed"] = missed
    summary.update(arm.judged(traj, limits))
    if avoid is not None:
        from dmpctl.robot.avoid import clearance_summary

        summary.update(clearance_summary(avoid.columns(path.q[None])))
    return joints, summary


@dataclass(frozen=True)
class InJoints:
    """Runs of a Cartesian primitive executed by ``arm``'s joints (``generalize --robot``).

    q0 : (n_joints,) the start configuration of every run (None: each run's own, found by
        :func:`start_configurations`)
    avoid : the obstacles (a :class:`dmpctl.jobs.avoid.Avoidance`, in the robot's base
        frame) the links keep clear of (:meth:`~dmpctl.jobs.avoid.Avoidance.for_arm`, made
        where the runs are computed: plain values travel to a job's workers), or None
    limits : :class:`dmpctl.core.batch.Limits` over the joints (None: the robot's alone)
    """

    arm: Arm
    q0: np.ndarray | None = None
    avoid: object = None
    limits: object = None

    def joints(self, b, links=None):
        """The joints of the runs of ``b`` (a BatchRollout with an orientation), the links
        clear of ``links`` (an ArmAvoidance; None: of :attr:`avoid`'s obstacles): a
        :class:`~dmpctl.core.trajectory.BatchTrajectory` (velocities and accelerations
        central differences of the samples) and the :class:`JointPath` (errors per run)."""
        from dmpctl.core.trajectory import BatchTrajectory

        if links is None and self.avoid is not None:
            links = self.avoid.for_arm(self.arm)
        t, Rs = b.path.t, rotations(b.orientation)
        if self.q0 is None:  # each run from where its own first pose is reached
            q0 = start_configurations(self.arm, b.path.x[:, 0], Rs[:, 0], neutral(self.arm))
        else:
            q0 = np.asarray(self.q0, dtype=float)[None]
        path = follow_runs(self.arm, b.path.x, Rs, q0, links)
        dq = np.gradient(path.q, t, axis=1)
        ddq = np.gradient(dq, t, axis=1)
        return BatchTrajectory(t, path.q, dq, ddq, tuple(self.arm.joints)), path

    def columns(self, b) -> tuple:
        """The joints of the runs of ``b`` (:meth:`joints`), their summary columns, each
        (n_runs,): :data:`IK_COLUMNS`, ``joints_within_limits`` (1.0: the joints' samples
        hold the limits, else 0.0) and with obstacles the links' clearance
        (:meth:`ArmAvoidance.columns`); and for the runs that break a joint limit (row in
        ``b`` -> the breaks, in words)."""
        from dmpctl.core.batch import Limits
        from dmpctl.jobs.breaks import broken_limits, describe

        links = None if self.avoid is None else self.avoid.for_arm(self.arm)
        traj, path = self.joints(b, links)
        limits = self.arm.limits(self.limits or Limits.from_values(len(self.arm.joints)))
        held = limits.held(np.abs(traj.v).max(axis=1), np.abs(traj.a).max(axis=1))
        held &= limits.positions_held(traj.x.min(axis=1), traj.x.max(axis=1))
        out = {**path.columns(), "joints_within_limits": held.astype(float)}
        if links is not None:
            out.update(links.columns(traj.x))
        why = {}
        for i in np.flatnonzero(~held):
            run = traj.run(int(i))
            breaks = broken_limits(self.arm.joints, limits, run.t, run.x, run.v, run.a)
            why[int(i)] = describe(breaks)
        return traj, out, why
