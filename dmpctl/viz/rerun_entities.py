"""A :class:`~dmpctl.viz.rerun_scene.Scene` as Rerun entities, and its default blueprint.

:mod:`rerun` is imported inside the functions only (importing it costs about 0.4 s).
Written for rerun-sdk 0.41 (``>=0.41,<0.42``).

Entity layout
-------------
All time series are on one timeline named ``time`` (a duration, in seconds).
``<run>`` is the run's label (``labels[i]``, default ``"0"``, ``"1"``, ...) and
``<dim>`` a dimension name (``Trajectory.names``, default ``y0``, ``y1``, ...),
both escaped as Rerun entity path parts (``rr.escape_entity_path_part``: a space or
``/`` in a name is backslash-escaped). Rows are what
:func:`~dmpctl.viz.rerun_log.read_rrd_summary` counts.

=====================================  ===========================  =======================
entity                                 content                      rows
=====================================  ===========================  =======================
``/rollout/<run>/position/<dim>``      Scalars + SeriesLines        n_steps of the run
``/rollout/<run>/velocity/<dim>``      Scalars + SeriesLines        n_steps of the run
``/rollout/<run>/acceleration/<dim>``  Scalars + SeriesLines        n_steps of the run
``/demo/<dim>``                        Scalars + SeriesLines        n_steps of the demo
``/paths/rollouts``                    LineStrips3D, a strip a run  1 (static)
``/paths/starts``                      Points3D, first positions    1 (static)
``/paths/goals``                       Points3D, last positions     1 (static)
``/paths/demo``                        LineStrips3D                 1 (static)
``/obstacles``                         Points3D with radii          1 (static)
``/poses/<k>``                         Arrows3D: frame axes         1 (static)
``/poses/<k>/frame``                   Transform3D + axes           n_steps of its run
``/log``                               TextLog                      1 (at time 0)
=====================================  ===========================  =======================

- Time series are written for the first ``max_series_runs`` runs only (default 20: a
  batch may hold 10,000 runs); ``/log`` then says how many were left out. Paths,
  starts and goals are written for every run, as one batch each.
- Paths exist only for 2-D and 3-D rollouts (and demos); 2-D positions are drawn in
  the z = 0 plane. So are 2-D obstacle centers.
- The demo's time is shifted to start at 0, as rollouts do. Demos carry positions
  only, so there is no demo velocity or acceleration.
- The SeriesLines names are ``<dim>`` for a single run, ``<dim> [<run>]`` for
  several, ``<dim> [demo]`` for the demo (drawn grey).
- ``/poses/<k>`` (pose trajectory ``k``, for Cartesian DMPs) is on the time grid of
  run ``k`` (run 0 when there are fewer runs): the moving frame is a Transform3D
  (quaternions converted from w, x, y, z to Rerun's x, y, z, w) with TransformAxes3D,
  and up to 12 static samples along the path are drawn as red/green/blue axis arrows.
- Obstacles are spheres: Points3D whose radii are in scene units.
- Internal entities (``/__properties``) are not part of the layout.

The file also holds a default blueprint (:func:`blueprint`): a 3-D view of ``/paths``,
``/obstacles`` and ``/poses`` (when present) beside position, velocity and
acceleration plots.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.viz.rerun_scene import Run, Scene

if TYPE_CHECKING:
    import rerun as rr

__all__ = ["MAX_POSE_ARROWS", "QUANTITIES", "blueprint", "log_scene"]

QUANTITIES = ("position", "velocity", "acceleration")
MAX_POSE_ARROWS = 12

# tab10, as RGB
_PALETTE = np.array(
    [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ],
    dtype=np.uint8,
)
_DEMO_COLOR = (128, 128, 128)
_START_COLOR = (44, 160, 44)
_GOAL_COLOR = (214, 39, 40)
_OBSTACLE_COLOR = (255, 127, 14, 128)
_MANY_RUNS_COLOR = (31, 119, 180, 60)
_AXIS_COLORS = np.array([[230, 40, 40], [40, 200, 40], [40, 80, 230]], dtype=np.uint8)


def log_scene(rec: rr.RecordingStream, scene: Scene, max_series_runs: int) -> None:
    """Log every entity of ``scene`` (the layout above) to ``rec``.

    Time series go out for the first ``max_series_runs`` runs; paths for all.
    """
    series_runs = scene.runs[:max_series_runs]
    _log_series(rec, series_runs, scene.names, several=len(scene.runs) > 1)
    if scene.demo is not None:
        _log_demo(rec, scene.demo, scene.demo_names, scene.has_demo_path)
    if scene.has_paths:
        _log_paths(rec, scene.runs, scene.stacked, scene.labelled, max_series_runs)
    if scene.obstacles is not None:
        _log_obstacles(rec, *scene.obstacles)
    for k, (t, xyz, xyzw) in enumerate(scene.poses):
        _log_pose(rec, k, t, xyz, xyzw)
    note = logged_note(scene, max_series_runs)
    if note is not None:
        _log_note(rec, note)


def logged_note(scene: Scene, max_series_runs: int) -> str | None:
    """What the recording holds of the runs when some is left out (None: everything)."""
    n = len(scene.runs)
    if n <= max_series_runs:
        return None
    series = f"time series for the first {max_series_runs} of {n} runs"
    if scene.has_paths:
        return f"{series}; paths{' and poses' if scene.poses else ''} for all"
    dims = scene.runs[0].x.shape[1]
    return f"{series}; no paths (paths are drawn for 2 or 3 dimensions, the runs have {dims})"


def blueprint(
    scene: Scene, max_series_runs: int, robot: bool = False
) -> Any:  # rr.blueprint.Blueprint | None
    """The default layout: the 3-D view beside one time-series plot per quantity.

    None when there is nothing to show (no series and nothing 3-D). With a
    ``robot`` the 3-D view shows it and its end-effector paths too.
    """
    import rerun.blueprint as rrb

    series_labels = [r.label for r in scene.runs[:max_series_runs]]
    plots = []
    for q in QUANTITIES:
        contents = [f"+ /rollout/{_part(lab)}/{q}/**" for lab in series_labels]
        if q == "position" and scene.demo is not None:
            contents.append("+ /demo/**")
        if contents:
            plots.append(rrb.TimeSeriesView(name=q, origin="/", contents=contents))
    views: list[Any] = []
    if scene.has_3d or robot:
        contents = ["+ /paths/**", "+ /obstacles", "+ /poses/**"]
        if robot:
            contents += ["+ /robot/**", "+ /ee/**"]
        views.append(rrb.Spatial3DView(name="paths", origin="/", contents=contents))
    if plots:
        views.append(rrb.Vertical(*plots))
    if not views:
        return None
    return rrb.Blueprint(rrb.Horizontal(*views) if len(views) > 1 else views[0])


def _part(name: str) -> str:
    import rerun as rr

    return rr.escape_entity_path_part(name)


def _as_xyz(points: np.ndarray) -> np.ndarray:
    """(..., 2) or (..., 3) as float32 (..., 3), 2-D padded with z = 0."""
    points = np.asarray(points, dtype=np.float32)
    if points.shape[-1] == 2:
        pad = np.zeros(points.shape[:-1] + (1,), dtype=np.float32)
        points = np.concatenate([points, pad], axis=-1)
    return points


def _rotation_matrices(xyzw: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of unit quaternions given as x, y, z, w."""
    x, y, z, w = xyzw.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def _log_series(
    rec: rr.RecordingStream, runs: tuple[Run, ...], names: tuple[str, ...], several: bool
) -> None:
    import rerun as rr

    parts = [_part(n) for n in names]
    for run in runs:
        time = rr.TimeColumn("time", duration=run.t)
        label = _part(run.label)
        for q, data in zip(QUANTITIES, (run.x, run.v, run.a), strict=True):
            for j, (name, part) in enumerate(zip(names, parts, strict=True)):
                entity = f"/rollout/{label}/{q}/{part}"
                rec.send_columns(
                    entity,
                    indexes=[time],
                    columns=rr.Scalars.columns(scalars=data[:, j]),
                    strict=True,
                )
                series = f"{name} [{run.label}]" if several else name
                rec.log(entity, rr.SeriesLines(names=series), static=True, strict=True)


