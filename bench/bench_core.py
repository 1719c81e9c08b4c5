"""Side-by-side benchmark of the dmpctl core engine against movement-primitives and pydmps.

Run from the benchmark environment (see bench/README.md)::

    bash bench/setup_env.sh && .bench-venv/bin/python bench/bench_core.py

In one run, for each library and each demo of bench/demos.py (2-D handwriting and 7-D
reaching, 1000 samples, 50 kernels) it measures the learn time, the time of one rollout on the
demo's grid, the time of 1000 rollouts to different goals, the reproduction accuracy and the
final error after moving the goal by 20% of the demo's extent; then the cost of
``import dmpctl`` in fresh interpreters. It writes the "Core engine" section of
bench/results.md (between ``<!-- core:begin -->`` and ``<!-- core:end -->``, leaving the rest
of the file alone) and prints the same Markdown.

If OPENBLAS_CORETYPE or OPENBLAS_L2_SIZE is set, the script re-executes itself once with both
removed (for this process and the interpreters it starts only), so that numpy runs the BLAS
kernel it would pick itself; ``--keep-openblas-env`` measures with them as they are. The
results record which was done and the kernel threadpoolctl reports.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import os
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OPENBLAS_VARS = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
_REEXEC_MARK = "DMPCTL_BENCH_OPENBLAS_UNSET"

BEGIN, END = "<!-- core:begin -->", "<!-- core:end -->"
DOC_COMMAND = "bash bench/setup_env.sh && .bench-venv/bin/python bench/bench_core.py"

N_KERNELS = 50
N_GOALS = 1000
GOAL_MOVE = 0.2  # of the extent

# Targets from issue 2 ("Targets").
T_LEARN_MS = 0.5
T_ROLLOUT_MS = 0.3
T_MANY_S = 0.1
T_RMSE_RATIO = 0.2
T_GOAL_FRAC = 0.01
T_IMPORT_MS = 150.0


# --- environment -----------------------------------------------------------------------------


def reexec_without_openblas_env(keep: bool) -> None:
    """Re-run this script once with the OpenBLAS override variables removed."""
    found = {k: os.environ[k] for k in OPENBLAS_VARS if k in os.environ}
    if keep or not found or _REEXEC_MARK in os.environ:
        return
    env = {k: v for k, v in os.environ.items() if k not in OPENBLAS_VARS}
    env[_REEXEC_MARK] = " ".join(f"{k}={v}" for k, v in found.items())
    sys.stdout.flush()
    os.execve(sys.executable, [sys.executable, *sys.argv], env)


def openblas_note(keep: bool) -> str:
    unset = os.environ.get(_REEXEC_MARK)
    if unset:
        return f"{unset} found in the environment; unset for this benchmark run only"
    found = [f"{k}={os.environ[k]}" for k in OPENBLAS_VARS if k in os.environ]
    if found:
        return " ".join(found) + " found and kept (--keep-openblas-env)"
    return "OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE not set"


def blas_threads(n: int):
    """Limit BLAS/LAPACK threads to n (0: leave the library default)."""
    if n <= 0:
        return contextlib.nullcontext()
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=n, user_api="blas")


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def blas_info(threads: int) -> str:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "threadpoolctl not installed"
    parts = []
    with blas_threads(threads):
        infos = threadpool_info()
    for info in infos:
        if info.get("user_api") == "blas":
            owner = Path(info.get("filepath", "")).parent.name  # numpy.libs, scipy.libs, ...
            parts.append(
                f"{owner}: {info.get('internal_api')} {info.get('version')}, kernel "
                f"{info.get('architecture')}, {info.get('num_threads')} threads"
            )
    limit = f" (limited with --blas-threads {threads})" if threads > 0 else " (library default)"
    return ("; ".join(parts) or "no BLAS found by threadpoolctl") + limit


def versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {}
    for dist in ("dmpctl", "movement-primitives", "pydmps", "numpy", "scipy"):
        try:
            out[dist] = md.version(dist)
        except md.PackageNotFoundError:
            out[dist] = "not installed"
    return out


# --- timing ----------------------------------------------------------------------------------


def median_time(fn, budget_s: float, min_reps: int = 5, max_reps: int = 200) -> tuple[float, int]:
    """Median wall time of fn() in seconds after one warm-up call, and the repeat count."""
    fn()
    times: list[int] = []
    gc_enabled = gc.isenabled()
    gc.disable()
    try:
        start = time.perf_counter()
        while len(times) < min_reps or (
            len(times) < max_reps and time.perf_counter() - start < budget_s
        ):
            t0 = time.perf_counter_ns()
            fn()
            times.append(time.perf_counter_ns() - t0)
    finally:
        if gc_enabled:
            gc.enable()
    return statistics.median(times) * 1e-9, len(times)


def _fresh_seconds(code: str, runs: int, pycache: str) -> float:
    """Median of the number that ``code`` prints, each run in a fresh interpreter.

    Bytecode caching is on (PYTHONDONTWRITEBYTECODE removed), with the caches under
    ``pycache`` (PYTHONPYCACHEPREFIX) so that nothing is written into the source tree: an
    installed package has its .pyc files, and compiling the sources is not import cost.
    """
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = pycache
    cmd = [sys.executable, "-c", code]

    def once() -> float:
        done = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT, env=env)
        return float(done.stdout)

    once()  # writes the caches
    return statistics.median(once() for _ in range(runs))


def import_cost(stmt: str, runs: int, pycache: str) -> float:
    """Median seconds of ``stmt`` in fresh interpreters, numpy already imported."""
    pre = "import numpy\n" if stmt != "import numpy" else ""
    code = f"import time\n{pre}t0 = time.perf_counter()\n{stmt}\nprint(time.perf_counter() - t0)"
    return _fresh_seconds(code, runs, pycache)


# --- one library on one demo -----------------------------------------------------------------


@dataclass
class Row:
    lib: str
    demo: str
    group: str
    learn_s: float = float("nan")
    learn_reps: int = 0
    rollout_s: float = float("nan")
    rollout_reps: int = 0
    many_s: float = float("nan")
    many_extrapolated_from: int = 0  # 0: measured for all goals
    rmse: float = float("nan")
    final: float = float("nan")
    max_err: float = float("nan")
    moved_final: float = float("nan")
    extent: float = float("nan")
    batch_check: float = float("nan")  # max |batch - single rollout| over a few goals
    error: str = ""
    quirks: list[str] = field(default_factory=list)

    def rel(self, value: float) -> float:
        return value / self.extent


def _best(old: float, new: float) -> float:
    return new if old != old else min(old, new)


def bench_one(adapter_cls, demo, index: int, args, row: Row | None = None) -> Row:
    """Time (and, on the first pass, check the accuracy of) one library on one demo.

    On later passes ``row`` is the earlier result: each time becomes the lower of the
    earlier and the new median, so that a transient slowdown of the machine during one pass
    does not decide the result.
    """
    first = row is None
    if row is None:
        row = Row(lib=adapter_cls.name, demo=demo.name, group=demo.group, extent=demo.extent)
    elif row.error:
        return row
    t, y = demo.t, demo.y
    n, d = y.shape
    rng = np.random.default_rng(1000 + index)
    signs = rng.choice([-1.0, 1.0], size=d)
    g_moved = y[-1] + GOAL_MOVE * demo.ranges * signs  # |move| = 20% of the extent
    goals = y[-1] + rng.uniform(-GOAL_MOVE, GOAL_MOVE, size=(N_GOALS, d)) * demo.ranges
    try:
        a = adapter_cls()
        learn_s, row.learn_reps = median_time(
            lambda: a.learn(t, y, n_kernels=N_KERNELS), args.budget
        )
        row.learn_s = _best(row.learn_s, learn_s)
        a.learn(t, y, n_kernels=N_KERNELS)
        rollout_s, row.rollout_reps = median_time(lambda: a.rollout(n), args.budget)
        row.rollout_s = _best(row.rollout_s, rollout_s)

        if first:
            x = a.rollout(n)
            if x.shape != (n, d):
                raise RuntimeError(f"rollout returned shape {x.shape}, expected {(n, d)}")
            err = np.linalg.norm(x - y, axis=1)
            row.rmse = float(np.sqrt(np.mean(err**2)))
            row.final = float(err[-1])
            row.max_err = float(err.max())
            x_moved = a.rollout_to(g_moved)
            row.moved_final = float(np.linalg.norm(x_moved[-1] - g_moved))

        if a.batched:
            many_s, _ = median_time(
                lambda: a.rollout_many(goals), args.budget, min_reps=3, max_reps=50
            )
            if first:
                batch = a.rollout_many(goals)
                if batch.shape != (N_GOALS, n, d):
                    raise RuntimeError(f"rollout_many returned shape {batch.shape}")
                row.batch_check = max(
                    float(np.abs(batch[i] - a.rollout_to(goals[i])).max()) for i in range(3)
                )
        else:
            k = args.peer_subset
            t0 = time.perf_counter()
            a.rollout_many(goals[:k])
            many_s = (time.perf_counter() - t0) * N_GOALS / k
            row.many_extrapolated_from = k
        row.many_s = _best(row.many_s, many_s)
        if first:
            row.quirks = list(a.quirks)
            if hasattr(a, "final_phase"):
                row.quirks.append(f"phase at the end of the rollout: {a.final_phase():.3f}")
    except Exception as exc:  # a peer failing on a demo is a result, not a crash
        row.error = f"{type(exc).__name__}: {exc}"
    return row


# --- report ----------------------------------------------------------------------------------


def fmt(value: float, digits: int = 3) -> str:
    if value != value:  # NaN
        return "n/a"
    if value == float("inf"):
        return "inf"
    return f"{value:.{digits}g}"


def pct(value: float) -> str:
    return "n/a" if value != value else f"{100 * value:.3g} %"


def med(values) -> float:
    values = [v for v in values if v == v]
    return statistics.median(values) if values else float("nan")


def verdict(ok: bool | None) -> str:
    return "n/a" if ok is None else ("**pass**" if ok else "**FAIL**")


def many_cell(r: Row) -> str:
    s = fmt(r.many_s)
    return f"{s} (extrap.)" if r.many_extrapolated_from else s


def build_report(rows: list[Row], imports: dict[str, float], args, meta: dict) -> str:
    libs = list(dict.fromkeys(r.lib for r in rows))
    groups = list(dict.fromkeys(r.group for r in rows))
    ok = [r for r in rows if not r.error]

    def sel(lib: str, group: str | None = None) -> list[Row]:
        return [r for r in ok if r.lib == lib and (group is None or r.group == group)]

    dm7 = sel("dmpctl", "7-D")
    mp7 = sel("movement_primitives", "7-D")
    learn7 = med(r.learn_s for r in dm7) * 1e3
    roll7 = med(r.rollout_s for r in dm7) * 1e3
    many7 = med(r.many_s for r in dm7)

    ratios = []
    mp_by_demo = {r.demo: r for r in sel("movement_primitives")}
    for r in sel("dmpctl"):
        if r.demo in mp_by_demo:
            ratios.append((r.rmse / mp_by_demo[r.demo].rmse, r.demo))
    # Every demo must reach its moved goal: a NaN or a failed demo counts as infinitely far.
    inf = float("inf")
    moved = [
        (inf if r.error or r.moved_final != r.moved_final else r.rel(r.moved_final), r.demo)
        for r in rows
        if r.lib == "dmpctl"
    ]
    n_demos = len({r.demo for r in rows})

    def ok_if(value: float, limit: float) -> bool | None:
        return None if value != value else value <= limit

    imp = imports.get("import dmpctl", float("nan")) * 1e3
    imp_engine = imports.get("engine", float("nan")) * 1e3
    worst_ratio = max(ratios) if ratios else (float("nan"), "")
    med_ratio = med(v for v, _ in ratios)
    worst_moved = max(moved) if moved else (float("nan"), "")
    mp_roll7 = med(r.rollout_s for r in mp7) * 1e3
    mp_many7 = med(r.many_s for r in mp7)

    lines = [BEGIN, "## Core engine", ""]
    lines += [
        f"Produced by `{DOC_COMMAND}`  ",
        f"(this run: `{meta['argv']}`, {meta['date']}).",
        "",
        f"- Machine: {meta['cpu']}, {os.cpu_count()} CPUs, {platform.platform()}",
        f"- Python {platform.python_version()}, numpy {meta['versions']['numpy']}, "
        f"scipy {meta['versions']['scipy']}; BLAS: {meta['blas']}",
        f"- OpenBLAS overrides: {meta['openblas']}",
        f"- Load average (1 min): {meta['load']} (other processes inflate the timings)",
        f"- Libraries: dmpctl {meta['versions']['dmpctl']}, movement-primitives "
        f"{meta['versions']['movement-primitives']} (as installed, unpatched), "
        f"pydmps {meta['versions']['pydmps']} (defaults)",
        f"- Demos: {n_demos} from `bench/demos.py` (seeded), 1000 samples each, "
        f"{N_KERNELS} kernels; times are medians of repeated calls after a warm-up",
        "",
        "### Targets (issue 2)",
        "",
        "| target | limit | measured | result |",
        "| --- | --- | --- | --- |",
        f"| learn, 7-D demo, 1000 samples, 50 kernels (median of the 7-D demos) "
        f"| <= {T_LEARN_MS} ms | {fmt(learn7)} ms | {verdict(ok_if(learn7, T_LEARN_MS))} |",
        f"| one rollout over 1000 steps, 7-D (movement_primitives: {fmt(mp_roll7)} ms) "
        f"| <= {T_ROLLOUT_MS} ms | {fmt(roll7)} ms | {verdict(ok_if(roll7, T_ROLLOUT_MS))} |",
        f"| 1000 rollouts to different goals, 7-D (movement_primitives: {fmt(mp_many7)} s, "
        f"extrapolated) | <= {T_MANY_S} s | {fmt(many7)} s | {verdict(ok_if(many7, T_MANY_S))} |",
        f"| reproduction RMSE / movement_primitives' RMSE, median over the {len(ratios)} demos "
        f"| <= {T_RMSE_RATIO} | {fmt(med_ratio)} | {verdict(ok_if(med_ratio, T_RMSE_RATIO))} |",
        f"| same, worst demo ({worst_ratio[1]}) | <= {T_RMSE_RATIO} | {fmt(worst_ratio[0])} "
        f"| {verdict(ok_if(worst_ratio[0], T_RMSE_RATIO))} |",
        f"| final error after moving the goal by 20% of the extent, worst of {len(moved)} demos "
        f"({worst_moved[1]}) | <= {pct(T_GOAL_FRAC)} of extent | {pct(worst_moved[0])} "
        f"| {verdict(ok_if(worst_moved[0], T_GOAL_FRAC))} |",
        f"| `import dmpctl` in a fresh interpreter, beyond numpy "
        f"| <= {T_IMPORT_MS:g} ms | {fmt(imp)} ms | {verdict(ok_if(imp, T_IMPORT_MS))} |",
        f"| `import dmpctl` + engine (`dmpctl.learn`, `rollout`, `rollout_batch` resolved) "
        f"| <= {T_IMPORT_MS:g} ms | {fmt(imp_engine)} ms "
        f"| {verdict(ok_if(imp_engine, T_IMPORT_MS))} |",
        "",
    ]

    lines += [
        "### Medians per demo group",
        "",
        "Errors are relative to the demo's extent (bounding-box diagonal); the goal move is "
        "20% of the extent. (extrap.): 1000 rollouts timed as "
        f"{args.peer_subset} in a loop, times {N_GOALS // args.peer_subset}.",
        "",
        "| group | library | learn (ms) | rollout (ms) | 1000 rollouts (s) | RMSE | final error "
        "| max error | final error, goal moved |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for group in groups:
        for lib in libs:
            rs = sel(lib, group)
            if not rs:
                continue
            extrap = any(r.many_extrapolated_from for r in rs)
            many = fmt(med(r.many_s for r in rs)) + (" (extrap.)" if extrap else "")
            lines.append(
                f"| {group} | {lib} | {fmt(med(r.learn_s for r in rs) * 1e3)} "
                f"| {fmt(med(r.rollout_s for r in rs) * 1e3)} | {many} "
                f"| {pct(med(r.rel(r.rmse) for r in rs))} | {pct(med(r.rel(r.final) for r in rs))} "
                f"| {pct(med(r.rel(r.max_err) for r in rs))} "
                f"| {pct(med(r.rel(r.moved_final) for r in rs))} |"
            )
    lines.append("")

    lines += [
        "### Per demo",
        "",
        "RMSE in mm (2-D, metres) or mrad (7-D, radians); other errors relative to the extent.",
        "",
        "| demo | library | learn (ms) | rollout (ms) | 1000 rollouts (s) | RMSE | final error "
        "| max error | final error, goal moved |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        if r.error:
            lines.append(f"| {r.demo} | {r.lib} | error: {r.error} | | | | | | |")
            continue
        lines.append(
            f"| {r.demo} | {r.lib} | {fmt(r.learn_s * 1e3)} | {fmt(r.rollout_s * 1e3)} "
            f"| {many_cell(r)} | {fmt(r.rmse * 1e3)} | {pct(r.rel(r.final))} "
            f"| {pct(r.rel(r.max_err))} | {pct(r.rel(r.moved_final))} |"
        )
    lines.append("")

    lines += ["### Import cost (fresh interpreter, median of runs)", ""]
    lines += ["| statement | ms |", "| --- | --- |"]
    for stmt, label in (
        ("numpy", "`import numpy` itself"),
        ("import dmpctl", "`import dmpctl`, beyond numpy"),
        ("engine", "`import dmpctl` + `learn`, `rollout`, `rollout_batch`, beyond numpy"),
        ("movement_primitives", "`import movement_primitives.dmp`, beyond numpy"),
        ("pydmps", "`import pydmps.dmp_discrete`, beyond numpy"),
    ):
        if stmt in imports:
            lines.append(f"| {label} | {fmt(imports[stmt] * 1e3)} |")
    lines.append("")

    notes = []
    checks = [r.batch_check for r in sel("dmpctl") if r.batch_check == r.batch_check]
    if checks:
        notes.append(
            f"dmpctl `rollout_batch` vs single `rollout`, max difference over 3 goals per demo: "
            f"{fmt(max(checks))}"
        )
    for lib in libs:
        seen: dict[str, list[str]] = {}
        for r in rows:
            if r.lib == lib:
                for q in r.quirks:
                    seen.setdefault(q, []).append(r.demo)
        for q, where in seen.items():
            scope = "all demos" if len(where) == n_demos else ", ".join(where)
            notes.append(f"{lib}: {q} ({scope})")
    errors = [r for r in rows if r.error]
    for r in errors:
        notes.append(f"{r.lib} on {r.demo}: {r.error}")
    if notes:
        lines += ["### Observed during the run", ""]
        lines += [f"- {n}" for n in notes]
        lines.append("")
    lines.append(END)
    return "\n".join(lines) + "\n"


def write_section(path: Path, section: str) -> None:
    """Replace the core:begin/core:end span of path, or append it (creating the file)."""
    text = path.read_text() if path.exists() else "# Benchmark results\n\n"
    if BEGIN in text and END in text and text.index(BEGIN) < text.index(END):
        head, rest = text.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        text = head + section.rstrip("\n") + tail
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)


# --- main ------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=HERE / "results.md")
    parser.add_argument(
        "--libs", default="dmpctl,movement_primitives,pydmps", help="comma-separated adapters"
    )
    parser.add_argument(
        "--budget", type=float, default=0.5, help="seconds of repeats per timing (default 0.5)"
    )
    parser.add_argument(
        "--peer-subset",
        type=int,
        default=20,
        help="goals timed in a loop for peers, extrapolated to 1000 (default 20)",
    )
    parser.add_argument(
        "--passes",
        type=int,
        default=2,
        help="timing passes over all libraries and demos; each time is the lowest (default 2)",
    )
    parser.add_argument(
        "--blas-threads",
        type=int,
        default=1,
        help="BLAS/LAPACK threads during the timings, 0 = library default (default 1)",
    )
    parser.add_argument("--import-runs", type=int, default=9)
    parser.add_argument("--quick", action="store_true", help="short budgets, for a smoke test")
    parser.add_argument("--keep-openblas-env", action="store_true")
    args = parser.parse_args(argv)
    reexec_without_openblas_env(args.keep_openblas_env)
    if args.quick:
        args.budget, args.peer_subset, args.import_runs, args.passes = 0.05, 4, 3, 1

    from demos import make_demos
    from peers import ADAPTERS

    names = [s.strip() for s in args.libs.split(",") if s.strip()]
    unknown = [s for s in names if s not in ADAPTERS]
    if unknown:
        parser.error(f"unknown libraries {unknown}; known: {list(ADAPTERS)}")
    demos = make_demos()

    load_before = os.getloadavg()[0]
    if load_before > 0.5:
        print(
            f"warning: load average {load_before:.2f} before the run; other processes on this "
            "machine will inflate the timings",
            file=sys.stderr,
        )
    results: dict[tuple[str, str], Row] = {}
    with warnings.catch_warnings(), np.errstate(all="ignore"), blas_threads(args.blas_threads):
        warnings.simplefilter("ignore", RuntimeWarning)
        for p in range(args.passes):
            for name in names:
                for i, demo in enumerate(demos):
                    key = (name, demo.name)
                    row = bench_one(ADAPTERS[name], demo, i, args, results.get(key))
                    results[key] = row
                    status = row.error or (
                        f"learn {row.learn_s * 1e3:.3g} ms, rollout {row.rollout_s * 1e3:.3g} ms,"
                        f" 1000 rollouts {row.many_s:.3g} s, RMSE {row.rel(row.rmse):.2e} of extent"
                    )
                    print(
                        f"pass {p + 1}/{args.passes} {name:20s} {demo.name:16s} {status}",
                        file=sys.stderr,
                        flush=True,
                    )
    rows = list(results.values())

    statements = {
        "numpy": "import numpy",
        "import dmpctl": "import dmpctl",
        "engine": "import dmpctl\ndmpctl.learn, dmpctl.rollout, dmpctl.rollout_batch",
        "movement_primitives": "import movement_primitives.dmp",
        "pydmps": "import pydmps.dmp_discrete",
    }
    imports: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="dmpctl-bench-pycache-") as pycache:
        for key, stmt in statements.items():
            if key in ("import dmpctl", "engine") and "dmpctl" not in names:
                continue
            if key in ("movement_primitives", "pydmps") and key not in names:
                continue
            try:
                imports[key] = import_cost(stmt, args.import_runs, pycache)
            except subprocess.CalledProcessError as exc:
                print(f"import timing of {key!r} failed: {exc.stderr}", file=sys.stderr)

    exe = Path(sys.executable)
    try:
        exe = exe.relative_to(ROOT)
    except ValueError:
        pass
    script = Path(sys.argv[0]).resolve()
    try:
        script = script.relative_to(ROOT)
    except ValueError:
        pass
    meta = {
        "argv": shlex.join([str(exe), str(script), *sys.argv[1:]]),
        "date": time.strftime("%Y-%m-%d %H:%M %Z"),
        "cpu": cpu_model(),
        "load": f"{load_before:.2f} before the run, {os.getloadavg()[0]:.2f} after",
        "blas": blas_info(args.blas_threads),
        "openblas": openblas_note(args.keep_openblas_env),
        "versions": versions(),
    }
    report = build_report(rows, imports, args, meta)
    write_section(args.out, report)
    print(report)
    print(f"wrote the core section of {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
