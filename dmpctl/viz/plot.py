"""Static plots of a rollout: one subplot per dimension, position against time.

:mod:`matplotlib` is imported inside :func:`plot_rollout` only. The figure is drawn
with matplotlib's object-oriented API (``matplotlib.figure.Figure``, rendered by the
Agg backend for PNG and by the SVG/PDF backends for those formats), never with
``pyplot``: no window, no display needed, and the process-wide backend of a program
embedding dmpctl is left alone.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.core.trajectory import Trajectory
from dmpctl.errors import DataError, UsageError
from dmpctl.viz.files import atomic_output

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["FORMATS", "figure_size", "grid_shape", "plot_rollout"]

#: File extensions (lower case) and the format they select; anything else is an error.
FORMATS = {"": "png", ".png": "png", ".svg": "svg", ".pdf": "pdf"}
DPI = 100
SUBPLOT_WIDTH = 6.4  # inches per grid column
SUBPLOT_HEIGHT = 2.0  # inches per grid row
TITLE_HEIGHT = 0.6  # inches added for the title and the time axis label
MAX_WIDTH, MAX_HEIGHT = 25.6, 40.0  # inches; larger grids shrink their subplots

_ROLLOUT_COLOR = "tab:blue"
_DEMO_COLOR = "0.45"


def grid_shape(n_dims: int) -> tuple[int, int]:
    """(rows, columns) of the subplot grid for ``n_dims`` dimensions.

    One column up to 4 dimensions, two up to 8, three up to 12, then a near-square
    grid (``ceil(sqrt(n_dims))`` columns).
    """
    if n_dims < 1:
        raise DataError(f"cannot plot {n_dims} dimensions")
    if n_dims <= 4:
        cols = 1
    elif n_dims <= 8:
        cols = 2
    elif n_dims <= 12:
        cols = 3
    else:
        cols = math.ceil(math.sqrt(n_dims))
    return math.ceil(n_dims / cols), cols


def figure_size(n_dims: int) -> tuple[float, float]:
    """Figure (width, height) in inches for ``n_dims`` dimensions (at :data:`DPI`)."""
    rows, cols = grid_shape(n_dims)
    width = min(SUBPLOT_WIDTH * cols, MAX_WIDTH)
    height = min(SUBPLOT_HEIGHT * rows + TITLE_HEIGHT, MAX_HEIGHT)
    return width, height


def _demo_label(n: int) -> str:
    return "demo" if n == 1 else f"demos ({n})"


def _demo_columns(traj_names: tuple[str, ...], demo: Demo, n_dims: int) -> list[int]:
    """Which demo column goes under each rollout dimension: by name, else by position."""
    if demo.n_dims != n_dims:
        raise DataError(
            f"{demo.source + ': ' if demo.source else ''}demo has {demo.n_dims} dimensions, "
            f"the rollout {n_dims}"
        )
    if traj_names and all(n in demo.names for n in traj_names):
        return [demo.names.index(n) for n in traj_names]
    return list(range(n_dims))


def plot_rollout(
    path: str | os.PathLike[str],
    traj: Trajectory,
    demo: Demo | Sequence[Demo] | None = None,
    title: str = "",
) -> None:
    """Plot each dimension's position against time, the demos underneath.

    A demo is drawn as a wide, light band beneath the thin rollout, so both stay
    visible where the rollout reproduces it almost exactly.

    The grid is :func:`grid_shape`, the size :func:`figure_size` at :data:`DPI`
    dots per inch (a 2-D rollout as PNG is 640 x 460 pixels). The demo's time is
    shifted to start at 0, as the rollout's does. The file is written to a temp file
    beside ``path`` and renamed over it.

    Parameters
    ----------
    path : str or path-like
        Output file; the extension selects the format: ``.png`` (also when there is
        no extension), ``.svg`` or ``.pdf``. Its folder must exist.
    traj : Trajectory
        The rollout; its ``names`` label the subplots (default ``y0``, ``y1``, ...).
    demo : Demo or sequence of Demo, optional
        Drawn under the rollout; each matched to the rollout's dimensions by name
        when all names match, else by position. The first one's units label the y axes.
    title : str
        Figure title.

    Raises
    ------
    DataError
        ``"<path>: folder does not exist"``; shapes that do not fit; a demo with a
        different number of dimensions.
    UsageError
        An extension other than ``.png``, ``.svg`` or ``.pdf``.
    """
    suffix = Path(path).suffix.lower()
    fmt = FORMATS.get(suffix)
    if fmt is None:
        raise UsageError(f"{path}: cannot plot to {suffix!r} files (use .png, .svg or .pdf)")
    t = np.asarray(traj.t, dtype=np.float64)
    x = np.asarray(traj.x, dtype=np.float64)
    if t.ndim != 1 or x.ndim != 2 or x.shape[0] != t.shape[0] or x.shape[1] == 0:
        raise DataError(f"rollout: x has shape {x.shape} for t of shape {t.shape}")
    n_dims = x.shape[1]
    names = tuple(str(n) for n in traj.names) or tuple(f"y{i}" for i in range(n_dims))
    if len(names) != n_dims:
        raise DataError(f"rollout: {len(names)} names for {n_dims} dimensions")
    demos = [] if demo is None else [demo] if isinstance(demo, Demo) else list(demo)
    drawn = [(d, _demo_columns(tuple(traj.names), d, n_dims)) for d in demos]
    fig = _figure(t, x, names, drawn, title)
    with atomic_output(path) as temp, open(temp, "wb") as f:
        fig.savefig(f, format=fmt, dpi=DPI)


def _figure(
    t: np.ndarray,
    x: np.ndarray,
    names: tuple[str, ...],
    demos: list[tuple[Demo, list[int]]],
    title: str,
) -> Figure:
    """The grid of subplots: rollout ``x`` (n, d) against ``t`` (n,), the demos underneath.

    ``demos``: each demo with the column drawn under each rollout dimension.
    """
    from matplotlib.figure import Figure

    n_dims = x.shape[1]
    rows, cols = grid_shape(n_dims)
    fig = Figure(figsize=figure_size(n_dims), dpi=DPI, layout="constrained")
    axes = fig.subplots(rows, cols, sharex=True, squeeze=False).ravel()
    for j in range(n_dims):
        ax = axes[j]
        for k, (demo, cols_of) in enumerate(demos):
            ax.plot(
                demo.t - demo.t[0],
                demo.y[:, cols_of[j]],
                color=_DEMO_COLOR,
                alpha=0.45,
                linewidth=4.0,
                solid_capstyle="round",
                label=_demo_label(len(demos)) if k == 0 else None,
                zorder=1,
            )
        ax.plot(t, x[:, j], color=_ROLLOUT_COLOR, linewidth=1.2, label="rollout", zorder=2)
        unit = demos[0][0].units[demos[0][1][j]] if demos else ""
        ax.set_ylabel(f"{names[j]} [{unit}]" if unit else names[j])
        ax.grid(True, alpha=0.3)
    for ax in axes[n_dims:]:
        ax.set_visible(False)
    # the bottom subplot of every column gets the time label
    for col in range(cols):
        last = max(j for j in range(n_dims) if j % cols == col) if col < n_dims else None
        if last is not None:
            axes[last].set_xlabel("time [s]")
            axes[last].xaxis.set_tick_params(labelbottom=True)
    if demos:
        axes[0].legend(loc="best", fontsize="small")
    if title:
        fig.suptitle(title)
    return fig