def _log_demo(rec: rr.RecordingStream, demo: Demo, names: tuple[str, ...], with_path: bool) -> None:
    import rerun as rr

    time = rr.TimeColumn("time", duration=demo.t - demo.t[0])
    for j, name in enumerate(names):
        entity = f"/demo/{_part(name)}"
        rec.send_columns(
            entity, indexes=[time], columns=rr.Scalars.columns(scalars=demo.y[:, j]), strict=True
        )
        rec.log(
            entity,
            rr.SeriesLines(names=f"{name} [demo]", colors=_DEMO_COLOR),
            static=True,
            strict=True,
        )
    if with_path:
        rec.log(
            "/paths/demo",
            rr.LineStrips3D([_as_xyz(demo.y)], colors=_DEMO_COLOR, labels="demo"),
            static=True,
            strict=True,
        )


def _log_paths(
    rec: rr.RecordingStream,
    runs: tuple[Run, ...],
    stacked: np.ndarray | None,
    with_labels: bool,
    max_series_runs: int,
) -> None:
    import rerun as rr

    n = len(runs)
    strips: Any = _as_xyz(stacked) if stacked is not None else [_as_xyz(r.x) for r in runs]
    if n <= max(max_series_runs, 1):
        colors: Any = _PALETTE[np.arange(n) % len(_PALETTE)]
    else:
        colors = _MANY_RUNS_COLOR
    labels = [r.label for r in runs] if with_labels else None
    rec.log(
        "/paths/rollouts",
        rr.LineStrips3D(strips, colors=colors, labels=labels),
        static=True,
        strict=True,
    )
    starts = np.stack([_as_xyz(r.x[0]) for r in runs])
    goals = np.stack([_as_xyz(r.x[-1]) for r in runs])
    rec.log("/paths/starts", rr.Points3D(starts, colors=_START_COLOR), static=True, strict=True)
    rec.log("/paths/goals", rr.Points3D(goals, colors=_GOAL_COLOR), static=True, strict=True)


