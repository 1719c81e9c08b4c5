"""The Cartesian kind's rollout parameters (stdlib only: the command line reads them)."""

from dmpctl.core.options import RolloutOption

ROLLOUT_OPTIONS = (
    RolloutOption("start_quat", "quaternion", "start orientation"),
    RolloutOption("goal_quat", "quaternion", "goal orientation"),
    RolloutOption(
        "orientation",
        "choice",
        "how a new orientation is reached: relative (the demonstrated turn rotated and scaled "
        "onto the new one; the default) or absolute (the forcing term as learned)",
        ("relative", "absolute"),
    ),
)
