"""A primitive's dimensions bound to a robot's joints: limits, end-effector poses.

An :class:`Arm` names which joints a primitive's dimensions drive (by name: every
dimension must be a joint of the URDF) and which frame is its end effector
(default: the tip of the chain those joints move, :meth:`RobotModel.chain_tip`).
Joints the primitive does not drive are held at their rest value
(:func:`dmpctl.robot.kinematics.rest_value`).

Limits: the URDF's position limits (lower, upper) and velocity limit of every
driven joint, and accelerations from a MoveIt ``joint_limits.yaml``
(:func:`read_acceleration_limits`), are combined with the ones asked for
(``--max-vel``/``--max-acc``): the smaller of the two holds.

The end-effector path length is the sum of the distances between consecutive
samples of its position, ``L = sum_k |p_{k+1} - p_k|``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources

import numpy as np

from dmpctl.core.batch import Limits
from dmpctl.errors import DataError
from dmpctl.robot.kinematics import Chain, base_from_frame, chain, quaternions
from dmpctl.robot.model import SHIPPED, RobotModel

#: The summary columns an arm adds to every run (``generalize --summary``).
EE_COLUMNS = ("ee_x", "ee_y", "ee_z", "ee_qw", "ee_qx", "ee_qy", "ee_qz", "ee_path_length")


@dataclass(frozen=True)
class Arm:
    """``robot``'s joints ``joints`` (a primitive's dimension names, in its order), its end
    effector ``frame`` and acceleration limits per joint (``max_acc``, inf: none)."""

    robot: RobotModel
    joints: tuple[str, ...]
    frame: str
    max_acc: tuple[float, ...] = field(default=())

    @cached_property
    def chain(self) -> Chain:
        return chain(self.robot, self.joints, self.frame)

    def limits(self, asked: Limits) -> Limits:
        """``asked`` with the robot's position, velocity and acceleration limits added."""
        joints = [self.robot.joint(n) for n in self.joints]
        vel = np.minimum(asked.max_vel, [j.velocity for j in joints])
        acc = asked.max_acc if not self.max_acc else np.minimum(asked.max_acc, self.max_acc)
        return replace(
            asked,
            max_vel=vel,
            max_acc=acc,
            lower=np.array([j.lower for j in joints]),
            upper=np.array([j.upper for j in joints]),
        )

    def poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector positions (..., 3) and quaternions w, x, y, z (..., 4) for ``q``
        (..., n_joints), in the robot's base frame."""
        T = base_from_frame(self.chain, q)
        return T[..., :3, 3], quaternions(T[..., :3, :3])

    def summary(self, x: np.ndarray, limits: Limits | None = None) -> dict:
        """``robot`` (name, sha256 and the ``limits`` judged, finite ones only),
        ``ee_final`` and ``ee_path_length`` of configurations ``x`` (n, n_joints)."""
        pos, quat = self.poses(x[[-1]])
        return {
            "robot": self.listing(limits),
            "ee_final": {
                "frame": self.frame,
                "base_frame": self.robot.base,
                "position": pos[0].tolist(),
                "quaternion": quat[0].tolist(),
            },
            "ee_path_length": float(path_length(self.poses(x)[0])),
        }

    def judged(self, traj, limits: Limits) -> dict:
        """The summary of a trajectory ``traj`` (``t``, ``x``, ``v``, ``a`` over the joints)
        judged against ``limits`` (with the robot's: :meth:`limits`): ``within_limits``,
        ``limits_broken`` when it is not, and :meth:`summary`."""
        from dmpctl.jobs.breaks import broken_limits

        breaks = broken_limits(self.joints, limits, traj.t, traj.x, traj.v, traj.a)
        out: dict = {"within_limits": not breaks}
        if breaks:
            out["limits_broken"] = breaks
        out.update(self.summary(traj.x, limits))
        return out

    def listing(self, limits: Limits | None = None) -> dict:
        """The robot and, per joint, the limits ``limits`` holds it to (finite ones)."""
        out: dict = {"name": self.robot.name, "sha256": self.robot.sha256}
        if limits is not None:
            given = {
                "lower": limits.lower,
                "upper": limits.upper,
                "max_vel": limits.max_vel,
                "max_acc": limits.max_acc,
            }
            out["limits"] = {
                key: {
                    n: float(v) for n, v in zip(self.joints, values, strict=True) if np.isfinite(v)
                }
                for key, values in given.items()
                if values is not None and np.isfinite(values).any()
            }
        return out

    def columns(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """:data:`EE_COLUMNS` of runs ``x`` (n_runs, n_steps, n_joints), each (n_runs,)."""
        pos, quat = self.poses(x[:, -1])
        lengths = path_length(self.poses(x)[0])
        values = [*pos.T, *quat.T, lengths]
        return dict(zip(EE_COLUMNS, values, strict=True))


def path_length(p: np.ndarray) -> np.ndarray:
    """Length of the polylines ``p`` (..., n, 3): the sum of their segments' lengths."""
    return np.linalg.norm(np.diff(p, axis=-2), axis=-1).sum(axis=-1)


def arm_for(
    robot: RobotModel,
    names: Sequence[str],
    frame: str | None = None,
    max_acc: Mapping[str, float] | None = None,
) -> Arm:
    """The :class:`Arm` of a primitive with dimensions ``names`` on ``robot``.

    DataError for a dimension that is not a joint of the robot (listing its joints),
    or an ``frame`` that is not one of its links (listing them).
    """
    robot.check_joints(names)
    if frame is None:
        frame = robot.chain_tip(names)
    robot.chain(frame)
    acc: tuple[float, ...] = ()
    if max_acc is not None:
        acc = tuple(float(max_acc.get(n, math.inf)) for n in names)
    return Arm(robot, tuple(names), frame, acc)


def read_acceleration_limits(path: str) -> dict[str, float]:
    """Joint -> acceleration limit from a MoveIt ``joint_limits.yaml`` (``panda``: the
    shipped Panda's, Franka's published ``ddq_max``).

    The format: ``joint_limits: {<joint>: {has_acceleration_limits: true,
    max_acceleration: A, ...}}`` (the top key may be left out); joints with
    ``has_acceleration_limits: false`` or no ``max_acceleration`` have none.
    """
    import yaml

    if path in SHIPPED:
        path = str(
            resources.files("dmpctl.robot").joinpath("data").joinpath(f"{path}_joint_limits.yaml")
        )
    try:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.safe_load(fh)
    except OSError as e:
        raise DataError(f"{path}: cannot read ({e.strerror})") from None
    except yaml.YAMLError as e:
        raise DataError(f"{path}: not YAML ({str(e).splitlines()[0]})") from None
    if isinstance(doc, Mapping) and isinstance(doc.get("joint_limits"), Mapping):
        doc = doc["joint_limits"]
    if not isinstance(doc, Mapping):
        raise DataError(f"{path}: expected a mapping of joints to their limits")
    out = {}
    for joint, entry in doc.items():
        if not isinstance(entry, Mapping):
            raise DataError(f"{path}: joint {joint!r}: expected a mapping of limits")
        if entry.get("has_acceleration_limits", True) is False:
            continue
        value = entry.get("max_acceleration")
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
            raise DataError(f"{path}: joint {joint!r}: max_acceleration must be a positive number")
        if math.isfinite(value):
            out[str(joint)] = float(value)
    return out
