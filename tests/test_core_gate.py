"""The gated forcing term (mapping version 2) and the ungated form it replaced (version 1)."""

import importlib.util
import json
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data"


def _fixtures():
    spec = importlib.util.spec_from_file_location("make_v1_fixtures", DATA / "make_v1_fixtures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_version_1_primitives_roll_out_bit_for_bit_as_before():
    fx = _fixtures()
    want = json.loads((DATA / "v1_rollouts.json").read_text())
    got = {k: fx.digest(v) for k, v in fx.rollouts().items()}
    assert sorted(got) == sorted(want)
    for key in want:
        assert got[key] == want[key], key
