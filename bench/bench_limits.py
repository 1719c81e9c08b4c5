"""Limits in continuous time: ``--fit-limits`` results re-rolled at dt/50, in every case.

Usage (prints Markdown; ``bench/section.py`` puts it into bench/results.md)::

    python bench/bench_limits.py | python bench/section.py limits \\
        "Limits in continuous time (issue 17)" "python bench/bench_limits.py"

Cases: every primitive of the shipped library (library/primitives.h5) and the 12 benchmark
demos (bench/demos.py, learned with 50 kernels), each at its learned goal and at four goals
moved by +-10% and +-25% of its extent in its first dimension, under three limits: an
acceleration limit of half its continuous peak, a velocity limit of half its peak, and both
at 0.7 of theirs. Each case is fitted twice, as ``rollout --fit-limits`` does
(:func:`dmpctl.jobs.rollout.roll`) and as ``generalize --fit-limits`` does
(:func:`dmpctl.jobs.generalize.summarize`), and re-rolled at the fitted timing on a grid of
dt/50: its largest |v| and |a| there must be within the limits. The shortest admissible
duration of a case is its learned duration times the stretch its dt/50 peaks need
(velocities scale with 1/k, accelerations with 1/k^2); the fitted duration must be within
1% of it. For comparison, the same re-rolls against the peaks of the samples at dt alone
(what the limits were judged on before): how far those fall below the continuous peak.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))

from demos import make_demos  # noqa: E402

import dmpctl  # noqa: E402
from dmpctl.catalog import load_primitive  # noqa: E402
from dmpctl.core.primitive import RolloutRequest  # noqa: E402
from dmpctl.jobs.generalize import Sweep, summarize  # noqa: E402
from dmpctl.jobs.rollout import limits_for, roll  # noqa: E402
from dmpctl.storage import Library  # noqa: E402

SHIFTS = (0.0, -0.25, -0.1, 0.1, 0.25)  # of the extent, in the first point coordinate
DENSE = 50


def primitives() -> list[tuple[str, object]]:
    lib = Library(ROOT / "library" / "primitives.h5")
    out = [(name, load_primitive(lib, name)) for name in lib.names()]
    for demo in make_demos():
        d = dmpctl.Demo(demo.t, demo.y, names=tuple(f"y{i}" for i in range(demo.y.shape[1])))
        out.append((f"demo:{demo.name}", dmpctl.learn(d, 50)))
    return out


def dense_peaks(prim, goal, time_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """The largest |v| and |a| (n_points,) of a rollout at dt/50."""
    request = RolloutRequest(goal=goal, time_scale=time_scale, dt=prim.dt / DENSE)
    path = prim.rollout(request).path
    return np.abs(path.v).max(axis=0), np.abs(path.a).max(axis=0)


def sampled_peaks(prim, goal) -> tuple[np.ndarray, np.ndarray]:
    path = prim.rollout(RolloutRequest(goal=goal)).path
    return np.abs(path.v).max(axis=0), np.abs(path.a).max(axis=0)


def shortest(prim, goal, limits) -> float:
    """The shortest admissible stretch of the learned timing, from the dt/50 peaks."""
    v, a = dense_peaks(prim, goal, 1.0)
    return float(limits.scale_needed(v[None], a[None])[0])


def check(prim, goal, limits, k: float) -> tuple[bool, float]:
    """Within the limits at dt/50 after stretching by k; the largest peak / limit."""
    v, a = dense_peaks(prim, goal, k)
    ratio = max((v / limits.max_vel).max(), (a / limits.max_acc).max())
    return bool(ratio <= 1.0), float(ratio)


def main() -> int:
    rows, t0 = [], time.perf_counter()
    cases = 0
    worst_ratio = 0.0
    worst_excess = 0.0
    low = []  # how far the samples at dt fall below the continuous peak
    failures = []
    for name, prim in primitives():
        base = prim.rollout(RolloutRequest()).path
        extent = float(np.ptp(base.x[:, 0])) or 1.0
        v_peak, a_peak = dense_peaks(prim, None, 1.0)
        sv, sa = sampled_peaks(prim, None)
        top = int(np.argmax(a_peak))
        low.append(1.0 - sa[top] / a_peak[top])
        limit_sets = {
            "acc": limits_for(prim, max_acc=0.5 * a_peak.max()),
            "vel": limits_for(prim, max_vel=0.5 * v_peak.max()),
            "both": limits_for(prim, max_vel=0.7 * v_peak.max(), max_acc=0.7 * a_peak.max()),
        }
        goals = []
        for shift in SHIFTS:
            g = np.array(prim.goal, dtype=float)
            g[0] += shift * extent
            goals.append(g)
        goals = np.array(goals)
        for label, limits in limit_sets.items():
            runs = summarize(
                prim,
                Sweep(starts=None, goals=goals, durations=None, limits=limits, fit_limits=True),
            )
            for i, g in enumerate(goals):
                need = shortest(prim, g, limits)
                rolled = roll(prim, RolloutRequest(goal=g), limits=limits, fit_limits=True)
                k_roll = rolled.summary["duration"] / prim.movement_duration(RolloutRequest())
                for how, k in (("rollout", k_roll), ("generalize", float(runs.time_scale[i]))):
                    cases += 1
                    ok, ratio = check(prim, g, limits, k)
                    worst_ratio = max(worst_ratio, ratio)
                    excess = k / max(need, 1.0) - 1.0
                    worst_excess = max(worst_excess, excess)
                    if not ok or excess > 0.01:
                        failures.append(
                            f"{name} {label} goal {i} {how}: {ratio:.5f}, +{excess:.2%}"
                        )
        rows.append(f"| {name} | {prim.kind} | {1 - sa[top] / a_peak[top]:+.2%} |")
    elapsed = time.perf_counter() - t0
    print(
        f"{cases} fitted cases ({len(rows)} primitives x {len(SHIFTS)} goals x 3 limits x "
        "rollout and generalize), each re-rolled at its fitted timing at dt/50:"
    )
    print(f"- within the limits at dt/50: {cases - len(failures)} of {cases}")
    print(f"- largest peak / limit at dt/50: {worst_ratio:.5f}")
    print(f"- fitted duration / shortest admissible: at most 1 + {worst_excess:.3%}")
    print(f"- cases out of the targets: {len(failures)}")
    for f in failures:
        print(f"  - {f}")
    print(
        f"- the sampled peak acceleration at dt (what limits were judged on before) is below "
        f"the continuous one by up to {max(low):.2%} (median {np.median(low):.2%})"
    )
    print(f"- {elapsed:.1f} s in all")
    print()
    print("| primitive | kind | peak of |a| at the samples at dt, below the continuous one |")
    print("| --- | --- | --- |")
    print("\n".join(rows))
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
