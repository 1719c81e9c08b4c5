"""Rollouts, demonstrations, obstacles and poses as a Rerun recording (``.rrd``).

:mod:`rerun` is imported inside the functions only (importing it costs about 0.4 s),
so importing this module is free. Written for rerun-sdk 0.41 (``>=0.41,<0.42``).

Entity layout
-------------
All time series are on one timeline named ``time`` (a duration, in seconds).
``<run>`` is the run's label (``labels[i]``, default ``"0"``, ``"1"``, ...) and
``<dim>`` a dimension name (``Trajectory.names``, default ``y0``, ``y1``, ...),
both escaped as Rerun entity path parts (``rr.escape_entity_path_part``: a space or
``/`` in a name is backslash-escaped). Rows are what :func:`read_rrd_summary` counts.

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

The file also holds a default blueprint: a 3-D view of ``/paths``, ``/obstacles`` and
``/poses`` (when present) beside position, velocity and acceleration plots.
"""

from __future__ import annotations

import os
import threading
import uuid
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.core.trajectory import BatchTrajectory, Trajectory
from dmpctl.errors import DataError, DmpctlError
from dmpctl.viz import atomic_output

if TYPE_CHECKING:
    import rerun as rr

__all__ = ["read_rrd_summary", "write_rrd"]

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

# os.environ is process-global: serialize our temporary removal of RERUN.
_ENV_LOCK = threading.Lock()


class _Run:
    """One rollout, normalized: t (n,), x/v/a (n, d)."""

    __slots__ = ("a", "label", "t", "v", "x")

    def __init__(
        self, label: str, t: np.ndarray, x: np.ndarray, v: np.ndarray, a: np.ndarray
    ) -> None:
        self.label, self.t, self.x, self.v, self.a = label, t, x, v, a


def _dim_names(names: Sequence[str], n_dims: int, what: str) -> tuple[str, ...]:
    names = tuple(str(n) for n in names) or tuple(f"y{i}" for i in range(n_dims))
    if len(names) != n_dims:
        raise DataError(f"{what}: {len(names)} names for {n_dims} dimensions")
    if any(not n for n in names):
        raise DataError(f"{what}: empty dimension name")
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise DataError(f"{what}: duplicate dimension name {dup!r}")
    return names


def _check_traj(
    what: str, t: np.ndarray, x: np.ndarray, v: np.ndarray, a: np.ndarray
) -> tuple[np.ndarray, ...]:
    t = np.asarray(t, dtype=np.float64)
    x, v, a = (np.asarray(z, dtype=np.float64) for z in (x, v, a))
    if t.ndim != 1 or t.shape[0] == 0:
        raise DataError(f"{what}: t must be a non-empty 1-D array, got shape {t.shape}")
    for key, z in (("x", x), ("v", v), ("a", a)):
        if z.ndim != 2 or z.shape[0] != t.shape[0] or z.shape[1] == 0:
            raise DataError(f"{what}: {key} has shape {z.shape}, expected ({t.shape[0]}, n_dims)")
    if not (x.shape == v.shape == a.shape):
        raise DataError(f"{what}: x, v, a have shapes {x.shape}, {v.shape}, {a.shape}")
    if not np.all(np.isfinite(t)):
        raise DataError(f"{what}: t holds NaN or infinity")
    return t, x, v, a


