"""A failed command leaves no output, so make runs the rule again (tested with make)."""

import shutil
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs make")

MAKEFILE = """\
slow.csv:
\t{python} -m dmpctl.cli.main rollout arm_reach --library {lib} --max-vel 0.1 -o slow.csv

fast.csv:
\t{python} -m dmpctl.cli.main rollout arm_reach --library {lib} -o fast.csv
"""


def make(folder, target):
    return subprocess.run(["make", target], cwd=folder, capture_output=True, text=True)


def test_a_broken_limit_fails_every_time(built_library, tmp_path):
    (tmp_path / "Makefile").write_text(MAKEFILE.format(python=sys.executable, lib=built_library))
    for _ in range(2):
        r = make(tmp_path, "slow.csv")
        assert r.returncode != 0
        assert "breaks a limit" in r.stderr
        assert "up to date" not in r.stdout
        assert not (tmp_path / "slow.csv").exists()
    assert make(tmp_path, "fast.csv").returncode == 0
    assert "up to date" in make(tmp_path, "fast.csv").stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Makefile", "fast.csv"]
