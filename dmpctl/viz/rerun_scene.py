"""What a Rerun recording shows, checked: runs, a demo, obstacles and poses.

:func:`check_scene` validates the arguments of :func:`dmpctl.viz.rerun_log.write_rrd`
and normalizes them into a :class:`Scene` (float64 arrays, dimension names, run
labels, unit quaternions in Rerun's x, y, z, w order); :mod:`dmpctl.viz.rerun_entities`
logs a scene. Every error is a :class:`~dmpctl.errors.DataError` naming what is wrong.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.core.trajectory import BatchTrajectory, Trajectory
from dmpctl.errors import DataError

__all__ = ["Run", "Scene", "check_scene"]

# One run before labelling: t (n,), x, v, a (n, d).
_Items = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True, slots=True)
class Run:
    """One rollout, normalized: ``t`` (n,), ``x``, ``v``, ``a`` (n, d), float64."""

    label: str
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray


@dataclass(frozen=True)
class Scene:
    """The checked content of one recording.

    Attributes
    ----------
    runs : tuple of Run
        The rollouts, all with ``d`` dimensions (may be empty when there is a demo).
    names : tuple of str
        The ``d`` dimension names of the runs (``()`` without runs).
    stacked : array, shape (R, n, d), or None
        The positions of all runs in one array when all have ``n`` steps.
    labelled : bool
        Whether the caller named the runs (their labels then go on the path strips).
    demo : Demo or None
        The demonstration.
    demo_names : tuple of str
        The demo's dimension names (``()`` without a demo).
    obstacles : (centers (k, 2|3), radii (k,) or None) or None
        Obstacle spheres.
    poses : tuple of (t (n,), xyz (n, 3), quaternion x, y, z, w (n, 4))
        Pose trajectories, each on the time grid of its run.
    """

    runs: tuple[Run, ...]
    names: tuple[str, ...]
    stacked: np.ndarray | None
    labelled: bool
    demo: Demo | None
    demo_names: tuple[str, ...]
    obstacles: tuple[np.ndarray, np.ndarray | None] | None
    poses: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]

    @property
    def has_paths(self) -> bool:
        """Runs are drawn as 3-D paths when they are 2-D or 3-D."""
        return bool(self.runs) and self.runs[0].x.shape[1] in (2, 3)

    @property
    def has_demo_path(self) -> bool:
        """The demo is drawn as a 3-D path when it is 2-D or 3-D."""
        return self.demo is not None and self.demo.n_dims in (2, 3)

    @property
    def has_3d(self) -> bool:
        """Anything to show in the 3-D view."""
        return (
            self.has_paths or self.has_demo_path or self.obstacles is not None or bool(self.poses)
        )


def check_scene(
    path: str | os.PathLike[str],
    runs: Sequence[Trajectory] | Trajectory | BatchTrajectory,
    *,
    demo: Demo | None,
    obstacles: np.ndarray | None,
    obstacle_radii: np.ndarray | None,
    poses: Sequence[tuple[np.ndarray, np.ndarray]] | None,
    labels: Sequence[str] | None,
) -> Scene:
    """The arguments of :func:`~dmpctl.viz.rerun_log.write_rrd` as a :class:`Scene`.

    ``path`` only names the file in the "nothing to write" message.

    Raises
    ------
    DataError
        Inconsistent shapes, names or labels; non-finite values; no runs and no demo.
    """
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
    return Scene(
        runs=tuple(run_list),
        names=names,
        stacked=stacked,
        labelled=labels is not None,
        demo=demo,
        demo_names=demo_names,
        obstacles=obst,
        poses=tuple(pose_list),
    )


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


def _check_traj(what: str, t: np.ndarray, x: np.ndarray, v: np.ndarray, a: np.ndarray) -> _Items:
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


def _batch_items(
    batch: BatchTrajectory,
) -> tuple[list[_Items], int, Sequence[str], np.ndarray]:
    """The runs of a batch as views into its (R, n, d) arrays, n_dims, names, x."""
    x, v, a = (np.asarray(z, dtype=np.float64) for z in (batch.x, batch.v, batch.a))
    if x.ndim != 3 or v.shape != x.shape or a.shape != x.shape:
        raise DataError(
            f"batch: x, v, a have shapes {x.shape}, {v.shape}, {a.shape}, "
            "expected (n_runs, n_steps, n_dims)"
        )
    t = np.asarray(batch.t, dtype=np.float64)
    if t.ndim != 1 or t.shape[0] == 0 or t.shape[0] != x.shape[1]:
        raise DataError(f"batch: t has shape {t.shape} for x of shape {x.shape}")
    if not np.all(np.isfinite(t)):
        raise DataError("batch: t holds NaN or infinity")
    items = [(t, x[i], v[i], a[i]) for i in range(x.shape[0])]
    return items, x.shape[2], batch.names, x


def _list_items(
    runs: Sequence[Trajectory],
) -> tuple[list[_Items], int, Sequence[str], np.ndarray | None]:
    """Each run checked, n_dims, names (of run 0), and x as (R, n, d) if all have n steps."""
    items: list[_Items] = []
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
    return items, n_dims, names_src, stacked


def _run_labels(labels: Sequence[str] | None, n_runs: int) -> list[str]:
    if labels is None:
        return [str(i) for i in range(n_runs)]
    run_labels = [str(s) for s in labels]
    if len(run_labels) != n_runs:
        raise DataError(f"{len(run_labels)} labels for {n_runs} runs")
    if any(not s for s in run_labels):
        raise DataError("empty run label")
    if len(set(run_labels)) != len(run_labels):
        dup = next(s for s in run_labels if run_labels.count(s) > 1)
        raise DataError(f"duplicate run label {dup!r}")
    return run_labels


def _normalize_runs(
    runs: Sequence[Trajectory] | Trajectory | BatchTrajectory, labels: Sequence[str] | None
) -> tuple[list[Run], tuple[str, ...], np.ndarray | None]:
    """Runs as :class:`Run`, the dimension names, and x as (R, n, d) if all have n steps."""
    if isinstance(runs, Trajectory):
        runs = [runs]
    if isinstance(runs, BatchTrajectory):
        items, n_dims, names_src, stacked = _batch_items(runs)
    else:
        items, n_dims, names_src, stacked = _list_items(runs)
    names = _dim_names(names_src, n_dims, "rollouts") if items else ()
    run_labels = _run_labels(labels, len(items))
    out = [Run(lab, *it) for lab, it in zip(run_labels, items, strict=True)]
    return out, names, stacked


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
    poses: Sequence[tuple[np.ndarray, np.ndarray]] | None, runs: list[Run]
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
