"""The examples of docs/compose.md, measured: the numbers that page gives are written by this.

Usage::

    python bench/bench_compose.py | python bench/section.py compose \\
        "Tasks: hand-overs and blending (issue 17)" "python bench/bench_compose.py"

It composes, on the shipped library (library/primitives.h5): the stored task ``pour`` (cut
from sample_data/pour.csv by ``make library``), ``examples/pour_new_cup.toml`` with its
blend of 0.15 s and with blend 0, and ``examples/wipe_table.toml`` with its blend of 0.2 s
and with blend 0. Per task: the peak |a| of the continuous trajectory (the summary's
``peak_acc``), the jumps at the hand-overs, and the jerk jump at each edge of a blend
window (one-sided differences on the task composed 16 times finer). It replaces the block
between ``<!-- compose-numbers:begin -->`` and ``<!-- compose-numbers:end -->`` in
docs/compose.md and prints the same lines.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dmpctl.storage import Library  # noqa: E402
from dmpctl.tasks import compose, load_primitives, read_task_file  # noqa: E402
from dmpctl.tasks.store import load_stored_task  # noqa: E402

DOC = ROOT / "docs" / "compose.md"
BEGIN, END = "<!-- compose-numbers:begin -->", "<!-- compose-numbers:end -->"
FINE = 16


def jerk_jumps(task, prims) -> list[float]:
    """The largest jerk jump over the dimensions at each hand-over (blend 0) or at each
    edge of each blend window, from one-sided differences on a grid FINE times finer."""
    c = compose(task, prims, oversampling=FINE)
    a, h = c.trajectory.a, c.dt
    out = []
    for b in c.boundaries:
        for edge in sorted({b.t, b.t + b.blend}):
            k = int(round(edge / h))
            left = (3 * a[k] - 4 * a[k - 1] + a[k - 2]) / (2 * h)
            right = (-3 * a[k] + 4 * a[k + 1] - a[k + 2]) / (2 * h)
            out.append(float(np.abs(left - right).max()))
    return out


def measure(task, prims) -> dict:
    c = compose(task, prims)
    s = c.summary()
    return {
        "blend": c.blend,
        "duration": s["duration"],
        "peak_acc": max(s["peak_acc"].values()),
        "peak_dim": max(s["peak_acc"], key=s["peak_acc"].get),
        "jump_acc": [b.jump_acc for b in c.boundaries],
        "jump_pos": max((b.jump_pos for b in c.boundaries), default=0.0),
        "jump_vel": max((b.jump_vel for b in c.boundaries), default=0.0),
        "jerk": jerk_jumps(task, prims),
        "summary": s,
    }


def fmt(values) -> str:
    return ", ".join(f"{v:.3g}" for v in values)


def main() -> int:
    lib = Library(ROOT / "library" / "primitives.h5")
    lines = []
    pour, _, pour_prims = load_stored_task(lib, "pour")
    fit = lib.get("pour", namespace="tasks").meta["fit"]
    p = measure(pour, pour_prims)
    lines.append(
        f"* the stored task `pour` reproduces sample_data/pour.csv with RMSE {fit['rmse']:.2g} "
        f"rad and max error {fit['max_error']:.2g} rad; its hand-overs (no blend): position "
        f"jump {p['jump_pos']:.2g}, velocity jump {p['jump_vel']:.2g}, acceleration jumps "
        f"{fmt(p['jump_acc'])} rad/s^2 (the segments' fit at their starts), jerk jumps "
        f"{fmt(p['jerk'])} rad/s^3;"
    )
    for path, what in (("pour_new_cup", "rad"), ("wipe_table", "m")):
        task = read_task_file(str(ROOT / "examples" / f"{path}.toml"))
        prims = load_primitives(lib, task)
        b, z = measure(task, prims), measure(replace(task, blend=0.0), prims)
        lines.append(
            f"* `examples/{path}.toml`, blend {b['blend']:.2g} s: peak acceleration "
            f"{b['peak_acc']:.4g} {what}/s^2 ({b['peak_dim']}), "
            f"{b['peak_acc'] / z['peak_acc']:.4f} times that of the same task with blend 0 "
            f"({z['peak_acc']:.4g}); position, velocity and acceleration jumps "
            f"{b['jump_pos']:.2g}, {b['jump_vel']:.2g}, {max(b['jump_acc']):.2g}; jerk jumps at "
            f"the windows' edges at most {max(b['jerk']):.3g} {what}/s^3 (with blend 0: "
            f"acceleration jumps {fmt(z['jump_acc'])} {what}/s^2, jerk jumps {fmt(z['jerk'])});"
        )
        if path == "wipe_table":
            steps = b["summary"]["steps"]
            anchor = ", ".join(f"{v:.3f}" for v in steps[1]["anchor"].values())
            lines.append(
                f"  its duration {b['duration']:.4g} s, the wipe's anchor moved with the "
                f"approach to ({anchor}), the retreat ends {steps[2]['final_error']:.2g} m "
                "from its goal."
            )
    text = "\n".join(lines)
    doc = DOC.read_text()
    if BEGIN in doc and END in doc:
        head, rest = doc.split(BEGIN, 1)
        DOC.write_text(head + BEGIN + "\n" + text + "\n" + END + rest.split(END, 1)[1])
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
