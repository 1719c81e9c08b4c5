"""The compiled kernels' cache: stale machine code is dropped when a source changes."""

from __future__ import annotations

import importlib.util
import sys

from dmpctl.core.coupling.kernels import flush_stale

MODULE = """
import numba

@numba.njit(cache=True)
def twice(x):
    return 2.0 * x
"""


def _load(path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module


def _hits(path) -> int:
    """Load the module at ``path`` afresh, call its kernel: 1 if it came from the cache."""
    mod = _load(path)
    assert mod.twice(1.5) == 3.0
    return sum(mod.twice.stats.cache_hits.values())


def test_a_changed_source_flushes_the_cached_kernels(tmp_path):
    src, dep = tmp_path / "jit_probe.py", tmp_path / "dependency.py"
    src.write_text(MODULE)
    dep.write_text("A = 1\n")
    try:
        assert _hits(src) == 0  # compiled and cached
        assert _hits(src) == 1  # loaded from the cache
        flush_stale(vars(_load(src)), (src, dep))  # no stamp yet: flushed once
        assert (tmp_path / "__pycache__" / "jit_probe.sources").exists()
        assert _hits(src) == 0
        flush_stale(vars(_load(src)), (src, dep))  # nothing changed: the cache stays
        assert _hits(src) == 1
        dep.write_text("A = 2\n")  # a file the kernel depends on changed
        flush_stale(vars(_load(src)), (src, dep))
        assert _hits(src) == 0
        assert _hits(src) == 1
    finally:
        sys.modules.pop("jit_probe", None)


def test_numba_is_imported_only_for_coupled_rollouts():
    """``import dmpctl``, the CLI's modules and rollouts without coupling terms leave numba
    out (it costs a fraction of a second to import); a rollout with an obstacle loads it.
    ``import dmpctl`` and the CLI's entry point load none of the heavy optional imports."""
    import subprocess

    code = """
import sys
import numpy as np
before = set(sys.modules)
import dmpctl, dmpctl.cli.main
heavy = "scipy sklearn pyarrow rerun numba dask pinocchio rosbags pytransform3d mcap pandas"
loaded = {m.split(".")[0] for m in set(sys.modules) - before}
print(sorted(loaded & set(heavy.split())) or "none")
from dmpctl.core.coupling.stepper import rollout_coupled
from dmpctl.core.coupling.avoidance import avoidance
t = np.linspace(0.0, 1.0, 200)
dmp = dmpctl.learn(dmpctl.Demo(t, np.stack([t, t * t], 1)), 10)
dmpctl.rollout(dmp)
rollout_coupled(dmp)
print("numba" in sys.modules)
rollout_coupled(dmp, couplings=[avoidance([[0.5, 0.3]], "park")])
print("numba" in sys.modules)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["none", "False", "True"]
