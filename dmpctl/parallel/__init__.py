"""Scale-out: runners for a job's tasks (here or on Dask) and ``learn --each`` on them."""

from dmpctl.parallel.each import EachResult, FileOutcome, failure_line, learn_each
from dmpctl.parallel.runners import (
    INSTALL_HINT,
    LOCAL_CLUSTER_CONFIG,
    RUNS_PER_TASK,
    ClusterSpec,
    DaskRunner,
    Runner,
    SerialRunner,
    open_runner,
    runs_per_task,
)

__all__ = [
    "INSTALL_HINT",
    "LOCAL_CLUSTER_CONFIG",
    "RUNS_PER_TASK",
    "ClusterSpec",
    "DaskRunner",
    "EachResult",
    "FileOutcome",
    "Runner",
    "SerialRunner",
    "failure_line",
    "learn_each",
    "open_runner",
    "runs_per_task",
]
