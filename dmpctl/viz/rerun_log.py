"""Rollouts, demonstrations, obstacles and poses as a Rerun recording file (``.rrd``).

:func:`write_rrd` checks its arguments (:func:`dmpctl.viz.rerun_scene.check_scene`),
logs them (:mod:`dmpctl.viz.rerun_entities`, which documents the entity layout) to a
file sink on a temp file, checks that Rerun finished the file, and renames it over the
destination (:func:`dmpctl.viz.files.atomic_output`); ``-`` streams it to stdout
instead. :func:`read_rrd_summary` reads a recording back with Rerun's own reader.

:mod:`rerun` is imported inside the functions only (importing it costs about 0.4 s),
so importing this module is free. Written for rerun-sdk 0.41 (``>=0.41,<0.42``).
"""

from __future__ import annotations

import os
import sys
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
from dmpctl.viz.files import atomic_output
from dmpctl.viz.rerun_entities import blueprint, log_scene, logged_note
from dmpctl.viz.rerun_scene import check_scene

if TYPE_CHECKING:
    import rerun as rr

__all__ = ["read_rrd_summary", "write_rrd"]

#: ``path`` for a recording streamed to standard output (``... --rrd - | rerun -``).
STDOUT = "-"

# os.environ is process-global: serialize our temporary removal of RERUN.
_ENV_LOCK = threading.Lock()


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
    robot: tuple[Any, Sequence[Any]] | None = None,
) -> str | None:
    """Write rollouts (and a demo, obstacles, poses) as a Rerun recording file.

    Returns what the recording leaves out of the runs, as a note (None: nothing),
    e.g. ``"time series for the first 20 of 1000 runs; paths for all"``.

    The entity layout is in :mod:`dmpctl.viz.rerun_entities`. The file is written to
    a temp file beside ``path``, flushed and closed by Rerun (``flush`` then
    ``disconnect``), checked, then renamed over ``path``; on any error ``path`` is
    left as it was.

    Parameters
    ----------
    path : str or path-like
        The ``.rrd`` file to write; its folder must exist. An existing file is replaced.
        ``-``: stream the recording to standard output (as ``rerun -`` reads it).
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
    robot : (Arm, runs), optional
        A robot (:class:`dmpctl.robot.arm.Arm`) moving along the first of ``runs``
        (each with ``t`` and joint positions ``x``), with every run's end-effector
        path (:mod:`dmpctl.robot.rerun_robot`).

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
    scene = check_scene(
        path,
        runs,
        demo=demo,
        obstacles=obstacles,
        obstacle_radii=obstacle_radii,
        poses=poses,
        labels=labels,
    )
    default_blueprint = blueprint(scene, max_series_runs, robot=robot is not None)
    if os.fspath(path) == STDOUT:
        rec = _open_stream(application_id, path, None, default_blueprint)
        _log(rec, "dmpctl", scene, max_series_runs, robot)
    else:
        with atomic_output(path) as temp:
            rec = _open_stream(application_id, path, temp, default_blueprint)
            _log(rec, Path(path).name, scene, max_series_runs, robot)
            _check_complete(temp, path)
    note = logged_note(scene, max_series_runs)
    if note is not None and robot is not None:  # the robot draws every end-effector path
        note = note.split(";")[0] + "; end-effector paths for all"
    return note


def _log(rec: rr.RecordingStream, name: str, scene: Any, max_series_runs: int, robot) -> None:
    try:
        rec.send_recording_name(name)
        log_scene(rec, scene, max_series_runs)
        if robot is not None:
            from dmpctl.robot.rerun_robot import log_robot

            log_robot(rec, *robot)
        rec.flush()
    finally:
        rec.disconnect()  # drops the sink, which writes the footer (manifest)


def _open_stream(
    application_id: str, path: str | os.PathLike[str], temp: Path | None, default_blueprint: Any
) -> rr.RecordingStream:
    """An enabled recording stream saving to ``temp`` (None: stdout), whatever ``RERUN`` says.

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
            if temp is None:
                sys.stdout.flush()  # Rerun writes to the file descriptor, after our text
                rec.stdout(default_blueprint=default_blueprint)
            else:
                rec.save(temp, default_blueprint=default_blueprint)
        finally:
            if saved is not None:
                os.environ["RERUN"] = saved
    return rec


def _check_complete(temp: Path, path: str | os.PathLike[str]) -> None:
    """Refuse to publish a file whose footer Rerun's reader cannot find (a few ms)."""
    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            RrdReader(temp).store()
    except (RuntimeError, ValueError, OSError) as exc:
        raise DmpctlError(f"{path}: Rerun wrote an incomplete file ({exc})") from None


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
