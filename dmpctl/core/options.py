"""Kind-specific rollout parameters as the command line and task files offer them.

Stdlib only: the command line builds its options from these without importing
the numerical code (``--help`` stays fast). Each kind lists its own in its
package's ``options`` module.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The types a rollout option can have.
OPTION_TYPES = ("float", "floats", "vector", "quaternion", "choice", "query")


@dataclass(frozen=True)
class RolloutOption:
    """A kind-specific rollout parameter (a key of ``RolloutRequest.options``).

    ``type`` is one of ``float`` (a number), ``floats`` (one value or one per
    point dimension), ``vector`` (a point, like a goal), ``quaternion``
    (w, x, y, z), ``choice`` (one of the strings ``choices``) or ``query`` (a task
    query: values in the primitive's ``query_names``, defaults its ``query``).
    ``help`` says what it does, without option syntax.
    """

    name: str
    type: str
    help: str
    choices: tuple[str, ...] = ()
