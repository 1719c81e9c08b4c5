"""GoalGrid: the goals of --goal-grid built by the task, bit for bit those of the full grid."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from dmpctl.jobs.grid import GoalGrid, materialized


def full_grid(base, axes, repeat=1):
    """The grid as numpy's meshgrid gives it (the construction the tasks replace)."""
    mesh = np.meshgrid(*[np.linspace(lo, hi, n) for _, lo, hi, n in axes], indexing="ij")
    goals = np.tile(base, (mesh[0].size, 1))
    for (dim, *_), m in zip(axes, mesh, strict=True):
        goals[:, dim] = m.ravel()
    return np.tile(goals, (repeat, 1))


BASE = np.array([0.1, -0.2, 0.3, 0.7, 1e-3, -5.0, 2.0])
AXES = ((3, -0.5, 0.5, 37), (0, -1.0, 2.0, 11), (6, 0.25, 0.75, 3))


def test_rows_equal_the_meshgrid_bit_for_bit():
    grid = GoalGrid(BASE, AXES)
    assert grid.shape == (37 * 11 * 3, 7) and len(grid) == 1221
    assert np.array_equal(np.asarray(grid), full_grid(BASE, AXES))


def test_parts_and_durations_blocks():
    grid = GoalGrid(BASE, AXES).tiled(4)  # one block per duration, as np.tile
    full = full_grid(BASE, AXES, 4)
    assert grid.shape == full.shape
    for lo, hi in [(0, 1), (1000, 1500), (1220, 1222), (4000, 4884), (4884, 5000)]:
        part = grid[lo:hi]
        assert part.shape == full[lo:hi].shape
        assert np.array_equal(np.asarray(part), full[lo:hi]), (lo, hi)
    assert np.array_equal(np.asarray(grid[100:900][50:60]), full[150:160])


def test_a_part_is_small_to_send():
    grid = GoalGrid(BASE, ((0, -0.5, 0.5, 1000), (1, -0.5, 0.5, 1000)))
    part = grid[500_000:516_384]
    assert len(pickle.dumps(part)) < 1000  # the 16,384 goals' 917 KB are built by the task
    assert np.array_equal(materialized(part), np.asarray(part))


def test_only_ranges_of_rows():
    grid = GoalGrid(BASE, AXES)
    with pytest.raises(TypeError, match="sliced by a range of rows"):
        grid[np.array([1, 2])]
    with pytest.raises(TypeError, match="sliced by a range of rows"):
        grid[::2]
    with pytest.raises(ValueError, match="only a whole grid is tiled"):
        grid[1:5].tiled(2)
