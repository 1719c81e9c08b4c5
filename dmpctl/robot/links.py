"""Control points on a robot's links and their kinematics for many configurations at once.

Control points (:func:`link_points`), per link of the arm's chain that a driven joint
moves (from the first driven joint to the end-effector frame):

* from the link's URDF ``<collision>`` geometry where it has one: a sphere is one point
  of its radius; a cylinder or capsule of radius r and length l is points along its axis
  at most r apart (ends included), each of radius r; a box is points along its longest
  edge at most half its cross-section's diagonal apart, each of that radius (the half
  diagonal: the box lies inside the spheres' union). A mesh is not read: such a link,
  like one without collision geometry, gets
* points along the link: from its frame's origin to the next link's (the next joint's
  origin) at most :data:`SPACING` apart, of radius 0 (the link's axis; the margin then
  has to cover its thickness).

:func:`arm_geometry` gives :class:`dmpctl.core.coupling.links.ArmGeometry`: the points'
layout and the chain as arrays (fixed joint transforms, axes, types, points per link) for
the compiled kinematics (:mod:`dmpctl.core.coupling.armkernels`) of the joints' origins
and axes, the points and the end effector's pose, a product along the tree (Pinocchio's
joint placements):

    base_from_joint_j(q) = base_from_joint_parent(j) P_j M_j(q_j)

with ``M_j`` a rotation about (or translation along) the joint's unit axis (Rodrigues:
``I + sin q K + (1 - cos q) K^2``, K the axis' cross-product matrix). Joints the
primitive does not drive are held at their rest value.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from dmpctl.core.coupling.links import ArmGeometry
from dmpctl.robot.arm import Arm
from dmpctl.robot.kinematics import pin_model, rest_value, z_to
from dmpctl.robot.model import pinocchio

#: Largest distance between two control points along a link without collision geometry, m.
SPACING = 0.05
#: The default margin, as a fraction of the robot's size (:func:`robot_size`).
MARGIN_FRACTION = 0.1


@dataclass(frozen=True)
class LinkPoints:
    """Control points: link (m,) names, parent joint ids (m,) in Pinocchio's model,
    positions (m, 3) in that joint's frame, radii (m,)."""

    links: tuple[str, ...]
    joints: np.ndarray
    local: np.ndarray
    radii: np.ndarray


def _rpy_placement(el) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (3, 3) and translation (3,) of an URDF ``<origin>`` element (or identity)."""
    pin = pinocchio()
    if el is None:
        return np.eye(3), np.zeros(3)
    xyz = [float(v) for v in el.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
    return np.asarray(pin.rpy.rpyToMatrix(*rpy)), np.array(xyz)


def _along(a: np.ndarray, b: np.ndarray, spacing: float) -> np.ndarray:
    """Points from a to b (both included) at most ``spacing`` apart, (n, 3)."""
    n = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing)) + 1
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def _shape_points(geometry) -> tuple[np.ndarray, float] | None:
    """Points (n, 3) in the shape's frame and their radius; None for a mesh or nothing."""
    for shape in geometry:
        if shape.tag == "sphere":
            return np.zeros((1, 3)), float(shape.get("radius"))
        if shape.tag in ("cylinder", "capsule"):
            r, half = float(shape.get("radius")), float(shape.get("length")) / 2
            return _along(np.array([0, 0, -half]), np.array([0, 0, half]), max(r, 1e-3)), r
        if shape.tag == "box":
            size = np.array([float(v) for v in shape.get("size").split()])
            k = int(np.argmax(size))
            r = 0.5 * float(np.linalg.norm(np.delete(size, k)))
            end = np.zeros(3)
            end[k] = size[k] / 2
            return _along(-end, end, max(r, 1e-3)), r
    return None


def _collision_points(link_el) -> list[tuple[np.ndarray, float]]:
    """Each ``<collision>`` of a link as (points (n, 3) in the link frame, radius)."""
    out = []
    for col in link_el.findall("collision"):
        geometry = col.find("geometry")
        got = None if geometry is None else _shape_points(geometry)
        if got is None:
            return []  # a mesh: the link is treated as having no collision geometry
        R, p = _rpy_placement(col.find("origin"))
        out.append((got[0] @ R.T + p, got[1]))
    return out


