"""The Cartesian kind's rollout parameters (stdlib only: the command line reads them)."""

from dmpctl.core.options import RolloutOption

ROLLOUT_OPTIONS = (
    RolloutOption("start_quat", "quaternion", "start orientation"),
    RolloutOption("goal_quat", "quaternion", "goal orientation"),
)
