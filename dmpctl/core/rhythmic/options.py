"""The rhythmic kind's rollout parameters (stdlib only: the command line reads them)."""

from dmpctl.core.options import RolloutOption

ROLLOUT_OPTIONS = (
    RolloutOption("cycles", "float", "number of cycles to roll out"),
    RolloutOption("amplitude", "floats", "factor on the amplitude, one value or one per dimension"),
    RolloutOption("anchor", "vector", "centre of the oscillation (its goal)"),
    RolloutOption("period", "float", "period in seconds [default: learned]"),
)