def link_points(arm: Arm) -> LinkPoints:
    """The control points of ``arm``'s links (module docstring)."""
    model = pin_model(arm.robot)
    frames = {f.name: f for f in model.frames if f.type == pinocchio().FrameType.BODY}
    driven = {model.getJointId(n) for n in arm.joints}
    urdf_links = {el.get("name"): el for el in ET.fromstring(arm.robot.urdf).findall("link")}
    chain = arm.robot.chain(arm.frame)
    names, joints, local, radii = [], [], [], []
    for i, link in enumerate(chain):
        f = frames[link]
        if not driven & set(model.supports[f.parentJoint]):
            continue
        placed = f.placement
        parts = _collision_points(urdf_links[link])
        if not parts and i + 1 < len(chain):
            nxt = frames[chain[i + 1]]
            end = (
                nxt.placement.translation
                if nxt.parentJoint == f.parentJoint
                else model.jointPlacements[nxt.parentJoint].translation
            )
            parts = [(_along(placed.translation, np.asarray(end), SPACING), 0.0)]
            placed = None  # already in the joint's frame
        for pts, r in parts:
            if placed is not None:
                pts = pts @ placed.rotation.T + placed.translation
            names += [link] * len(pts)
            joints += [f.parentJoint] * len(pts)
            local.append(pts)
            radii += [r] * len(pts)
    local_arr = np.concatenate(local) if local else np.zeros((0, 3))
    return LinkPoints(tuple(names), np.array(joints, int), local_arr, np.array(radii))


def arm_geometry(arm: Arm) -> ArmGeometry:
    """The :class:`ArmGeometry` of ``arm``: its control points and its chain as arrays."""
    model = pin_model(arm.robot)
    pts = link_points(arm)
    frame = model.frames[model.getFrameId(arm.frame, pinocchio().FrameType.BODY)]
    ids = [model.getJointId(n) for n in arm.joints]
    support = np.array([[k in model.supports[j] for k in ids] for j in pts.joints.tolist()], bool)
    support = support.reshape(len(pts.joints), len(ids))
    ee_support = np.array([k in model.supports[frame.parentJoint] for k in ids], bool)
    joints = [arm.robot.joint(n) for n in arm.joints]
    prismatic = np.array([j.type == "prismatic" for j in joints], bool)
    names = tuple(dict.fromkeys(pts.links))
    link_index = np.array([names.index(n) for n in pts.links], int)
    lower, upper = (np.array([getattr(j, s) for j in joints], float) for s in ("lower", "upper"))
    return ArmGeometry(
        _chain(arm, model, pts, frame, ids), pts.radii, link_index, names, support, ee_support,
        prismatic, lower, upper,
    )  # fmt: skip


def _chain(arm: Arm, model, pts: LinkPoints, frame, ids: list[int]) -> tuple:
    """The chain of :mod:`dmpctl.core.coupling.armkernels` (module docstring), in the form
    of :mod:`dmpctl.robot.kinematics`: each joint's frame turned by ``A_j`` (z to its axis)
    so that its motion mixes two columns (or adds along the third), and constants
    ``C_j = A_parent^T P_j A_j`` between them; a point ``p`` of joint j's frame is carried
    as ``A_j^T [p; 1]``, the end-effector frame ``F`` as ``A_j^T F``."""
    rob = arm.robot
    joints = [rob.joint(model.names[j]) for j in range(1, model.njoints)]
    aligned = [np.eye(4)] + [z_to(np.array(j.axis, float)) for j in joints]
    constants = [
        aligned[model.parents[j]].T @ model.jointPlacements[j].homogeneous @ aligned[j]
        for j in range(1, model.njoints)
    ]
    local = np.vstack([pts.local.T, np.ones(pts.local.shape[0])])  # (4, m)
    point_local = np.array(
        [aligned[j].T @ local[:, i] for i, j in enumerate(pts.joints.tolist())]
    ).reshape(-1, 4)
    ee = frame.parentJoint
    return (
        np.array([int(p) for p in model.parents[1:]], np.int64),
        np.array(constants, float).reshape(-1, 4, 4),
        np.array([j.type == "prismatic" for j in joints], bool),
        np.array(
            [arm.joints.index(j.name) if j.name in arm.joints else -1 for j in joints], np.int64
        ),  # fmt: skip
        np.array([rest_value(j) for j in joints], float),
        np.array(ids, np.int64),
        np.array(pts.joints, np.int64),
        point_local,
        np.array([ee], np.int64),
        aligned[ee].T @ frame.placement.homogeneous,
    )


def robot_size(arm: Arm) -> float:
    """Length of the polyline through the driven joints' origins and the end effector at
    the rest pose, metres: what the default margin is relative to."""
    geo = arm_geometry(arm)
    q = np.array([[rest_value(arm.robot.joint(n)) for n in arm.joints]])
    fr = geo.frames(q)
    pts = np.vstack([fr.origins[0], fr.ee_position])
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) or 1.0


def default_margin(arm: Arm) -> float:
    """:data:`MARGIN_FRACTION` of :func:`robot_size`, metres."""
    return MARGIN_FRACTION * robot_size(arm)
