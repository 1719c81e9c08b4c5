"""How well a primitive reproduces a demonstration: the errors every kind reports."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FitQuality:
    """Errors of the rollout at the demo's own start, goal, duration and grid.

    ``rmse`` over every sample and dimension, ``max_error`` the largest
    absolute deviation, ``final_error`` the largest deviation at the end.
    """

    rmse: float
    max_error: float
    final_error: float

    def to_dict(self) -> dict:
        return {"rmse": self.rmse, "max_error": self.max_error, "final_error": self.final_error}
