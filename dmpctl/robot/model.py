"""Robot models from URDF: joints, their limits, frames and the chains a primitive moves.

A :class:`RobotModel` is plain values (the URDF text, its sha256, the movable
joints with their limits, the frames), built once by Pinocchio's URDF parser
(:func:`robot_from_urdf`), so that it can be stored with a primitive, sent to a
worker and compared. The shipped Franka Panda is ``panda``
(``dmpctl/robot/data/panda.urdf``: Franka's published kinematics and limits, no
meshes). Pinocchio is an optional extra: ``import pinocchio`` happens inside the
functions that need it, and a missing install is one DataError saying how to get it.

A URDF limit that is absent or not positive (a continuous joint's position, a
velocity of 0) is no limit: +-inf.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from dmpctl.errors import DataError, UsageError

#: The robots that ship with dmpctl: ``--robot NAME`` -> URDF file in dmpctl/robot/data.
SHIPPED = {"panda": "panda.urdf"}

PINOCCHIO_MISSING = "robot models need Pinocchio: pip install 'dmpctl[robot]'"

#: Joint types a primitive's dimension can drive (one coordinate each).
MOVABLE = ("revolute", "prismatic", "continuous")


def pinocchio():
    """The ``pinocchio`` module, or DataError saying how to install it."""
    try:
        import pinocchio as pin
    except ImportError:
        raise DataError(PINOCCHIO_MISSING) from None
    return pin


@dataclass(frozen=True)
class Joint:
    """One movable joint: its type, unit axis (in its own frame) and limits (rad or m;
    per s; N m or N; +-inf: none)."""

    name: str
    type: str
    axis: tuple[float, float, float]
    lower: float
    upper: float
    velocity: float
    effort: float


@dataclass(frozen=True)
class RobotModel:
    """A robot as a URDF and what dmpctl reads from it.

    joints : the movable joints, in the URDF's tree order (Pinocchio's)
    frames : every link name, base first
    parents : (link, its parent link) for every link but the base
    joint_links : (joint, the link it moves) for every movable joint
    fixed_links : (link, a link fixed to it) for every fixed joint
    """

    name: str
    source: str
    urdf: str
    sha256: str
    joints: tuple[Joint, ...]
    frames: tuple[str, ...]
    parents: tuple[tuple[str, str], ...]
    joint_links: tuple[tuple[str, str], ...]
    fixed_links: tuple[tuple[str, str], ...]

    @property
    def base(self) -> str:
        return self.frames[0]

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def joint(self, name: str) -> Joint:
        return self.joints[self.joint_names.index(name)]

    def check_joints(self, names: Sequence[str], what: str = "dimension") -> tuple[int, ...]:
        """The index of each of ``names`` among the joints; DataError for an unknown one."""
        known = self.joint_names
        unknown = [n for n in names if n not in known]
        if unknown:
            raise DataError(
                f"{what} {unknown[0]!r} is not a joint of robot {self.name!r} "
                f"(its joints: {', '.join(known)})"
            )
        return tuple(known.index(n) for n in names)

    def chain_tip(self, names: Sequence[str]) -> str:
        """The tip of the chain that joints ``names`` move: the end link of the deepest one.

        From the child link of the joint farthest from the base, follow the links
        fixed to it while there is exactly one (link8 -> hand -> hand_tcp).
        """
        return self._tip(self._deepest(names))

    def _deepest(self, names: Sequence[str]) -> str:
        self.check_joints(names)
        child = dict(self.joint_links)
        depth = {n: len(self.chain(child[n])) for n in names}
        return child[max(names, key=lambda n: depth[n])]

    def _tip(self, link: str) -> str:
        while True:
            fixed = [c for p, c in self.fixed_links if p == link]
            if len(fixed) != 1:
                return link
            link = fixed[0]

    def chain(self, frame: str) -> list[str]:
        """The frames from the base to ``frame`` (both included)."""
        parent = dict(self.parents)
        if frame not in self.frames:
            raise DataError(
                f"frame {frame!r} is not a link of robot {self.name!r} "
                f"(its links: {', '.join(self.frames)})"
            )
        out = [frame]
        while out[-1] in parent:
            out.append(parent[out[-1]])
        return out[::-1]


def _limit(value: float, sign: float) -> float:
    return float(value) if math.isfinite(value) and abs(value) < 1e300 else sign * math.inf


def robot_from_urdf(text: str, source: str) -> RobotModel:
    """The :class:`RobotModel` of URDF ``text`` (``source`` names it in messages).

    Parsed by Pinocchio (fixed base); DataError for a URDF it cannot read.
    """
    pin = pinocchio()
    urdf_joints = _urdf_joints(text, source)  # XML errors with their line and column
    with _stderr_captured() as said:
        try:
            model = pin.buildModelFromXML(text)
        except (ValueError, RuntimeError) as e:
            model, error = None, str(e)
    if model is None:
        # urdfdom says why on the C stderr ("Error:   No link elements found ..."): its
        # first line is the reason, the exception only that there is no model
        lines = [ln.strip() for ln in (said() + "\n" + error).splitlines() if ln.strip()]
        reason = lines[0].removeprefix("Error:").strip() if lines else "not valid"
        raise DataError(f"{source}: not a URDF robot model ({reason})")
    import hashlib  # here: loading OpenSSL is for robots, not for every rollout

    sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    joints = []
    for jid in range(1, model.njoints):
        name = model.names[jid]
        jm = model.joints[jid]
        if jm.nv != 1:
            raise DataError(f"{source}: joint {name!r} has {jm.nv} coordinates (dmpctl takes 1)")
        iq, iv = jm.idx_q, jm.idx_v
        kind, axis = urdf_joints.get(name, ("revolute", (1.0, 0.0, 0.0)))
        lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
        if kind == "continuous" or not hi > lo:
            lo, hi = -math.inf, math.inf
        vel, eff = model.velocityLimit[iv], model.effortLimit[iv]
        joints.append(
            Joint(
                name,
                kind,
                axis,
                _limit(lo, -1),
                _limit(hi, 1),
                _limit(vel, 1) if vel > 0 else math.inf,
                _limit(eff, 1) if eff > 0 else math.inf,
            )
        )
    frames, parents, fixed, joint_links = _tree(model, pin)
    return RobotModel(
        name=str(model.name),
        source=source,
        urdf=text,
        sha256=sha,
        joints=tuple(joints),
        frames=tuple(frames),
        parents=tuple(parents.items()),
        joint_links=tuple(joint_links.items()),
        fixed_links=tuple(fixed),
    )


@contextlib.contextmanager
def _stderr_captured():
    """Capture what C libraries write on file descriptor 2 (urdfdom's messages)."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        text: list[str] = []
        try:
            yield lambda: "".join(text)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        text.append(tmp.read().decode("utf-8", "replace"))


def _urdf_joints(text: str, source: str) -> dict[str, tuple[str, tuple[float, float, float]]]:
    """Joint name -> its URDF type and unit axis (URDF's default: 1 0 0).

    Read here because Pinocchio folds a continuous joint into a revolute one and
    keeps the axis inside its joint model.
    """
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise DataError(f"{source}: not a URDF robot model ({e})") from None
    out = {}
    for j in root.iter("joint"):
        kind, el = j.get("type", ""), j.find("axis")
        text = "1 0 0" if el is None else el.get("xyz", "1 0 0")
        try:
            axis = [float(v) for v in text.split()]
        except ValueError:
            axis = []
        norm = math.sqrt(sum(v * v for v in axis)) if len(axis) == 3 else 0.0
        if not norm > 0 or not math.isfinite(norm):
            if kind in MOVABLE:
                raise DataError(f"{source}: joint {j.get('name')!r}: axis {text!r} is not a vector")
            axis, norm = [1.0, 0.0, 0.0], 1.0
        out[j.get("name", "")] = (kind, (axis[0] / norm, axis[1] / norm, axis[2] / norm))
    return out


def _tree(model, pin):
    """Link names (base first), link -> parent link, fixed (parent, child), joint -> child."""
    frames, parents = [], {}
    fixed: list[tuple[str, str]] = []
    joint_child: dict[str, str] = {}
    body = pin.FrameType.BODY
    for f in model.frames:
        if f.type != body:
            continue
        frames.append(f.name)
        via = model.frames[f.parentFrame]  # the joint frame that carries this link
        if via.name == "universe" or via.parentFrame >= len(model.frames):
            continue
        parent = model.frames[via.parentFrame]
        if parent.type != body:  # the root link hangs from 'universe'
            continue
        parents[f.name] = parent.name
        if via.type == pin.FrameType.JOINT:
            joint_child[via.name] = f.name
        else:
            fixed.append((parent.name, f.name))
    return frames, parents, fixed, joint_child


def shipped_urdf(name: str) -> str:
    """The URDF text of a shipped robot (``panda``)."""
    return (
        resources.files("dmpctl.robot").joinpath("data").joinpath(SHIPPED[name]).read_text("utf-8")
    )


def load_robot(spec: str) -> RobotModel:
    """``panda`` (a shipped robot) or the path of a URDF file, as a :class:`RobotModel`."""
    if spec in SHIPPED:
        return robot_from_urdf(shipped_urdf(spec), spec)
    path = Path(spec)
    if not path.is_file():
        known = ", ".join(SHIPPED)
        raise UsageError(f"robot {spec!r}: no such URDF file (shipped robots: {known})")
    try:
        text = path.read_text("utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise DataError(f"{spec}: cannot read the URDF ({e})") from None
    return robot_from_urdf(text, spec)