def _normalize_runs(
    runs: Sequence[Trajectory] | Trajectory | BatchTrajectory, labels: Sequence[str] | None
) -> tuple[list[_Run], tuple[str, ...], np.ndarray | None]:
    """Runs as :class:`_Run`, the dimension names, and x as (R, n, d) if all have n steps."""
    if isinstance(runs, Trajectory):
        runs = [runs]
    if isinstance(runs, BatchTrajectory):
        x, v, a = (np.asarray(z, dtype=np.float64) for z in (runs.x, runs.v, runs.a))
        if x.ndim != 3 or v.shape != x.shape or a.shape != x.shape:
            raise DataError(
                f"batch: x, v, a have shapes {x.shape}, {v.shape}, {a.shape}, "
                "expected (n_runs, n_steps, n_dims)"
            )
        t = np.asarray(runs.t, dtype=np.float64)
        if t.ndim != 1 or t.shape[0] == 0 or t.shape[0] != x.shape[1]:
            raise DataError(f"batch: t has shape {t.shape} for x of shape {x.shape}")
        if not np.all(np.isfinite(t)):
            raise DataError("batch: t holds NaN or infinity")
        n_dims, names_src, stacked = x.shape[2], runs.names, x
        items = [(t, x[i], v[i], a[i]) for i in range(x.shape[0])]
    else:
        items = []
        n_dims = 0
        names_src: Sequence[str] = ()
        for i, run in enumerate(runs):
            if not isinstance(run, Trajectory):
                raise DataError(f"run {i}: expected a Trajectory, got {type(run).__name__}")
            items.append(_check_traj(f"run {i}", run.t, run.x, run.v, run.a))
            d = items[-1][1].shape[1]
            if i == 0:
                n_dims, names_src = d, run.names
            elif d != n_dims:
                raise DataError(f"run {i}: {d} dimensions, run 0 has {n_dims}")
            elif run.names and names_src and tuple(run.names) != tuple(names_src):
                raise DataError(f"run {i}: dimension names differ from run 0's")
        stacked = None  # one (R, n, d) array for the paths when all runs have n steps
        if items and all(it[1].shape == items[0][1].shape for it in items):
            stacked = np.stack([it[1] for it in items])
    names = _dim_names(names_src, n_dims, "rollouts") if items else ()
    if labels is None:
        run_labels = [str(i) for i in range(len(items))]
    else:
        run_labels = [str(s) for s in labels]
        if len(run_labels) != len(items):
            raise DataError(f"{len(run_labels)} labels for {len(items)} runs")
        if any(not s for s in run_labels):
            raise DataError("empty run label")
        if len(set(run_labels)) != len(run_labels):
            dup = next(s for s in run_labels if run_labels.count(s) > 1)
            raise DataError(f"duplicate run label {dup!r}")
    out = [_Run(lab, *it) for lab, it in zip(run_labels, items, strict=True)]
    return out, names, stacked


def _as_xyz(points: np.ndarray) -> np.ndarray:
    """(..., 2) or (..., 3) as float32 (..., 3), 2-D padded with z = 0."""
    points = np.asarray(points, dtype=np.float32)
    if points.shape[-1] == 2:
        pad = np.zeros(points.shape[:-1] + (1,), dtype=np.float32)
        points = np.concatenate([points, pad], axis=-1)
    return points


def _check_obstacles(
    obstacles: np.ndarray | None, radii: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray | None] | None:
    if obstacles is None:
        if radii is not None:
            raise DataError("obstacle_radii given without obstacles")
        return None
    centers = np.asarray(obstacles, dtype=np.float64)
    if centers.ndim == 1 and centers.shape[0] in (2, 3):
        centers = centers[None, :]
    if centers.ndim != 2 or centers.shape[1] not in (2, 3):
        raise DataError(f"obstacles: shape {centers.shape}, expected (k, 2) or (k, 3) centers")
    if not np.all(np.isfinite(centers)):
        raise DataError("obstacles: centers hold NaN or infinity")
    if radii is None:
        return centers, None
    r = np.asarray(radii, dtype=np.float64)
    if r.ndim == 0:
        r = np.full(centers.shape[0], float(r))
    if r.shape != (centers.shape[0],):
        raise DataError(f"obstacle_radii: shape {r.shape} for {centers.shape[0]} obstacles")
    if not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise DataError("obstacle_radii: radii must be positive and finite")
    return centers, r


