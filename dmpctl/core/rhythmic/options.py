"""The rhythmic kind's rollout parameters (stdlib only: the command line reads them)."""

from dmpctl.core.options import RolloutOption

ROLLOUT_OPTIONS = (
    RolloutOption("cycles", "float", "number of cycles to roll out [default: as demonstrated]"),
    RolloutOption(
        "amplitude",
        "floats",
        "factor on the learned amplitude, one value or one per dimension, >= 0 [default: 1]",
    ),
    RolloutOption("anchor", "vector", "centre of the oscillation (its goal)"),
    RolloutOption("period", "float", "period in seconds [default: learned]"),
)
