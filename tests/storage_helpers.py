"""Sample records for the storage tests (test support: not part of the package)."""

from __future__ import annotations

from dmpctl.storage.record import Record


def sample_record(seed: int = 0, n_kernels: int = 50, n_dims: int = 7) -> Record:
    """A discrete-DMP-shaped record with random weights, as the core would store it.

    Parameters
    ----------
    seed : int
        Seed of the random weights, start and goal.
    n_kernels, n_dims : int
        Shape of the weight matrix ``(n_kernels, n_dims)``.
    """
    import numpy as np

    rng = np.random.default_rng(seed)
    data = {
        "formulation": "pastor",
        "weights": rng.normal(size=(n_kernels, n_dims)),
        "centers": np.exp(-np.linspace(0.0, 1.0, n_kernels) * 14.0 / 3.0),
        "widths": rng.uniform(1.0, 100.0, size=n_kernels),
        "K": 156.25,
        "D": 25.0,
        "alpha": 14.0,
        "x0": rng.normal(size=n_dims),
        "goal": rng.normal(size=n_dims),
        "tau": 2.0,
        "dt": 0.002,
        "names": tuple(f"j{i + 1}" for i in range(n_dims)),
        "units": ("rad",) * n_dims,
        "placement": "time",
        "regression": "ridge",
    }
    meta = {
        "provenance": {
            "sources": [{"path": f"demo_{seed}.csv", "sha256": f"{seed:064x}"}],
            "columns": [f"j{i + 1}" for i in range(n_dims)],
            "options": {"n_kernels": n_kernels, "regression": "ridge"},
            "dmpctl_version": "0.1.0",
        },
        "created": "2026-01-01T00:00:00Z",
        "fit": {"rmse": 0.001 * (seed % 97), "max_error": 0.003 * (seed % 89)},
        "tags": ["sample", f"seed{seed % 10}"],
    }
    return Record("discrete", data, meta)