def _check_poses(
    poses: Sequence[tuple[np.ndarray, np.ndarray]] | None, runs: list[_Run]
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Each pose trajectory as (t, xyz (n, 3), quaternion x, y, z, w (n, 4), unit norm)."""
    if not poses:
        return []
    if not runs:
        raise DataError("poses: a run is needed for their time grid")
    out = []
    for k, pose in enumerate(poses):
        try:
            xyz, quat = pose
        except (TypeError, ValueError):
            raise DataError(f"pose {k}: expected a pair (xyz, quaternion_wxyz)") from None
        xyz = np.asarray(xyz, dtype=np.float64)
        quat = np.asarray(quat, dtype=np.float64)
        t = runs[k if k < len(runs) else 0].t
        n = t.shape[0]
        if xyz.shape != (n, 3):
            raise DataError(f"pose {k}: xyz has shape {xyz.shape}, expected ({n}, 3)")
        if quat.shape != (n, 4):
            raise DataError(f"pose {k}: quaternion has shape {quat.shape}, expected ({n}, 4)")
        if not (np.all(np.isfinite(xyz)) and np.all(np.isfinite(quat))):
            raise DataError(f"pose {k}: NaN or infinity")
        norm = np.linalg.norm(quat, axis=1)
        if np.any(norm < 1e-9):
            raise DataError(f"pose {k}: zero quaternion at step {int(np.argmin(norm))}")
        wxyz = quat / norm[:, None]
        out.append((t, xyz, np.ascontiguousarray(wxyz[:, [1, 2, 3, 0]])))
    return out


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


def _open_stream(
    application_id: str, path: str | os.PathLike[str], temp: Path, blueprint: Any
) -> rr.RecordingStream:
    """An enabled recording stream saving to ``temp``, whatever ``RERUN`` says.

    ``RERUN=off`` (read when a stream is created, including the blueprint's stream
    that ``save`` creates) silently turns every call into a no-op; a file the
    caller asked for by name is written anyway.
    """
    import rerun as rr

    with _ENV_LOCK:
        saved = os.environ.pop("RERUN", None)
        try:
            rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
            if not rec.is_enabled():
                raise DmpctlError(f"{path}: Rerun logging is disabled in this process")
            rec.save(temp, default_blueprint=blueprint)
        finally:
            if saved is not None:
                os.environ["RERUN"] = saved
    return rec


def _blueprint(
    series_labels: list[str], has_demo_series: bool, has_3d: bool
) -> Any:  # rr.blueprint.Blueprint
    import rerun.blueprint as rrb

    plots = []
    for q in QUANTITIES:
        contents = [f"+ /rollout/{_part(lab)}/{q}/**" for lab in series_labels]
        if q == "position" and has_demo_series:
            contents.append("+ /demo/**")
        if contents:
            plots.append(rrb.TimeSeriesView(name=q, origin="/", contents=contents))
    views: list[Any] = []
    if has_3d:
        views.append(
            rrb.Spatial3DView(
                name="paths", origin="/", contents=["+ /paths/**", "+ /obstacles", "+ /poses/**"]
            )
        )
    if plots:
        views.append(rrb.Vertical(*plots))
    if not views:
        return None
    return rrb.Blueprint(rrb.Horizontal(*views) if len(views) > 1 else views[0])


def _part(name: str) -> str:
    import rerun as rr

    return rr.escape_entity_path_part(name)


def write_rrd(
    path: str | os.PathLike[str],
    runs: Sequence[Trajectory] | Trajectory | BatchTrajectory,
    *,
    demo: Demo | None = None,
    obstacles: np.ndarray | None = None,
    obstacle_radii: np.ndarray | None = None,
    poses: Sequence[tuple[np.ndarray, np.ndarray]] | None = None,
    labels: Sequence[str] | None = None,
    application_id: str = "dmpctl",
    max_series_runs: int = 20,
) -> None:
    """Write rollouts (and a demo, obstacles, poses) as a Rerun recording file.

    The entity layout is in the module docstring. The file is written to a temp
    file beside ``path``, flushed and closed by Rerun (``flush`` then ``disconnect``),
    checked, then renamed over ``path``; on any error ``path`` is left as it was.

    Parameters
    ----------
    path : str or path-like
        The ``.rrd`` file to write; its folder must exist. An existing file is replaced.
    runs : sequence of Trajectory, a Trajectory, or a BatchTrajectory
        The rollouts; all with the same number of dimensions (and names). May be
        empty when a demo is given. A BatchTrajectory is used without copying it
        into per-run objects (the fast path for 10,000 runs).
    demo : Demo, optional
        Drawn as ``/demo/<dim>`` time series and, when 2-D or 3-D, ``/paths/demo``.
    obstacles : array, shape (k, 2) or (k, 3), optional
        Obstacle centers, drawn at ``/obstacles``.
    obstacle_radii : array, shape (k,) or scalar, optional
        Obstacle radii in position units (spheres); without them, small markers.
    poses : sequence of (xyz (n, 3), quaternion w, x, y, z (n, 4)), optional
        Pose trajectories (Cartesian DMPs); pose ``k`` lies on the time grid of run
        ``k`` (of run 0 when there are fewer runs) and must have as many steps.
        Quaternions need not be normalized (they are).
    labels : sequence of str, optional
        One unique name per run, used as ``<run>`` in entity paths and as strip labels.
        Default ``"0"``, ``"1"``, ...
    application_id : str
        The Rerun application id of the recording.
    max_series_runs : int
        Write time series for at most this many runs (the first ones).

    Raises
    ------
    DataError
        ``"<path>: folder does not exist"``; inconsistent shapes, names or labels;
        nothing to write.
    DmpctlError
        Rerun could not be enabled.

    Notes
    -----
    ``RERUN=off`` in the environment disables Rerun streams silently; this function
    removes ``RERUN`` from ``os.environ`` while it creates its stream and file sink
    (under a lock) and restores it, so the file asked for is written regardless.
    Before the rename, the temp file is opened with Rerun's reader to check that
    its footer (written when the stream disconnects) is there.
    """
    if max_series_runs < 0:
        raise DataError(f"max_series_runs must be >= 0, got {max_series_runs}")
    run_list, names, stacked = _normalize_runs(runs, labels)
    obst = _check_obstacles(obstacles, obstacle_radii)
    pose_list = _check_poses(poses, run_list)
    if not run_list and demo is None:
        raise DataError(f"{path}: nothing to write (no runs and no demo)")
    demo_names: tuple[str, ...] = ()
    if demo is not None:
        if not isinstance(demo, Demo):
            raise DataError(f"demo: expected a Demo, got {type(demo).__name__}")
        demo_names = _dim_names(demo.names, demo.n_dims, "demo")

    n_dims = run_list[0].x.shape[1] if run_list else 0
    series_runs = run_list[:max_series_runs]
    has_paths = n_dims in (2, 3)
    has_demo_path = demo is not None and demo.n_dims in (2, 3)
    has_3d = has_paths or has_demo_path or obst is not None or bool(pose_list)

    import rerun as rr

    blueprint = _blueprint([r.label for r in series_runs], demo is not None, has_3d)
    with atomic_output(path) as temp:
        rec = _open_stream(application_id, path, temp, blueprint)
        try:
            rec.send_recording_name(Path(path).name)
            _log_series(rec, series_runs, names, several=len(run_list) > 1)
            if demo is not None:
                _log_demo(rec, demo, demo_names, has_demo_path)
            if has_paths:
                _log_paths(rec, run_list, stacked, labels is not None, max_series_runs)
            if obst is not None:
                centers, radii = obst
                rec.log(
                    "/obstacles",
                    rr.Points3D(_as_xyz(centers), radii=radii, colors=_OBSTACLE_COLOR),
                    static=True,
                    strict=True,
                )
            for k, (t, xyz, xyzw) in enumerate(pose_list):
                _log_pose(rec, k, t, xyz, xyzw)
            if len(run_list) > len(series_runs):
                rec.send_columns(
                    "/log",
                    indexes=[rr.TimeColumn("time", duration=[0.0])],
                    columns=rr.TextLog.columns(
                        text=[
                            f"time series for the first {len(series_runs)} of "
                            f"{len(run_list)} runs; paths for all"
                        ],
                        level=["INFO"],
                    ),
                    strict=True,
                )
            rec.flush()
        finally:
            rec.disconnect()  # drops the file sink, which writes the footer (manifest)
        _check_complete(temp, path)


def _check_complete(temp: Path, path: str | os.PathLike[str]) -> None:
    """Refuse to publish a file whose footer Rerun's reader cannot find (a few ms)."""
    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            RrdReader(temp).store()
    except (RuntimeError, ValueError, OSError) as exc:
        raise DmpctlError(f"{path}: Rerun wrote an incomplete file ({exc})") from None


def _log_series(
    rec: rr.RecordingStream, runs: list[_Run], names: tuple[str, ...], several: bool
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
    runs: list[_Run],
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


def read_rrd_summary(path: str | os.PathLike[str]) -> dict[str, int]:
    """Entity path -> number of rows of a Rerun recording file, read with Rerun's reader.

    Uses :class:`rerun.chunk.RrdReader` on the file's first recording. The count of
    an entity with temporal data is its number of distinct time points (on the
    timeline with the most); an entity with static data only counts 1. Internal
    entities (``/__properties``) are left out. Entity paths are as Rerun spells
    them (escaped parts keep their backslashes).

    Parameters
    ----------
    path : str or path-like
        An ``.rrd`` file.

    Returns
    -------
    dict of str to int
        Sorted by entity path.

    Raises
    ------
    DataError
        The file is missing, empty, truncated or not an RRD file (one without its
        footer, i.e. not completely written, included), holds no recording, or the
        recording holds no data.
    """
    from rerun.chunk import RrdReader

    if not Path(path).is_file():
        raise DataError(f"{path}: file does not exist")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer" is a warning here; store() raises
            reader = RrdReader(path)
            recordings = reader.recordings()
            if not recordings:
                raise DataError(f"{path}: holds no Rerun recording")
            chunks = list(reader.store(store=recordings[0]).stream())
    except DataError:
        raise
    except (RuntimeError, ValueError, OSError) as exc:
        raise DataError(f"{path}: not a complete Rerun recording ({exc})") from None
    static: set[str] = set()
    times: dict[str, dict[str, set[int]]] = {}
    for chunk in chunks:
        entity = chunk.entity_path
        if entity.startswith("/__") or chunk.is_empty:
            continue
        if chunk.is_static:
            static.add(entity)
            continue
        batch = chunk.to_record_batch()
        per_timeline = times.setdefault(entity, {})
        for timeline in chunk.timeline_names:
            values = batch.column(timeline).cast("int64").to_numpy(zero_copy_only=False)
            per_timeline.setdefault(timeline, set()).update(values.tolist())
    summary = {e: max((len(v) for v in tl.values()), default=0) for e, tl in times.items()}
    for entity in static:
        summary.setdefault(entity, 1)
    if not summary:
        raise DataError(f"{path}: the recording holds no data")
    return dict(sorted(summary.items()))
