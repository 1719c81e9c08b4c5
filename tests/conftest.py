import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from cli_helpers import SAMPLES, run  # noqa: E402


@pytest.fixture(scope="session")
def built_library(tmp_path_factory):
    """A library learned from the sample data once per session (do not modify it)."""
    lib = tmp_path_factory.mktemp("lib") / "primitives.h5"
    r = run("learn", "--library", lib, SAMPLES / "arm_reach_place.mcap", "--name", "arm_reach")
    assert r.exit_code == 0, r.stderr
    strokes = sorted((SAMPLES / "strokes").glob("s_*.csv"))
    r = run("learn", "--library", lib, "--each", *strokes, "--tag", "strokes")
    assert r.exit_code == 0, r.stderr
    return lib


@pytest.fixture
def library(built_library, tmp_path):
    """A private copy of the built library, free to modify."""
    import shutil

    dst = tmp_path / "lib.h5"
    shutil.copy(built_library, dst)
    return dst
