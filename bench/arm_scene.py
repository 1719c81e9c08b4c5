"""The "Done when" scene of issue 16 on the shipped Panda, run through the command line.

A joint-space reach (``arm_reach`` to GOAL) whose elbow passes through a sphere, rolled
out without and with ``--obstacle``; then the same scene through a Cartesian primitive
learned from that reach's tool path (``--ee-csv``), executed by the joints (inverse
kinematics from the reach's start). Prints the commands and a table of what their
``--json`` says (the unperturbed runs' clearance computed from their joints with
:class:`dmpctl.robot.avoid.ArmAvoidance`); ``--docs`` also writes both into
docs/arm-avoidance.md between ``<!-- arm-scene:begin -->`` and ``<!-- arm-scene:end -->``.

Usage: ``python bench/arm_scene.py [--docs]`` (about half a minute).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

GOAL = "0.044,-1.173,-0.097,-2.801,0.394,1.254,1.052"
START = "0,-0.785,0,-2.356,0,1.571,0.785"
SPHERE = "-0.155,-0.215,0.557,r=0.04"
SCENE = f"--obstacle={SPHERE} --margin 0.06"
JOINTS = [f"panda_joint{i}" for i in range(1, 8)]

COMMANDS = [
    f"dmpctl rollout arm_reach --robot panda --goal {GOAL} --json -o bare.csv --ee-csv tool.csv",
    f"dmpctl rollout arm_reach --robot panda --goal {GOAL} {SCENE} --json --rrd reach.rrd "
    "-o reach.csv",
    "dmpctl learn tool.csv --name tool_reach",
    f"dmpctl rollout tool_reach --robot panda --start-joints {START} --json -o ik_bare.csv",
    f"dmpctl rollout tool_reach --robot panda --start-joints {START} {SCENE} --json "
    "--rrd tool_reach.rrd -o ik.csv",
]


def dmpctl(args: list[str], cwd: str, library: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "dmpctl.cli.main", *args, "--library", library]
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)}: exit {done.returncode}: {done.stderr}")
    return done.stdout


def clearance(csv: str) -> tuple[float, str]:
    """The links' clearance to the sphere of the joints in ``csv`` (and the link)."""
    import pandas as pd

    from dmpctl.core.coupling.obstacles import Obstacles
    from dmpctl.robot.arm import arm_for
    from dmpctl.robot.avoid import ArmAvoidance
    from dmpctl.robot.model import load_robot

    q = pd.read_csv(csv)[JOINTS].to_numpy()
    c = np.array([float(v) for v in SPHERE.split(",r=")[0].split(",")])
    sphere = Obstacles(c[None], np.array([float(SPHERE.split("r=")[1])]))
    avoid = ArmAvoidance(arm_for(load_robot("panda"), JOINTS), sphere)
    m, links, _ = avoid.link_clearance(q[None])
    return float(m[0]), links[0]


def table(rows: list[tuple]) -> str:
    head = (
        "| run | link clearance (m) | nearest link | tool's deviation (m) | IK error (m / rad) "
        "| within limits |\n|---|---|---|---|---|---|\n"
    )
    return head + "".join("| " + " | ".join(map(str, r)) + " |\n" for r in rows)


def measure() -> str:
    with tempfile.TemporaryDirectory() as tmp:
        lib = os.path.join(tmp, "scene.h5")
        shutil.copy(ROOT / "library" / "primitives.h5", lib)
        out = [dmpctl(c.split()[1:], tmp, lib) for c in COMMANDS]
        plain, reach, ik_bare, ik = (json.loads(out[i]) for i in (0, 1, 3, 4))
        bare = clearance(os.path.join(tmp, "bare.csv"))
        free = clearance(os.path.join(tmp, "ik_bare.csv"))

    def ik_error(s: dict) -> str:
        e = s["ik_error"]
        return f"{e['ik_max_position_error']:.2g} / {e['ik_max_rotation_error']:.2g}"

    rows = [
        (
            "joint-space, no obstacle",
            f"{bare[0]:.4f}",
            bare[1],
            "(the reference)",
            "-",
            str(plain["within_limits"]).lower(),
        ),  # fmt: skip
        (
            "joint-space, `--obstacle`",
            f"{reach['link_clearance']['min']:.4f}",
            reach["link_clearance"]["link"],
            f"{reach['ee_deviation']:.2g}",
            "-",
            str(reach["within_limits"]).lower(),
        ),
        (
            "Cartesian by IK, no obstacle",
            f"{free[0]:.4f}",
            free[1],
            "-",
            ik_error(ik_bare),
            str(ik_bare["within_limits"]).lower(),
        ),  # fmt: skip
        (
            "Cartesian by IK, `--obstacle`",
            f"{ik['link_clearance']['min']:.4f}",
            ik["link_clearance"]["link"],
            "-",
            ik_error(ik),
            str(ik["within_limits"]).lower(),
        ),
    ]
    commands = "```\ncp library/primitives.h5 scene.h5  # each command with --library scene.h5\n"
    commands += "\n".join(COMMANDS) + "\n```\n\n"
    return commands + table(rows)


def write_docs(text: str) -> None:
    doc = ROOT / "docs" / "arm-avoidance.md"
    begin, end = "<!-- arm-scene:begin -->", "<!-- arm-scene:end -->"
    body = doc.read_text()
    head, rest = body.split(begin, 1)
    doc.write_text(head + begin + "\n" + text + end + rest.split(end, 1)[1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--docs", action="store_true", help="also write docs/arm-avoidance.md")
    args = ap.parse_args()
    text = measure()
    print(text, end="")
    if args.docs:
        write_docs(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
