"""Benchmark of optimized kernel placement (issue 9) against equally spaced kernels.

Run from the repository root (any Python with dmpctl installed; the benchmark venv adds
threadpoolctl for ``--blas-threads``)::

    .bench-venv/bin/python bench/bench_placement.py

For every demo (the sample data: the 12 handwriting strokes, the 3 arm reach-and-place
demos one by one, the pouring demo, the noisy reach raw and resampled + smoothed, the
end-effector pose as 7 plain dimensions; and the 12 generated shapes of bench/demos.py)
it measures the reproduction RMSE (:func:`dmpctl.core.discrete.quality.pooled_rmse`, the
RMSE ``dmpctl learn`` reports) with equally spaced (``time``) and ``optimized`` placement
for N = 10, 20, 30 and 50 kernels, and the number of kernels each placement needs to reach
the equally spaced 50-kernel error (found with
:func:`~dmpctl.core.discrete.kernel_search.learn_auto`: doubling then bisection). The same
summary is repeated with kernel overlap 0.5, and the three criteria of
dmpctl/core/discrete/placement_problem.py are compared at 10 and 25 kernels (each
registered as a placement of its own, ``optimized-<criterion>``). Then it times optimized
placement on the 1000-sample 7-D demos with 50 kernels (warm, and the first
call in a fresh interpreter, imports included).

It writes the "Kernel placement" section of bench/results.md (between
``<!-- placement:begin -->`` and ``<!-- placement:end -->``, leaving the rest of the file
alone) and prints the same Markdown.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import shlex
import statistics
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SAMPLES = ROOT / "sample_data"
BEGIN, END = "<!-- placement:begin -->", "<!-- placement:end -->"
DOC_COMMAND = ".bench-venv/bin/python bench/bench_placement.py"

N_VALUES = (10, 20, 30, 50)
REFERENCE_N = 50  # the equally spaced error to reach
TARGET_N = 25  # issue 9: reach it with at most this many kernels on the median demo
TARGET_TIME_S = 1.0  # issue 9: optimized placement of a 1000-sample 7-D demo, 50 kernels


@dataclass
class Case:
    """One primitive to learn: a name, a group and its demonstrations."""

    name: str
    group: str
    demos: list
    note: str = ""

    @property
    def shape(self) -> str:
        d = self.demos[0]
        return f"{d.n_steps} x {d.n_dims}"


@dataclass
class Result:
    case: Case
    extent: float
    equal: dict[int, float] = field(default_factory=dict)  # RMSE / extent
    optimized: dict[int, float] = field(default_factory=dict)
    need_equal: int = 0
    need_optimized: int = 0


def sample_cases() -> list[Case]:
    from dmpctl.io import prepare, read_demos
    from dmpctl.io.preprocess import quaternion_continuity

    cases = []
    for path in sorted((SAMPLES / "strokes").glob("*.csv")):
        cases.append(Case(path.stem, "sample", read_demos(path)))
    for i, d in enumerate(read_demos(SAMPLES / "arm_reach_place.csv")):
        cases.append(Case(f"arm_reach_place {i + 1}", "sample", [d]))
    cases.append(Case("pour", "sample", read_demos(SAMPLES / "pour.csv")))
    noisy = read_demos(SAMPLES / "noisy_reach.csv")
    cases.append(Case("noisy_reach raw", "sample", noisy, "non-uniform, 0.4 mm noise"))
    cases.append(
        Case(
            "noisy_reach smoothed",
            "sample",
            [prepare(d, smoothing=True) for d in noisy],
            "resampled to 10.27 ms, Savitzky-Golay 0.1 s",
        )
    )
    ee = [quaternion_continuity(d) for d in read_demos(SAMPLES / "ee_pose.csv")]
    cases.append(Case("ee_pose", "sample", ee, "x y z qw qx qy qz as 7 plain dimensions"))
    return cases


def generated_cases() -> list[Case]:
    sys.path.insert(0, str(HERE))
    from demos import make_demos

    from dmpctl.core.demo import Demo

    return [Case(d.name, "generated", [Demo(d.t, d.y, source=d.name)]) for d in make_demos()]


def evaluate(case: Case, overlap: float) -> Result:
    import dmpctl
    from dmpctl.core.discrete.kernel_search import learn_auto, movement_extent, pooled_rmse

    demos = case.demos
    res = Result(case, movement_extent(demos))
    for n in N_VALUES:
        for placement, out in (("time", res.equal), ("optimized", res.optimized)):
            dmp = dmpctl.learn(demos, n, placement=placement, overlap=overlap)
            out[n] = pooled_rmse(dmp, demos) / res.extent
    # The error to reach: the equally spaced REFERENCE_N-kernel RMSE (absolute), a hair
    # above so that the reference itself passes despite rounding.
    target = res.equal[REFERENCE_N] * res.extent * (1 + 1e-12)
    for placement in ("time", "optimized"):
        dmp = learn_auto(
            demos, target, placement=placement, max_kernels=REFERENCE_N, overlap=overlap
        )
        if placement == "time":
            res.need_equal = dmp.n_kernels
        else:
            res.need_optimized = dmp.n_kernels
    return res


ABLATION_N = (10, 25)
CRITERIA = {
    "forcing": "forcing-term residual, sum (gain r)^2",
    "filtered": "passed through the transformation system, sum (L gain r)^2",
    "reproduction": "anchored: the reproduction error, sum (e + L gain r)^2 (the default)",
}


def criterion_placement(criterion: str) -> str:
    """The name of optimized placement with ``criterion``, registered for the comparison."""
    import functools

    from dmpctl.core.basis import register_placement
    from dmpctl.core.discrete.placement_opt import place_optimized

    name = f"optimized-{criterion}"
    register_placement(name, baseline="time")(
        functools.partial(place_optimized, criterion=criterion)
    )
    return name


def ablation(results: list[Result]) -> dict[str, dict]:
    """Per criterion: median optimized / equally spaced RMSE at ABLATION_N, and the median
    number of kernels needed to reach the equally spaced 50-kernel error."""
    import dmpctl
    from dmpctl.core.discrete.kernel_search import learn_auto, pooled_rmse

    equal = {
        (r.case.name, n): pooled_rmse(dmpctl.learn(r.case.demos, n), r.case.demos)
        for r in results
        for n in ABLATION_N
    }
    out = {}
    for criterion in CRITERIA:
        placement = criterion_placement(criterion)
        row = {}
        for n in ABLATION_N:
            row[n] = median(
                pooled_rmse(dmpctl.learn(r.case.demos, n, placement=placement), r.case.demos)
                / equal[r.case.name, n]
                for r in results
            )
        row["need"] = median(
            learn_auto(
                r.case.demos,
                r.equal[REFERENCE_N] * r.extent * (1 + 1e-12),
                placement=placement,
                max_kernels=REFERENCE_N,
            ).n_kernels
            for r in results
        )
        out[criterion] = row
    return out


# --- timing ----------------------------------------------------------------------------------


def blas_threads(n: int):
    """Limit BLAS/LAPACK threads to n (0: leave the library default)."""
    if n <= 0:
        return contextlib.nullcontext()
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=n, user_api="blas")


def have_threadpoolctl() -> bool:
    try:
        import threadpoolctl  # noqa: F401
    except ImportError:
        return False
    return True


def time_placement(
    cases: list[Case], repeats: int, threads: int, passes: int = 2
) -> dict[str, tuple]:
    """Per 7-D demo: (min, median) seconds of place_kernels("optimized", 50), and of learn.

    ``passes`` runs of ``repeats`` calls each; the pass with the lower median is kept (on a
    shared machine a transient slowdown can multiply one pass's times).
    """
    import dmpctl
    from dmpctl.core.basis import place_kernels
    from dmpctl.core.canonical import DEFAULT_ALPHA
    from dmpctl.core.defaults import DEFAULT_K, DEFAULT_OVERLAP
    from dmpctl.core.discrete.fit import fit_samples

    D = 2.0 * np.sqrt(DEFAULT_K)
    out = {}
    with blas_threads(threads):
        for case in cases:
            demos = case.demos
            samples = [fit_samples(d, "pastor", DEFAULT_K, D, DEFAULT_ALPHA) for d in demos]
            # What learn passes: the equally spaced primitive the result must not be worse than.
            reference = dmpctl.learn(demos, REFERENCE_N)

            def place(demos=demos, samples=samples, reference=reference):
                return place_kernels(
                    "optimized",
                    REFERENCE_N,
                    DEFAULT_ALPHA,
                    overlap=DEFAULT_OVERLAP,
                    samples=samples,
                    demos=demos,
                    reference=reference,
                )

            def learn(demos=demos):
                return dmpctl.learn(demos, REFERENCE_N, placement="optimized")

            times = {}
            for what, fn in (("place", place), ("learn", learn)):
                fn()  # warm-up
                best = None
                for _ in range(passes):
                    ts = []
                    for _ in range(repeats):
                        t0 = time.perf_counter()
                        fn()
                        ts.append(time.perf_counter() - t0)
                    cell = (min(ts), statistics.median(ts))
                    best = cell if best is None or cell[1] < best[1] else best
                times[what] = best
            out[case.name] = times
    return out


COLD = """
import sys, time
sys.path.insert(0, {bench!r})
from demos import make_demos
import numpy as np
d = [x for x in make_demos() if x.name == {name!r}][0]
import dmpctl
from dmpctl.core.demo import Demo
demo = Demo(d.t, d.y)
dmpctl.learn(demo, 50)  # the engine itself imported and warm
t0 = time.perf_counter()
dmpctl.learn(demo, 50, placement="optimized")
print(time.perf_counter() - t0)
"""


def time_cold(name: str, runs: int) -> list[float]:
    """First ``learn(placement="optimized")`` in fresh interpreters (its imports included)."""
    code = COLD.format(bench=str(HERE), name=name)
    out = []
    for _ in range(runs):
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(r.stderr)
        out.append(float(r.stdout.strip().splitlines()[-1]))
    return out


# --- report ----------------------------------------------------------------------------------


def fmt(x: float) -> str:
    return f"{x:.2e}"


def median(values) -> float:
    return float(np.median(list(values)))


def summary_rows(results: list[Result]) -> list[str]:
    groups = [("all", results)]
    for g in ("sample", "generated"):
        groups.append((g, [r for r in results if r.case.group == g]))
    rows = []
    for label, rs in groups:
        ratios = [median(r.optimized[n] / r.equal[n] for r in rs) for n in N_VALUES]
        need_eq = median(r.need_equal for r in rs)
        need_opt = median(r.need_optimized for r in rs)
        cells = " | ".join(f"{x:.3g}" for x in ratios)
        rows.append(f"| {label} ({len(rs)}) | {cells} | {need_eq:g} | {need_opt:g} |")
    return rows


def markdown(results, results_05, abl, timing, timing_1, cold, meta, notes) -> str:
    need_all = median(r.need_optimized for r in results)
    need_05 = median(r.need_optimized for r in results_05)
    worst_place = max(t["place"][1] for t in timing.values())
    worst_learn = max(t["learn"][1] for t in timing.values())
    L = [BEGIN, "## Kernel placement (issue 9)", ""]
    L += [
        f"Produced by `{DOC_COMMAND}`  ",
        f"(this run: `{meta['command']}`, {meta['date']}, {meta['elapsed']:.0f} s).",
        "",
        f"- Machine: {meta['cpu']}, {meta['ncpu']} CPUs, load average {meta['load']} at the "
        "start (a shared machine: timings vary with the other work on it)",
        f"- Python {platform.python_version()}, numpy {np.__version__}; {meta['blas']}",
        f"- dmpctl defaults: pastor, ridge regression, K = 156.25, alpha = 15, kernel overlap "
        f"{meta['overlap']}",
        "- RMSE: `pooled_rmse` (every sample and dimension, the RMSE `dmpctl learn` reports), "
        "relative to the extent (the diagonal of the demonstration's bounding box)",
        "- Kernels needed: the fewest N with an RMSE at most the equally spaced 50-kernel "
        "RMSE of the same demo, found by `learn_auto` (doubling from 8, then bisection; "
        "N - 1 verified to fail), at most 50",
        "",
        "### Targets (issue 9)",
        "",
        "| target | limit | measured | result |",
        "| --- | --- | --- | --- |",
    ]
    for label, value in (
        ("kernels optimized placement needs to reach the equally spaced 50-kernel error, "
         f"median over all {len(results)} demos", need_all),
        ("same, sample demos only",
         median(r.need_optimized for r in results if r.case.group == "sample")),
        ("same, generated shapes only",
         median(r.need_optimized for r in results if r.case.group == "generated")),
        ("same with kernel overlap 0.5 (the usual choice before the default became 0.8), "
         "all demos", need_05),
    ):  # fmt: skip
        ok = "**pass**" if value <= TARGET_N else "**FAIL**"
        L.append(f"| {label} | <= {TARGET_N} | {value:g} | {ok} |")
    for label, value in (
        ("optimized placement, 1000-sample 7-D demo, 50 kernels (worst median of the 7 "
         "demos below, library-default BLAS threads)", worst_place),
        ("same, the whole `learn(placement=\"optimized\")`", worst_learn),
    ):  # fmt: skip
        ok = "**pass**" if value <= TARGET_TIME_S else "**FAIL**"
        L.append(f"| {label} | <= {TARGET_TIME_S:g} s | {value:.3f} s | {ok} |")
    L += [
        "",
        "### Summary",
        "",
        "Median over the demos of optimized RMSE / equally spaced RMSE at each N, and the "
        "median number of kernels each placement needs to reach the equally spaced 50-kernel "
        "error.",
        "",
        f"Overlap {meta['overlap']} (the default):",
        "",
        "| demos | N=10 | N=20 | N=30 | N=50 | kernels needed, equal | kernels needed, optimized |",
        "| --- | --- | --- | --- | --- | --- | --- |",
        *summary_rows(results),
        "",
        "Overlap 0.5:",
        "",
        "| demos | N=10 | N=20 | N=30 | N=50 | kernels needed, equal | kernels needed, optimized |",
        "| --- | --- | --- | --- | --- | --- | --- |",
        *summary_rows(results_05),
        "",
        "### Criterion",
        "",
        "Median over all demos of optimized RMSE / equally spaced RMSE, and of the kernels "
        "needed to reach the equally spaced 50-kernel error, with each criterion of "
        "dmpctl/core/discrete/placement_problem.py (overlap " + str(meta["overlap"]) + ").",
        "",
        "| criterion | "
        + " | ".join(f"RMSE ratio, N={n}" for n in ABLATION_N)
        + " | kernels needed |",
        "| --- | " + " | ".join("---" for _ in ABLATION_N) + " | --- |",
        *[
            f"| {CRITERIA[k]} | "
            + " | ".join(f"{v[n]:.3g}" for n in ABLATION_N)
            + f" | {v['need']:g} |"
            for k, v in abl.items()
        ],
        "",
        "### Per demo (overlap " + str(meta["overlap"]) + ")",
        "",
        "RMSE relative to the extent; `eq` equally spaced, `opt` optimized.",
        "",
        "| demo | group | samples x dims | "
        + " | ".join(f"eq {n} | opt {n}" for n in N_VALUES)
        + " | needed, eq | needed, opt |",
        "| --- | --- | --- | " + " | ".join("--- | ---" for _ in N_VALUES) + " | --- | --- |",
    ]
    for r in results:
        cells = " | ".join(f"{fmt(r.equal[n])} | {fmt(r.optimized[n])}" for n in N_VALUES)
        name = r.case.name + (f" ({r.case.note})" if r.case.note else "")
        L.append(
            f"| {name} | {r.case.group} | {r.case.shape} | {cells} | {r.need_equal} | "
            f"{r.need_optimized} |"
        )
    L += [
        "",
        "### Timing: optimized placement, 50 kernels, 1000-sample 7-D demos",
        "",
        '`place_kernels("optimized", 50, ...)` on precomputed regression data, and the whole '
        f'`learn(demo, 50, placement="optimized")`; min and median of {meta["repeats"]} '
        "calls after a warm-up, the better of two such passes (seconds). `learn` with "
        "equally spaced kernels takes about "
        f"{meta['learn_time_ms']:.1f} ms on the same demos. One-minute load average "
        f"{meta['timing_load']} the timing: with other jobs on both cores, OpenBLAS's own "
        "threads (the library default, 2 here) lose far more to waiting than they gain.",
        "",
    ]
    heads = ["library-default BLAS threads"]
    if timing_1 is not None:
        heads.append("1 BLAS thread")
    L.append("| demo | " + " | ".join(f"place, {h} | learn, {h}" for h in heads) + " |")
    L.append("| --- | " + " | ".join("--- | ---" for _ in heads) + " |")
    for name in timing:
        cells = []
        for t in (timing, timing_1):
            if t is None:
                continue
            p, lr = t[name]["place"], t[name]["learn"]
            cells.append(f"{p[0]:.3f} / {p[1]:.3f} | {lr[0]:.3f} / {lr[1]:.3f}")
        L.append(f"| {name} | " + " | ".join(cells) + " |")
    L += [
        "",
        f'First `learn(placement="optimized")` in a fresh interpreter (the engine already '
        f"imported; the placement module's import included), {cold['name']}: "
        + ", ".join(f"{x:.3f}" for x in cold["times"])
        + " s.",
        "",
    ]
    if notes:
        L += ["### Observed during the run", "", *[f"- {n}" for n in notes], ""]
    L.append(END)
    return "\n".join(L) + "\n"


def write_section(path: Path, section: str) -> None:
    """Replace the placement:begin/placement:end span of path, or append it."""
    text = path.read_text() if path.exists() else "# Benchmark results\n\n"
    if BEGIN in text and END in text and text.index(BEGIN) < text.index(END):
        head, rest = text.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        text = head + section.rstrip("\n") + tail
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def blas_note() -> str:
    env = ", ".join(
        f"{k}={os.environ[k]}"
        for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_CORETYPE")
        if k in os.environ
    )
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        info = "threadpoolctl not installed"
    else:
        info = "; ".join(
            f"{Path(i.get('filepath', '')).parent.name}: {i.get('internal_api')} "
            f"{i.get('version')}, {i.get('num_threads')} threads"
            for i in threadpool_info()
            if i.get("user_api") == "blas"
        )
    return f"BLAS: {info}" + (f" (environment: {env})" if env else "")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=HERE / "results.md")
    parser.add_argument("--no-write", action="store_true", help="only print the Markdown")
    parser.add_argument("--repeats", type=int, default=7, help="timed calls per demo")
    parser.add_argument("--cold-runs", type=int, default=3, help="fresh interpreters timed")
    parser.add_argument(
        "--quick", action="store_true", help="a few demos only (a smoke test; don't publish)"
    )
    args = parser.parse_args(argv)

    import datetime

    from dmpctl.core.basis import DEFAULT_OVERLAP

    t_start = time.perf_counter()
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    cases = sample_cases() + generated_cases()
    if args.quick:
        cases = cases[::6]
    notes = []
    results, results_05 = [], []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for case in cases:
            results.append(evaluate(case, DEFAULT_OVERLAP))
            results_05.append(evaluate(case, 0.5))
            print(
                f"{case.name}: needed eq {results[-1].need_equal} "
                f"opt {results[-1].need_optimized} (overlap 0.5: eq "
                f"{results_05[-1].need_equal}, opt {results_05[-1].need_optimized})",
                file=sys.stderr,
                flush=True,
            )
    for w in {str(w.message) for w in caught}:
        notes.append(f"warning: {w}")
    for r in results:
        for n in N_VALUES:
            if r.optimized[n] > r.equal[n]:
                notes.append(f"{r.case.name}, N = {n}: optimized worse than equally spaced")

    abl = ablation(results)
    seven = [c for c in generated_cases() if c.demos[0].n_dims == 7]
    seven += [c for c in cases if c.name == "pour"]
    if args.quick:
        seven = seven[:2]
    load_before = os.getloadavg()[0]
    timing = time_placement(seven, args.repeats, 0)
    timing_1 = time_placement(seven, args.repeats, 1) if have_threadpoolctl() else None
    load_after = os.getloadavg()[0]
    cold = {"name": seven[0].name, "times": time_cold(seven[0].name, args.cold_runs)}
    import dmpctl

    learn_ts = []
    for c in seven:
        dmpctl.learn(c.demos, REFERENCE_N)
        t0 = time.perf_counter()
        dmpctl.learn(c.demos, REFERENCE_N)
        learn_ts.append(time.perf_counter() - t0)
    meta = {
        "command": " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv]).replace(
            str(ROOT) + "/", ""
        ),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "cpu": cpu_model(),
        "ncpu": os.cpu_count(),
        "load": load,
        "blas": blas_note(),
        "overlap": DEFAULT_OVERLAP,
        "repeats": args.repeats,
        "learn_time_ms": 1e3 * statistics.median(learn_ts),
        "timing_load": f"{load_before:.2f} before, {load_after:.2f} after",
    }
    meta["elapsed"] = time.perf_counter() - t_start
    text = markdown(results, results_05, abl, timing, timing_1, cold, meta, notes)
    print(text)
    if not args.no_write and not args.quick:
        write_section(args.out, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
