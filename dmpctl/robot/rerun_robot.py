"""The robot in a Rerun recording: its model, its joints moving, the end-effector paths.

Entities (besides :mod:`dmpctl.viz.rerun_entities`' layout), on the ``time`` timeline:

==========================================  ==========================================
entity                                      content
==========================================  ==========================================
``/robot/<robot>/...``                      the URDF's links and visuals, as Rerun's
                                            own URDF loader logs them (static), in the
                                            links' frames; fixed joints in ``/tf_static``
``/robot/base``                             Transform3D: the base link's frame placed
                                            at the scene's origin (``tf#/``, static)
``/robot/joints/<joint>``                   Transform3D of a joint the primitive moves,
                                            per sample of the first run (parent and
                                            child link frames); a joint it does not move:
                                            static, at its rest value
``/ee/paths``                               LineStrips3D: the end-effector path of every
                                            run, in the base frame (static)
``/ee/position``                            Points3D: the end effector of the first run,
                                            per sample
==========================================  ==========================================

One arm moves (the first run's); every run's end-effector path is drawn. Rerun's
loader reads a URDF file: a model given as a file is loaded from it (so its meshes
resolve), a stored one from a temporary copy (primitive shapes only).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from dmpctl.errors import DataError
from dmpctl.robot.arm import Arm
from dmpctl.robot.kinematics import rest_value

if TYPE_CHECKING:
    import rerun as rr

_EE_COLOR = (230, 120, 20)


def log_robot(rec: rr.RecordingStream, arm: Arm, runs: Sequence) -> None:
    """Log ``arm``'s robot moving along the first of ``runs`` (each with ``t`` (n,) and
    ``x`` (n, n_joints)), and every run's end-effector path."""
    import rerun as rr

    source = arm.robot.source
    with tempfile.TemporaryDirectory() as tmp:
        if os.path.isfile(source):
            path = source
        else:
            path = os.path.join(tmp, f"{arm.robot.name or 'robot'}.urdf")
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(arm.robot.urdf)
        try:
            tree = rr.urdf.UrdfTree.from_file_path(path, entity_path_prefix="robot")
            tree.log_urdf_to_recording(rec)
        except (RuntimeError, ValueError, OSError) as e:
            raise DataError(f"{source}: Rerun cannot load the URDF ({e})") from None
        rec.flush()
    # the URDF's frames form a tree of their own: root it at the scene's (the 3-D view's
    # origin "/", implicit frame "tf#/"), so that the arm and the paths share one space
    rec.log(
        "/robot/base",
        rr.Transform3D(parent_frame="tf#/", child_frame=arm.robot.base),
        static=True,
        strict=True,
    )
    first = runs[0]
    time = rr.TimeColumn("time", duration=np.asarray(first.t, dtype=float))
    for joint in tree.joints():
        if joint.joint_type == "fixed":
            continue
        entity = f"/robot/joints/{rr.escape_entity_path_part(joint.name)}"
        if joint.name in arm.joints:
            values = np.asarray(first.x)[:, arm.joints.index(joint.name)]
            columns = joint.compute_transform_columns(values.tolist(), clamp=False)
            rec.send_columns(entity, indexes=[time], columns=columns, strict=True)
        elif joint.name in arm.robot.joint_names:
            rest = rest_value(arm.robot.joint(joint.name))
            rec.log(entity, joint.compute_transform(rest, clamp=False), static=True, strict=True)
    _log_ee(rec, arm, runs, time)


def _log_ee(rec: rr.RecordingStream, arm: Arm, runs: Sequence, time) -> None:
    import rerun as rr

    paths = [arm.poses(np.asarray(r.x))[0].astype(np.float32) for r in runs]
    frame = rr.CoordinateFrame(arm.robot.base)
    rec.log("/ee/paths", rr.LineStrips3D(paths, colors=_EE_COLOR), frame, static=True, strict=True)
    rec.send_columns(
        "/ee/position",
        indexes=[time],
        columns=rr.Points3D.columns(positions=paths[0]),
        strict=True,
    )
    rec.log(
        "/ee/position", rr.Points3D.from_fields(colors=_EE_COLOR, radii=0.01), frame, static=True
    )
