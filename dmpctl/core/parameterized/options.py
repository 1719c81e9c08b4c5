"""The parameterized kind's rollout parameters (stdlib only: the command line reads them)."""

from dmpctl.core.options import RolloutOption

ROLLOUT_OPTIONS = (
    RolloutOption(
        "query",
        "query",
        "the task parameters to generalize to (values in query order, or name=value; "
        "default: the goal's query dimensions, else the middle of the demonstrated queries)",
    ),
)
