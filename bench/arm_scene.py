"""The "Done when" scene of issue 16 on the shipped Panda, run through the command line.

A joint-space reach (``arm_reach`` to GOAL) whose elbow passes through a sphere, rolled
out without and with ``--obstacle``; then the same scene through a Cartesian primitive
learned from that reach's tool path (``--ee-csv``), executed by the joints (inverse
kinematics from the reach's start). The inverse kinematics keeps its elbow far from
that sphere, so the Cartesian scene has a second one, IK_SPHERE, on its elbow's path
(panda_link3, 33 cm from the tool's path; the joint-space reach crosses it too). Prints
the commands and a table of what their ``--json`` says (the unperturbed runs' clearance
computed from their joints with :class:`dmpctl.robot.avoid.ArmAvoidance`); ``--docs``
also writes both into docs/arm-avoidance.md between ``<!-- arm-scene:begin -->`` and
``<!-- arm-scene:end -->``.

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
IK_SPHERE = "-0.267,-0.053,0.499,r=0.04"
SCENE = f"--obstacle={SPHERE} --margin 0.06"
#: The IK's start is close to IK_SPHERE (ik_sphere_facts): a margin below that leaves it alone.
IK_SCENE = f"--obstacle={SPHERE} --obstacle={IK_SPHERE} --margin 0.04"
JOINTS = [f"panda_joint{i}" for i in range(1, 8)]

COMMANDS = [
    f"dmpctl rollout arm_reach --robot panda --goal {GOAL} --json -o bare.csv --ee-csv tool.csv",
    f"dmpctl rollout arm_reach --robot panda --goal {GOAL} {SCENE} --json --rrd reach.rrd "
    "-o reach.csv",
    "dmpctl learn tool.csv --name tool_reach",
    f"dmpctl rollout tool_reach --robot panda --start-joints {START} --json -o ik_bare.csv",
    f"dmpctl rollout tool_reach --robot panda --start-joints {START} {IK_SCENE} --json "
    "--rrd tool_reach.rrd -o ik.csv",
]


def dmpctl(args: list[str], cwd: str, library: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "dmpctl.cli.main", *args, "--library", library]
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)}: exit {done.returncode}: {done.stderr}")
    return done.stdout


def _avoidance(spheres: tuple[str, ...]):
    from dmpctl.core.coupling.obstacles import Obstacles
    from dmpctl.robot.arm import arm_for
    from dmpctl.robot.avoid import ArmAvoidance
    from dmpctl.robot.model import load_robot

    c = np.array([[float(v) for v in s.split(",r=")[0].split(",")] for s in spheres])
    r = np.array([float(s.split("r=")[1]) for s in spheres])
    return ArmAvoidance(arm_for(load_robot("panda"), JOINTS), Obstacles(c, r))


def _joints(csv: str) -> np.ndarray:
    import pandas as pd

    return pd.read_csv(csv)[JOINTS].to_numpy()


def clearance(csv: str, spheres: tuple[str, ...]) -> tuple[float, str, int]:
    """The links' clearance to ``spheres`` ("x,y,z,r=R") of the joints in ``csv``, the
    nearest link and the obstacle's index."""
    m, links, which = _avoidance(spheres).link_clearance(_joints(csv)[None])
    return float(m[0]), links[0], int(which[0])


def ik_sphere_facts(csv: str) -> str:
    """Where IK_SPHERE is for the IK's joints in ``csv``: the tool's distance to its
    surface over the run, and the links' clearance at the start."""
    avoid = _avoidance((IK_SPHERE,))
    q = _joints(csv)
    tool = avoid.geometry.frames(q).ee_position
    o = avoid.obstacles
    gap = (np.linalg.norm(tool - o.centers[0], axis=1) - o.radii[0]).min()
    start = float(avoid.link_clearance(q[:1][None])[0][0])
    return (
        f"IK_SPHERE: the tool passes {gap:.3f} m from its surface, the IK's start "
        f"configuration's links {start:.3f} m (the margin must stay below that)\n"
    )


def table(rows: list[tuple]) -> str:
    head = (
        "| run | obstacles | link clearance (m) | nearest link (obstacle) | tool's deviation (m) "
        "| IK error (m / rad) | within limits |\n|---|---|---|---|---|---|---|\n"
    )
    return head + "".join("| " + " | ".join(map(str, r)) + " |\n" for r in rows)


def measure() -> str:
    with tempfile.TemporaryDirectory() as tmp:
        lib = os.path.join(tmp, "scene.h5")
        shutil.copy(ROOT / "library" / "primitives.h5", lib)
        out = [dmpctl(c.split()[1:], tmp, lib) for c in COMMANDS]
        plain, reach, ik_bare, ik = (json.loads(out[i]) for i in (0, 1, 3, 4))
        bare = clearance(os.path.join(tmp, "bare.csv"), (SPHERE,))
        free = clearance(os.path.join(tmp, "ik_bare.csv"), (SPHERE, IK_SPHERE))
        facts = ik_sphere_facts(os.path.join(tmp, "ik_bare.csv"))

    def ik_error(s: dict) -> str:
        e = s["ik_error"]
        return f"{e['ik_max_position_error']:.2g} / {e['ik_max_rotation_error']:.2g}"

    def reported(s: dict) -> tuple[str, str]:
        c = s["link_clearance"]
        return f"{c['min']:.4f}", f"{c['link']} ({c['obstacle']})"

    def limits(s: dict) -> str:
        return str(s["within_limits"]).lower()

    one, two = "`SPHERE`", "`SPHERE`, `IK_SPHERE`"
    rows = [
        ("joint-space, no obstacle", one, f"{bare[0]:.4f}", f"{bare[1]} ({bare[2]})",
         "(the reference)", "-", limits(plain)),
        ("joint-space, `--obstacle`", one, *reported(reach), f"{reach['ee_deviation']:.2g}",
         "-", limits(reach)),
        ("Cartesian by IK, no obstacle", two, f"{free[0]:.4f}", f"{free[1]} ({free[2]})", "-",
         ik_error(ik_bare), limits(ik_bare)),
        ("Cartesian by IK, `--obstacle`", two, *reported(ik), "-", ik_error(ik), limits(ik)),
    ]  # fmt: skip
    commands = (
        f"```\n# SPHERE={SPHERE}  IK_SPHERE={IK_SPHERE}\n"
        "cp library/primitives.h5 scene.h5  # each command with --library scene.h5\n"
    )
    commands += "\n".join(COMMANDS) + "\n```\n\n"
    return commands + facts + "\n" + table(rows)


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