def _log_obstacles(rec: rr.RecordingStream, centers: np.ndarray, radii: np.ndarray | None) -> None:
    import rerun as rr

    rec.log(
        "/obstacles",
        rr.Points3D(_as_xyz(centers), radii=radii, colors=_OBSTACLE_COLOR),
        static=True,
        strict=True,
    )


def _log_pose(
    rec: rr.RecordingStream, k: int, t: np.ndarray, xyz: np.ndarray, xyzw: np.ndarray
) -> None:
    import rerun as rr

    extent = float(np.max(np.ptp(xyz, axis=0)))
    length = 0.1 * extent if extent > 0 else 0.05
    rec.send_columns(
        f"/poses/{k}/frame",
        indexes=[rr.TimeColumn("time", duration=t)],
        columns=rr.Transform3D.columns(translation=xyz, quaternion=xyzw),
        strict=True,
    )
    rec.log(f"/poses/{k}/frame", rr.TransformAxes3D(length), static=True, strict=True)
    idx = np.unique(np.linspace(0, len(t) - 1, min(MAX_POSE_ARROWS, len(t))).round().astype(int))
    rot = _rotation_matrices(xyzw[idx])  # columns are the frame's axes
    vectors = (rot.transpose(0, 2, 1) * length).reshape(-1, 3)
    origins = np.repeat(xyz[idx], 3, axis=0)
    colors = np.tile(_AXIS_COLORS, (len(idx), 1))
    rec.log(
        f"/poses/{k}",
        rr.Arrows3D(vectors=vectors, origins=origins, colors=colors),
        static=True,
        strict=True,
    )


def _log_note(rec: rr.RecordingStream, text: str) -> None:
    """One INFO line at ``/log``, at time 0."""
    import rerun as rr

    rec.send_columns(
        "/log",
        indexes=[rr.TimeColumn("time", duration=[0.0])],
        columns=rr.TextLog.columns(text=[text], level=["INFO"]),
        strict=True,
    )
