"""The committed library/primitives.h5 is exactly what `make library` builds from sample_data/."""

import math
import shutil
import subprocess

import numpy as np
import pytest
from cli_helpers import REPO

from dmpctl.storage import Library


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_shipped_library_matches_a_rebuild(tmp_path):
    out = tmp_path / "primitives.h5"
    p = subprocess.run(
        ["make", "-s", "-B", "library", f"LIB={out}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
    )
    assert p.returncode == 0, p.stderr
    shipped = Library(REPO / "library" / "primitives.h5")
    rebuilt = Library(out)
    assert shipped.names() == rebuilt.names()
    assert len(shipped.names()) >= 10
    for ns in ("primitives", "tasks"):
        assert shipped.names(namespace=ns) == rebuilt.names(namespace=ns)
        for name in shipped.names(namespace=ns):
            a, b = shipped.get(name, namespace=ns), rebuilt.get(name, namespace=ns)
            assert_same(a, b, f"{ns}/{name} differs from a rebuild: run `make library`")


def assert_same(a, b, message):
    """Equal records; floats may differ in the last bits (BLAS builds round differently)."""
    assert a.kind == b.kind, message
    assert sorted(a.data) == sorted(b.data), message
    for key in a.data:
        x, y = a.data[key], b.data[key]
        if isinstance(x, np.ndarray):
            assert x.shape == y.shape and x.dtype == y.dtype, message
            scale = max(1.0, float(np.nanmax(np.abs(x), initial=0)))
            np.testing.assert_allclose(
                x, y, rtol=1e-9, atol=1e-12 * scale, equal_nan=True, err_msg=message
            )
        elif isinstance(x, float):
            same_nan = math.isnan(x) and math.isnan(y)
            assert same_nan or math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-15), message
        else:
            assert x == y, message
    assert a.meta.get("provenance") == b.meta.get("provenance"), message
    assert a.meta.get("tags") == b.meta.get("tags"), message
    fa, fb = a.meta.get("fit") or {}, b.meta.get("fit") or {}
    assert sorted(fa) == sorted(fb), message
    for key in fa:
        assert math.isclose(fa[key], fb[key], rel_tol=1e-6, abs_tol=1e-12), message
