"""How tests/data/v1_rollouts.json and v2_rollouts.json were made (each run once, with the
code of its form).

``v1_pour.2.json`` and ``v1_ee_pose.json`` are ``dmpctl export`` of the shipped library's
primitives before the gated form (mapping version 1, commit 4b91c53); the rollouts of
:func:`rollouts` are stored as SHA-256 digests of their little-endian float64 bytes, so that
tests/test_core_gate.py can check that stored version-1 primitives roll out bit for bit
as they did. ``v2_*.json`` are the same exports of the shipped library in the gated form
of mapping version 2 (``linear_fast``, commit 88d0bc4, before the tail signals of version 3),
with the parameterized ``shelf_reach`` (its per-demonstration DMPs are version 2).

    PYTHONPATH=. python tests/data/make_v1_fixtures.py [VERSION]
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from dmpctl.catalog import primitive_from_record
from dmpctl.core.primitive import BatchRequest, RolloutRequest
from dmpctl.storage.jsonfmt import loads_entry

HERE = Path(__file__).resolve().parent
NAMES = {1: ("pour.2", "ee_pose"), 2: ("pour.2", "ee_pose", "shelf_reach")}


def load(name: str, version: int = 1):
    """The stored primitive ``name`` of the fixture of mapping ``version``."""
    _, record, _ = loads_entry((HERE / f"v{version}_{name}.json").read_text())
    return primitive_from_record(record)


def digest(a: np.ndarray) -> dict:
    return {
        "shape": list(a.shape),
        "sha256": hashlib.sha256(np.ascontiguousarray(a, dtype="<f8").tobytes()).hexdigest(),
    }


def rollouts(version: int = 1) -> dict[str, np.ndarray]:
    """Every array the fixture checks: single rollouts (at the goal, moved, past T), a batch."""
    out = {}
    for name in NAMES[version]:
        p = load(name, version)
        T = p.duration
        reqs = {
            "default": RolloutRequest(),
            "after": RolloutRequest(goal=p.goal + 0.1, t_end=3 * T, dt=T / 200),
        }
        if p.kind == "cartesian":
            q = np.array([0.9, 0.1, -0.3, 0.2])
            reqs["quat"] = RolloutRequest(options={"goal_quat": q / np.linalg.norm(q)}, t_end=2 * T)
        for key, req in reqs.items():
            tr = p.rollout(req).traj
            for f in ("t", "x", "v", "a"):
                out[f"{name}/{key}/{f}"] = getattr(tr, f)
        goals = p.goal[None] + np.array([[0.0], [0.05], [-0.1]])
        b = p.rollout_batch(BatchRequest(goals=goals)).traj
        for f in ("x", "v", "a"):
            out[f"{name}/batch/{f}"] = getattr(b, f)
    return out


if __name__ == "__main__":
    import sys

    version = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    table = {k: digest(v) for k, v in sorted(rollouts(version).items())}
    (HERE / f"v{version}_rollouts.json").write_text(json.dumps(table, indent=1) + "\n")
