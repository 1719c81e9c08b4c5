"""Leave-one-out over demonstrations: the parameterized primitive beside the pooled one and the
nearest demonstration's (issue 21).

For each set of :mod:`param_demos` (8 demonstrations of one movement at 8 goals) and each
demonstration ``i``, the other 7 are learned as

* ``gp``: a parameterized primitive (Gaussian process regression, ``learn --parameterized``),
* ``lwr``: the same with locally weighted regression (``--query-regression lwr``),
* ``pooled``: one DMP of all 7 pooled (``learn --name``),
* ``nearest``: the DMP of the demonstration whose query is nearest,

and each is rolled out from demonstration i's start to its goal (``pooled`` and ``nearest``
at their own learned duration, the parameterized ones at the predicted duration) and
compared with demonstration i on normalized time (each trajectory resampled at the
demonstration's fractions ``t / T``): the RMSE over samples and dimensions, in mm. Also:
the largest final error of the ``gp`` rollouts over the set's extent (the largest range of
a dimension over all demonstrations), and, for the demonstrations whose query lies inside
the others' range, how far the ``gp`` rollout leaves the envelope of the other
demonstrations (per normalized time and dimension, min to max), over the extent.

Usage: ``python bench/bench_parameterized.py [--kernels 50] | python bench/section.py
parameterized "Parameterized primitives: leave-one-out (issue 21)" "python
bench/bench_parameterized.py --readme"``; ``--readme`` also puts the summary table into
README.md between ``<!-- parameterized-loo:begin -->`` and ``<!-- parameterized-loo:end -->``.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from param_demos import DemoSet, all_sets  # noqa: E402

from dmpctl.core.demo import Demo  # noqa: E402
from dmpctl.core.primitive import RolloutRequest  # noqa: E402
from dmpctl.learn_parameterized import QuerySpec, fit_parameterized  # noqa: E402
from dmpctl.learning import LearnOptions, fit  # noqa: E402

METHODS = ("gp", "lwr", "pooled", "nearest")


def on_demo_time(traj, t_demo: np.ndarray) -> np.ndarray:
    """``traj``'s positions at the demonstration's fractions of its duration."""
    frac = traj.t / traj.t[-1]
    f = t_demo / t_demo[-1]
    return np.column_stack([np.interp(f, frac, traj.x[:, k]) for k in range(traj.x.shape[1])])


def envelope_excess(x: np.ndarray, t: np.ndarray, others: list[Demo]) -> float:
    """The largest distance of ``x`` (on ``t``) outside the per-time envelope of ``others``."""
    f = t / t[-1]
    ys = np.stack(
        [
            np.column_stack([np.interp(f, d.t / d.t[-1], d.y[:, k]) for k in range(d.y.shape[1])])
            for d in others
        ]
    )
    return float(np.maximum(np.maximum(x - ys.max(axis=0), ys.min(axis=0) - x), 0.0).max())


def leave_one_out(s: DemoSet, n_kernels: int) -> dict:
    demos = [Demo(t, y, s.names) for t, y in zip(s.t, s.y, strict=True)]
    qi = [s.names.index(n) for n in s.query]
    queries = np.array([d.y[-1, qi] for d in demos])
    allpos = np.vstack([d.y for d in demos])
    extent = float((allpos.max(axis=0) - allpos.min(axis=0)).max())
    opts = LearnOptions(n_kernels=n_kernels)
    rmse = {m: [] for m in METHODS}
    final, excess, dur_err = [], [], []
    for i, d in enumerate(demos):
        keep = [j for j in range(len(demos)) if j != i]
        train = [demos[j] for j in keep]
        near = keep[int(np.argmin(np.linalg.norm(queries[keep] - queries[i], axis=1)))]
        prims = {
            "gp": fit_parameterized(train, opts, QuerySpec(dims=s.query)),
            "lwr": fit_parameterized(train, opts, QuerySpec(dims=s.query, method="lwr")),
            "pooled": fit(train, opts),
            "nearest": fit([demos[near]], opts),
        }
        req = RolloutRequest(start=d.y[0], goal=d.y[-1])
        for m, p in prims.items():
            with warnings.catch_warnings():  # the ends are extrapolated: known, counted below
                warnings.simplefilter("ignore")
                r = p.rollout(req)
            x = on_demo_time(r.traj, d.t)
            rmse[m].append(float(np.sqrt(np.mean((x - d.y) ** 2))))
            if m == "gp":
                final.append(float(np.abs(r.traj.x[-1] - d.y[-1]).max()) / extent)
                dur_err.append(abs(float(r.traj.t[-1]) - float(d.t[-1])))
                lo, hi = queries[keep].min(axis=0), queries[keep].max(axis=0)
                if ((queries[i] > lo) & (queries[i] < hi)).all():
                    excess.append(envelope_excess(x, d.t, train) / extent)
    mean = {m: float(np.mean(v)) for m, v in rmse.items()}
    return {
        "set": s.name,
        "dims": len(s.names),
        "query": ",".join(s.query),
        "n": len(demos),
        "extent": extent,
        "rmse": mean,
        "per_demo": rmse,
        "ratio": min(mean["pooled"], mean["nearest"]) / mean["gp"],
        "final": max(final),
        "excess": max(excess) if excess else float("nan"),
        "n_inside": len(excess),
        "duration_error": max(dur_err),
    }


def table(rows: list[dict]) -> str:
    head = (
        "| set | dims | query | LOO RMSE gp (mm) | lwr (mm) | pooled (mm) | nearest demo (mm) "
        "| best baseline / gp | final error / extent | envelope excess / extent |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    body = "".join(
        f"| {r['set']} | {r['dims']} | {r['query']} | {1e3 * r['rmse']['gp']:.2f} | "
        f"{1e3 * r['rmse']['lwr']:.2f} | {1e3 * r['rmse']['pooled']:.2f} | "
        f"{1e3 * r['rmse']['nearest']:.2f} | {r['ratio']:.1f}x | {r['final']:.1e} | "
        f"{100 * r['excess']:.2f}% ({r['n_inside']} inside) |\n"
        for r in rows
    )
    return head + body


def write_readme(text: str) -> None:
    readme = Path(__file__).resolve().parents[1] / "README.md"
    begin, end = "<!-- parameterized-loo:begin -->", "<!-- parameterized-loo:end -->"
    doc = readme.read_text()
    head, rest = doc.split(begin, 1)
    readme.write_text(head + begin + "\n" + text + end + rest.split(end, 1)[1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kernels", type=int, default=50)
    ap.add_argument("--readme", action="store_true", help="also write the table into README.md")
    args = ap.parse_args(argv)
    rows = [leave_one_out(s, args.kernels) for s in all_sets()]
    if args.readme:
        write_readme(table(rows))
    print(f"leave-one-out over 8 demonstrations per set, {args.kernels} kernels per dimension")
    print("RMSE on normalized time against the left-out demonstration (mean over the 8):\n")
    print(table(rows))
    print("per left-out demonstration, RMSE in mm (gp / lwr / pooled / nearest):")
    for r in rows:
        for i in range(r["n"]):
            vals = " / ".join(f"{1e3 * r['per_demo'][m][i]:6.2f}" for m in METHODS)
            print(f"  {r['set']:6s} demo {i + 1}: {vals}")
    print("\nlargest duration error of the gp rollouts (s):")
    print("  " + ", ".join(f"{r['set']} {r['duration_error']:.3f}" for r in rows))
    print("targets: best baseline / gp >= 3x; final error <= 1e-3 of the extent; envelope")
    print("excess <= 5% of the extent for the demonstrations inside the others' range")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
