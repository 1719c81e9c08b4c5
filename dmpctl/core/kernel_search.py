"""Choosing the number of kernels: the fewest that reproduce the demonstrations within a tolerance."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.core.primitive import DMP


def pooled_rmse(dmp: DMP, demos: Sequence[Demo]) -> float:
    """Reproduction RMSE over every sample and dimension of every demonstration.

    ``sqrt(sum_k n_k rmse_k^2 / sum_k n_k)`` with ``rmse_k`` of
    :func:`dmpctl.core.quality.reproduction_error` on demonstration k (n_k samples): the
    RMSE ``dmpctl learn`` reports for a primitive learned from several demonstrations.
    """
    from dmpctl.core.quality import reproduction_error

    n = np.array([d.n_steps for d in demos], dtype=float)
    rmse = np.array([reproduction_error(dmp, d).rmse for d in demos])
    return float(np.sqrt(np.sum(n * rmse * rmse) / n.sum()))
