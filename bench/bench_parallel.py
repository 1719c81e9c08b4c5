"""Scale-out benchmark (issue 10): ``learn --each`` and ``generalize``, serial and on Dask.

Run with a Python that has dmpctl and Dask (``pip install -e ".[cluster]"``)::

    python bench/bench_parallel.py

Measures, as a user runs them (wall time of the ``dmpctl`` command, start-up
and, for ``--workers 2``, the start of the local cluster included):

* ``dmpctl learn --each`` over 5,000 demonstration files (7-D joint-space
  reaches, 4 s at 500 Hz: 2,000 samples each), serially and with ``--workers 2``;
* ``dmpctl generalize arm_reach`` (the shipped 7-D reach, 401 steps) over a
  1000 x 1000 grid of goals, summary only, serially and with ``--workers 2``;
* the same two jobs through ``--scheduler`` on a cluster of 1 and of 2 workers
  started here (so without the cluster's start-up), which fits the model
  ``T(N) = B + W / N`` (B: what the client does alone, W: the work that
  spreads, per-task overheads included), and the per-task overhead itself
  (no-op tasks), the cluster's start-up and shut-down;
* a sweep of ``--chunk-size`` for both jobs, to check the default.

Outputs are checked against the serial run (the library record by record, the
summary byte for byte). This machine is shared: before each timing the
benchmark waits until the other processes use less than ``--max-busy`` of the
CPUs (sampled over a second), records the load average, and retries a timing
during which other processes took more than ``--max-foreign`` of the run's CPU
time. Writes the ``parallel`` section of bench/results.md (``--no-write``: print only).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
BEGIN, END = "<!-- parallel:begin -->", "<!-- parallel:end -->"
EPOCH = "1700000000"
GRID = 1000  # goals per axis: 1000 x 1000 = 1,000,000


def dmpctl_exe() -> str:
    exe = Path(sys.executable).with_name("dmpctl")
    return str(exe) if exe.exists() else (shutil.which("dmpctl") or "dmpctl")


# -- load control -----------------------------------------------------------------------------


def cpu_busy() -> float:
    """CPU seconds the whole machine has spent busy so far (all CPUs together)."""
    with open("/proc/stat") as f:
        fields = [int(v) for v in f.readline().split()[1:]]
    idle = fields[3] + fields[4]
    return (sum(fields[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def our_cpu() -> tuple[float, dict[int, float]]:
    """CPU seconds of this process, its reaped children, and each live descendant."""
    import psutil

    total = 0.0
    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):
        r = resource.getrusage(who)
        total += r.ru_utime + r.ru_stime
    live = {}
    for p in psutil.Process().children(recursive=True):
        try:
            t = p.cpu_times()
            live[p.pid] = t.user + t.system
        except psutil.Error:
            pass
    return total, live


def cpu_since(before: tuple[float, dict[int, float]]) -> float:
    """Our CPU seconds since ``before`` (:func:`our_cpu`), a local cluster's workers included."""
    total, live = our_cpu()
    t0, live0 = before
    return total - t0 + sum(v - live0.get(pid, 0.0) for pid, v in live.items())


def self_cpu() -> float:
    """CPU seconds of this process: with a :class:`Cluster` running, its scheduler's."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def wait_quiet(max_busy: float, timeout: float) -> dict:
    """Wait until other processes use < max_busy of the CPUs; the load when it started."""
    n = os.cpu_count() or 1
    deadline = time.monotonic() + timeout
    while True:
        b0 = cpu_busy()
        time.sleep(1.0)
        busy = (cpu_busy() - b0) / n
        if busy < max_busy or time.monotonic() > deadline:
            return {"load": os.getloadavg()[0], "busy": busy}
        print(f"  waiting: the machine is {busy:.0%} busy", file=sys.stderr)


def timed(cmd: list[str], args, env: dict | None = None, fresh: Path | None = None) -> dict:
    """Wall time of ``cmd`` on a quiet machine, retried when others took CPU meanwhile.

    ``fresh``: a file removed before each attempt (the library ``learn`` writes).
    """
    for attempt in range(args.retries + 1):
        if fresh is not None:
            fresh.unlink(missing_ok=True)
        quiet = wait_quiet(args.max_busy, args.wait)
        c0, b0, s0 = our_cpu(), cpu_busy(), self_cpu()
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        # the command and what it reaped (not a --scheduler cluster's workers): the client
        client = r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime
        sched = self_cpu() - s0  # this process idles meanwhile: the scheduler's threads
        ours, total = cpu_since(c0), cpu_busy() - b0
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd[:4])} ... failed ({p.returncode}): {p.stderr}")
        foreign = max(0.0, total - ours)
        out = {"wall": wall, "cpu": ours, "client_cpu": client, "foreign": foreign, **quiet}
        out["sched_cpu"] = sched
        out["workers_cpu"] = max(0.0, ours - client - sched)
        out["attempts"] = attempt + 1
        if foreign <= args.max_foreign * max(total, 1e-9) or attempt == args.retries:
            return out
        print(f"  retry: other processes took {foreign:.1f} CPU-s", file=sys.stderr)
    return out


# -- data -------------------------------------------------------------------------------------


def write_reaches(folder: Path, n: int, n_samples: int, seed: int = 0) -> list[str]:
    """``n`` 7-D joint-space reaches (minimum jerk plus a smooth detour per joint), CSV."""
    stamp = folder / f".complete-{n}-{n_samples}-{seed}"
    paths = [str(folder / f"reach_{i:05d}.csv") for i in range(n)]
    if stamp.exists():
        return paths
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    header = "t," + ",".join(f"j{k}" for k in range(1, 8)) + "\n"
    t = np.linspace(0.0, 4.0, n_samples)
    u = t / 4.0
    mj = 10 * u**3 - 15 * u**4 + 6 * u**5
    for p in paths:
        x0, g = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
        amp, k = rng.uniform(0.02, 0.2, 7), rng.integers(1, 4, 7)
        y = (
            x0
            + (g - x0) * mj[:, None]
            + amp * np.sin(k * np.pi * mj[:, None]) * np.sin(np.pi * mj[:, None])
        )
        rows = np.column_stack([t, y]).tolist()
        with open(p, "w") as f:
            f.write(header)
            f.write("".join(",".join(map(repr, r)) + "\n" for r in rows))
    stamp.touch()
    return paths


def same_library(a: Path, b: Path) -> bool:
    from dmpctl.storage import Library

    la, lb = Library(a), Library(b)
    return la.names() == lb.names() and all(la.get(n) == lb.get(n) for n in la.names())


# -- the cluster's own costs ------------------------------------------------------------------


def _noop(i: int) -> int:
    return i


def cluster_costs(n_tasks: int) -> dict:
    """Start-up, per-task overhead (no-op tasks, 2 workers) and shut-down of a LocalCluster."""
    from dmpctl.parallel import ClusterSpec, open_runner

    t0 = time.perf_counter()
    with open_runner(ClusterSpec(workers=2)) as runner:
        t1 = time.perf_counter()
        list(runner.map(_noop, [(i,) for i in range(200)]))  # warm up
        t2 = time.perf_counter()
        list(runner.map(_noop, [(i,) for i in range(n_tasks)]))
        t3 = time.perf_counter()
    t4 = time.perf_counter()
    return {"start": t1 - t0, "per_task": (t3 - t2) / n_tasks, "close": t4 - t3}


class Cluster:
    """A LocalCluster of ``n`` one-thread workers for ``--scheduler`` runs."""

    def __init__(self, n: int) -> None:
        import logging

        import dask
        import distributed

        from dmpctl.parallel import LOCAL_CLUSTER_CONFIG

        with dask.config.set(LOCAL_CLUSTER_CONFIG):  # as the clusters dmpctl starts
            self.cluster = distributed.LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.CRITICAL,
            )
        self.address = self.cluster.scheduler_address

    def __enter__(self) -> Cluster:
        return self

    def __exit__(self, *exc) -> None:
        self.cluster.close()


# -- the benchmark ----------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--files", type=int, default=5000)
    ap.add_argument("--samples", type=int, default=2000, help="samples per demonstration")
    ap.add_argument("--grid", type=int, default=GRID, help="goals per axis (grid x grid goals)")
    ap.add_argument("--max-busy", type=float, default=0.10)
    ap.add_argument("--max-foreign", type=float, default=0.05)
    ap.add_argument("--wait", type=float, default=900.0, help="longest wait for a quiet machine")
    ap.add_argument("--retries", type=int, default=3)
    ap.add_argument("--no-sweep", action="store_true", help="skip the --chunk-size sweeps")
    ap.add_argument("--data", type=Path, default=Path(tempfile.gettempdir()) / "dmpctl-bench")
    ap.add_argument("--out", type=Path, default=HERE / "results.md")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--resume", action="store_true", help="keep the timings saved in --data")
    ap.add_argument(
        "--parquet",
        action="store_true",
        help="only the Parquet folder outputs (issue 20): their own section",
    )
    ap.add_argument(
        "--out-grid", type=int, default=100, help="goals per axis of the -o DIR/ job (n x n)"
    )
    args = ap.parse_args(argv)
    if args.parquet:
        return parquet_main(args)

    import dmpctl.parallel as P

    exe = dmpctl_exe()
    env = {**os.environ, "SOURCE_DATE_EPOCH": EPOCH}
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    shipped = REPO / "library" / "primitives.h5"
    print(f"writing {args.files} demonstrations ...", file=sys.stderr)
    files = write_reaches(args.data / f"reaches-{args.samples}", args.files, args.samples)
    saved = args.data / "bench_parallel.json"
    res: dict = json.loads(saved.read_text()) if args.resume and saved.exists() else {}
    res.setdefault("load_start", os.getloadavg()[0])

    def save() -> None:
        saved.write_text(json.dumps(res, indent=1, default=str))

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        lib = str(shipped)
        learn = [exe, "learn", "--each", *files, "--library"]
        grid = [
            f"panda_joint1=-0.5:0.5:{args.grid}",
            f"panda_joint2=-0.5:0.5:{args.grid}",
        ]
        gen = [exe, "generalize", "--library", lib, "arm_reach"]
        gen += ["--goal-grid", grid[0], "--goal-grid", grid[1], "--summary"]

        def run_learn(tag, *extra):
            out = tmp / f"{tag}.h5"
            print(f"learn {tag} ...", file=sys.stderr)
            return out, timed([*learn, str(out), *extra], args, env, fresh=out)

        def run_gen(tag, *extra):
            out = tmp / f"{tag}.csv"
            print(f"generalize {tag} ...", file=sys.stderr)
            return out, timed([*gen, str(out), *extra], args, env)

        if "costs" not in res:
            res["costs"] = cluster_costs(2000)
            save()
        if "learn_same" not in res:
            ls, res["learn_serial"] = run_learn("serial")
            lw, res["learn_w2"] = run_learn("w2", "--workers", "2")
            res["learn_same"] = same_library(ls, lw)
            save()
        if "gen_same" not in res:
            gs, res["gen_serial"] = run_gen("serial")
            gw, res["gen_w2"] = run_gen("w2", "--workers", "2")
            res["gen_same"] = gs.read_bytes() == gw.read_bytes()
            save()
        n_goals = args.grid**2
        res["learn_chunk"] = P._per_task(args.files, 2, P.FILES_PER_TASK)
        res["gen_chunk"] = P.runs_per_task(n_goals, 2)
        for n in (1, 2):
            if f"learn_d{n}" in res and f"gen_d{n}" in res:
                continue
            with Cluster(n) as c:
                # untimed: the workers import dmpctl's learning and rollout code once
                warm = tmp / "warm.h5"
                warm.unlink(missing_ok=True)
                subprocess.run(
                    [exe, "learn", "--each", *files[:4], "--library", str(warm)]
                    + ["--scheduler", c.address],
                    check=True,
                    capture_output=True,
                    env=env,
                )
                subprocess.run(
                    [exe, "generalize", "--library", lib, "arm_reach", "--goal-grid"]
                    + ["panda_joint1=0:1:8", "--scheduler", c.address],
                    check=True,
                    capture_output=True,
                    env=env,
                )
                for job, run_job in (("learn", run_learn), ("gen", run_gen)):
                    key = f"{job}_d{n}"
                    if key not in res:
                        res[key] = run_job(f"d{n}", "--scheduler", c.address)[1]
                        save()
        if not args.no_sweep:
            sweeps = (("learn", run_learn, (4, 64)), ("gen", run_gen, (2048, 65536)))
            for job, run_job, sizes in sweeps:
                for k in sizes:
                    key = f"sweep_{job}_{k}"
                    if key not in res:
                        res[key] = run_job(f"c{k}", "--workers", "2", "--chunk-size", str(k))[1]
                        save()
    res["load_end"] = os.getloadavg()[0]
    res["args"] = {"files": args.files, "samples": args.samples, "goals": args.grid**2}
    section = render(res)
    print(section)
    print(json.dumps(res, indent=1, default=str), file=sys.stderr)
    if not args.no_write:
        write_section(args.out, section)
    return 0


def model(t1: float, t2: float, n_tasks: int, per_task: float) -> dict:
    """Fit ``T(N) = B + W / N`` to 1 and 2 workers; W includes n_tasks x per_task."""
    W = 2 * (t1 - t2)
    B = t1 - W
    return {"B": B, "W": W, "overhead": n_tasks * per_task}


def render(r: dict) -> str:
    a = r["args"]
    c = r["costs"]
    lines = [BEGIN, "## Scale-out (issue 10)", ""]
    lines += [
        f"Produced by `python bench/bench_parallel.py` on "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: wall times of the installed "
        "`dmpctl` command (start-up included; `--workers 2` includes starting and stopping "
        f"the local cluster), 2 cores. Load average {r['load_start']:.2f} at the start, "
        f"{r['load_end']:.2f} at the end; each timing waited for the other processes to use "
        "< 10% of the CPUs, and the table gives the CPU time others took during it.",
        "",
        "| job | serial | `--workers 2` | speed-up | target | outputs | our CPU | others' CPU |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for key, label, same in (
        (
            "learn",
            f"`learn --each`, {a['files']:,} files (7-D, {a['samples']:,} samples)",
            "learn_same",
        ),
        ("gen", f"`generalize arm_reach`, {a['goals']:,} goals, summary only", "gen_same"),
    ):
        s, w = r[f"{key}_serial"], r[f"{key}_w2"]
        sp = s["wall"] / w["wall"]
        lines.append(
            f"| {label} | {s['wall']:.1f} s | {w['wall']:.1f} s | {sp:.2f}x | >= 1.7x "
            f"{'met' if sp >= 1.7 else '**missed**'} | "
            f"{'identical' if r[same] else '**differ**'} | "
            f"{s['cpu']:.1f} / {w['cpu']:.1f} s | {s['foreign']:.1f} / {w['foreign']:.1f} s |"
        )
    lines += [
        "",
        f"Local cluster: start {c['start']:.2f} s, stop {c['close']:.2f} s; per-task overhead "
        f"{c['per_task'] * 1e3:.2f} ms (2,000 no-op tasks through the runner, 2 workers). "
        f"Default chunk sizes for these jobs: {r['learn_chunk']} files per learn task "
        f"(`FILES_PER_TASK`), {r['gen_chunk']:,} runs per generalize task (`RUNS_PER_TASK`).",
        "",
    ]
    sweep_l = {int(k.rsplit("_", 1)[1]): v for k, v in r.items() if k.startswith("sweep_learn_")}
    sweep_g = {int(k.rsplit("_", 1)[1]): v for k, v in r.items() if k.startswith("sweep_gen_")}
    if sweep_l and sweep_g:
        sl = ", ".join(f"{k}: {v['wall']:.1f} s" for k, v in sorted(sweep_l.items()))
        sg = ", ".join(f"{k:,}: {v['wall']:.1f} s" for k, v in sorted(sweep_g.items()))
        lines += [
            f"`--chunk-size` sweep with `--workers 2`: learn {sl} (default "
            f"{r['learn_chunk']}: {r['learn_w2']['wall']:.1f} s); generalize {sg} (default "
            f"{r['gen_chunk']:,}: {r['gen_w2']['wall']:.1f} s). Hence the defaults: at "
            "most 16 files or 16,384 runs per task, so that the per-task overhead is under 1% "
            "of a task while a job still has at least 4 tasks per worker to balance; much "
            "smaller chunks pay the overhead (and the client's share of each task) many "
            "times, larger ones gain little and balance worse on more workers.",
            "",
        ]
    lines += [
        "### A larger cluster",
        "",
        "Through `--scheduler` on a running cluster of 1 and of 2 workers (no start-up), the "
        "model `T(N) = B + W / N` gives B, what the client does alone (command start-up, "
        "reading the inputs, the library write or the output file, gathering), and W, the "
        "work that spreads over the workers (per-task overheads included). A cluster of N "
        "workers then takes about `B + W / N` (+ its start-up with `--workers N`), and the "
        "speed-up over the serial run is bounded by `T(serial) / B`.",
        "",
        "| job | T(1 worker) | T(2 workers) | B | W | tasks x overhead | T(8) | T(32) | limit |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for key, label, n_tasks in (
        ("learn", "learn", -(-a["files"] // r["learn_chunk"])),
        ("gen", "generalize", -(-a["goals"] // r["gen_chunk"])),
    ):
        t1, t2 = r[f"{key}_d1"]["wall"], r[f"{key}_d2"]["wall"]
        m = model(t1, t2, n_tasks, c["per_task"])
        serial = r[f"{key}_serial"]["wall"]
        t8, t32 = m["B"] + m["W"] / 8, m["B"] + m["W"] / 32
        lines.append(
            f"| {label} | {t1:.1f} s | {t2:.1f} s | {m['B']:.1f} s | {m['W']:.1f} s | "
            f"{n_tasks} x {c['per_task'] * 1e3:.1f} ms = {m['overhead']:.1f} s | "
            f"{t8:.1f} s ({serial / t8:.1f}x) | {t32:.1f} s ({serial / t32:.1f}x) | "
            f"{serial / max(m['B'], 1e-9):.1f}x |"
        )
    lines += ["", END]
    return "\n".join(lines) + "\n"


def write_section(path: Path, section: str, markers: tuple[str, str] = (BEGIN, END)) -> None:
    """Replace the ``parallel`` section of ``path`` (or append it), leaving the rest alone."""
    begin, end = markers
    text = path.read_text() if path.exists() else ""
    if begin in text and end in text and text.index(begin) < text.index(end):
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = head + section.rstrip("\n") + tail
    else:
        text = text.rstrip("\n") + ("\n\n" if text else "") + section
    path.write_text(text)


# -- Parquet folder outputs (issue 20) ---------------------------------------------------------

PQ_BEGIN, PQ_END = "<!-- parallel-parquet:begin -->", "<!-- parallel-parquet:end -->"


def same_dataset(a: Path, b: Path) -> bool:
    """Whether two Parquet folder outputs hold the same rows (pyarrow.dataset, every column)."""
    import pyarrow.dataset as ds

    return ds.dataset(a).to_table().equals(ds.dataset(b).to_table())


#: Others' CPU time, as a fraction of the run's, beyond which a wall-time fit is not shown.
FOREIGN_LIMIT = 0.10


def parquet_main(args) -> int:
    """``--summary DIR/`` over grid x grid goals, ``-o DIR/`` over out_grid^2 goals and
    ``learn --each`` over ``files`` files into a folder library: serially, and through
    --scheduler on clusters of 1 and 2 workers (the model's fit), each also with a tiny
    input on 2 workers (the client's start-up)."""
    exe = dmpctl_exe()
    env = {**os.environ, "SOURCE_DATE_EPOCH": EPOCH}
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    lib = str(REPO / "library" / "primitives.h5")
    args.data.mkdir(parents=True, exist_ok=True)
    files = write_reaches(args.data / f"reaches-{args.samples}", args.files, args.samples)
    saved = args.data / "bench_parallel_parquet.json"
    res: dict = json.loads(saved.read_text()) if args.resume and saved.exists() else {}
    res.setdefault("load_start", os.getloadavg()[0])
    sizes = {"summary": args.grid, "runs": args.out_grid, "learn": args.files}

    def command(job: str, out: Path, size: int, *extra) -> list[str]:
        if job == "learn":
            return [exe, "learn", "--each", *files[:size], "--library", f"{out}/", *extra]
        grid = [f"panda_joint1=-0.5:0.5:{size}", f"panda_joint2=-0.5:0.5:{size}"]
        cmd = [exe, "generalize", "--library", lib, "arm_reach"]
        option = "--summary" if job == "summary" else "-o"
        return cmd + ["--goal-grid", grid[0], "--goal-grid", grid[1], option, f"{out}/", *extra]

    def same(job: str, a: Path, b: Path) -> bool:
        return same_library(a, b) if job == "learn" else same_dataset(a, b)

    with tempfile.TemporaryDirectory(dir=args.data) as tmp:
        tmp = Path(tmp)
        done = all(f"{job}_d{n}" in res for job in sizes for n in (1, 2))
        for job, size in sizes.items():  # the serial outputs are the reference of every comparison
            if not done:
                print(f"{job} serial ...", file=sys.stderr)
                t = timed(command(job, tmp / f"{job}_serial", size), args, env)
                res.setdefault(f"{job}_serial", t)
        if "sched_idle" not in res:
            with Cluster(2) as c:
                res["sched_idle"] = idle_scheduler(IDLE_SECONDS)
        for key, code in IMPORTS.items():  # the start-up's parts outside dmpctl, alone
            if key not in res:
                res[key] = timed([sys.executable, "-c", code], args, env)
        for n in (1, 2):
            if all(f"{job}_d{n}" in res for job in sizes):
                continue
            with Cluster(n) as c:
                for job in sizes:  # untimed: the workers import what the tasks need
                    warm = command(job, tmp / "warm", 2 if job != "learn" else 4)
                    subprocess.run(
                        [*warm, "--scheduler", c.address], check=True, env=env, capture_output=True
                    )
                    shutil.rmtree(tmp / "warm")
                for job, size in sizes.items():
                    print(f"{job} on {n} worker(s) ...", file=sys.stderr)
                    out = tmp / f"{job}_d{n}"
                    res[f"{job}_d{n}"] = timed(
                        command(job, out, size, "--scheduler", c.address), args, env
                    )
                    res[f"{job}_d{n}_same"] = same(job, tmp / f"{job}_serial", out)
                    res[f"{job}_d{n}_parts"] = len(list(out.glob("*-*.*")))
                    res[f"{job}_d{n}_bytes"] = sum(p.stat().st_size for p in out.iterdir())
                    shutil.rmtree(out)
                    if n == 2:  # the same command on a tiny input: the client's start-up
                        tiny = command(job, tmp / "tiny", 2 if job != "learn" else 4)
                        res[f"{job}_start"] = timed([*tiny, "--scheduler", c.address], args, env)
                        shutil.rmtree(tmp / "tiny")
            saved.write_text(json.dumps(res, indent=1, default=str))
    res["load_end"] = os.getloadavg()[0]
    res["args"] = {"goals": args.grid**2, "out_goals": args.out_grid**2, "files": args.files}
    section = render_parquet(res)
    print(section)
    if not args.no_write:
        write_section(args.out, section, (PQ_BEGIN, PQ_END))
    return 0


#: The interpreter alone, and with what every cluster command imports (CPU time of each).
IMPORTS = {
    "import_none": "pass",
    "import_base": "import numpy, h5py, click",
    "import_distributed": "import distributed",
}

#: Seconds over which the CPU time of an idle scheduler (2 workers) is measured.
IDLE_SECONDS = 10.0


def idle_scheduler(seconds: float) -> float:
    """CPU seconds per second that this process (a :class:`Cluster`'s scheduler) takes idle:
    heart-beats and monitors, paid whatever the client does, as long as the job runs."""
    s0, t0 = self_cpu(), time.perf_counter()
    time.sleep(seconds)
    return (self_cpu() - s0) / (time.perf_counter() - t0)


def sched_share(run: dict, idle: float) -> float:
    """The scheduler's CPU time during ``run`` beyond what it takes idle meanwhile."""
    return max(0.0, run["sched_cpu"] - idle * run["wall"])


def cpu_model(r: dict, job: str) -> dict:
    """The client's share from CPU times: ``B = client + the scheduler's work beyond idle``
    and ``W = workers`` on 2 workers; ``T(N) = B + W / N`` (a quiet machine, waits aside)."""
    d2, start = r[f"{job}_d2"], r[f"{job}_start"]
    B = d2["client_cpu"] + sched_share(d2, r["sched_idle"])
    W = d2["workers_cpu"]
    serial = r[f"{job}_serial"]["client_cpu"]
    t32 = B + W / 32
    return {
        "B": B,
        "W": W,
        "start": start["client_cpu"] + sched_share(start, r["sched_idle"]),
        "t32": t32,
        "speedup32": serial / t32,
        "serial": serial,
    }


def render_parquet(r: dict) -> str:
    a = r["args"]
    lines = [PQ_BEGIN, "### Folder outputs: the workers write Parquet parts (issue 20)", ""]
    lines += [
        f"Produced by `python bench/bench_parallel.py --parquet --files {a['files']}` on "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, 2 cores; load average "
        f"{r['load_start']:.2f} at the start, {r['load_end']:.2f} at the end. `generalize "
        "arm_reach` (7-D, 401 steps) over a grid of goals, each task writing its own part "
        "into the output folder and the client only the manifest, and `learn --each` into "
        "a folder library (each task writes its records into a segment of the library "
        "folder, the segments are merged on the workers, and the client lists them in one "
        "manifest write: docs/library-format.md): "
        "serially, and through `--scheduler` on a running cluster of 1 and of 2 workers "
        "(started by the benchmark: its scheduler runs in the benchmark's process).",
        "",
        "**The client's share, from CPU times** (2 workers): `client` is the CPU time of the "
        "`dmpctl` command; `scheduler` that of the benchmark's process meanwhile (the "
        "scheduler's threads), and `beyond idle` what is left of it after what the idle "
        f"scheduler takes anyway ({r['sched_idle'] * 1e3:.0f} ms a second, measured over "
        f"{IDLE_SECONDS:.0f} s: heart-beats and monitors, for as long as a job runs); B is "
        "`client` + `beyond idle`. `start-up` is B of the same command on a tiny input "
        "(2 x 2 goals, 4 files): interpreter, imports (`import distributed` alone is most "
        "of it), connecting. W is the workers' CPU time. `T(32) = B + W / 32` and its "
        "speed-up over the serial run's CPU time predict a quiet cluster of 32 workers "
        "(waits aside).",
        "",
        "| job | serial CPU | client | scheduler | beyond idle | B | start-up | "
        "B - start-up | W | T(32) | speed-up (32) | outputs |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    jobs = (
        ("summary", f"`--summary DIR/`, {a['goals']:,} goals"),
        ("runs", f"`-o DIR/`, {a['out_goals']:,} goals x 401 samples"),
        ("learn", f"`learn --each`, {a['files']:,} files, `--library DIR/`"),
    )
    for job, label in jobs:
        m, d2 = cpu_model(r, job), r[f"{job}_d2"]
        same = r[f"{job}_d1_same"] and r[f"{job}_d2_same"]
        size = f"{r[f'{job}_d2_parts']} files, {r[f'{job}_d2_bytes'] / 1e6:.0f} MB"
        lines.append(
            f"| {label} ({size}) | {m['serial']:.1f} s | {d2['client_cpu']:.2f} s | "
            f"{d2['sched_cpu']:.2f} s | {sched_share(d2, r['sched_idle']):.2f} s | "
            f"{m['B']:.2f} s | {m['start']:.2f} s | "
            f"{m['B'] - m['start']:.2f} s | {m['W']:.1f} s | {m['t32']:.2f} s | "
            f"{m['speedup32']:.1f}x | {'identical' if same else '**differ**'} |"
        )
    cpu = {k: r[k]["client_cpu"] for k in IMPORTS}
    lines += [
        "",
        f"The start-up alone (CPU time of a fresh interpreter, same run): `python -c pass` "
        f"{cpu['import_none']:.2f} s, `import numpy, h5py, click` {cpu['import_base']:.2f} s, "
        f"`import distributed` {cpu['import_distributed']:.2f} s; so of each command's "
        f"start-up, {cpu['import_distributed'] - cpu['import_none']:.2f} s is importing Dask's "
        "client, which dmpctl does not control.",
    ]
    lines += [
        "",
        "**Wall times** and the fit of `T(N) = B + W / N` to the 1- and 2-worker runs; "
        "`others' CPU`: what other processes took during the serial, 1-worker and 2-worker "
        f"runs. Where it exceeds {FOREIGN_LIMIT:.0%} of a run's CPU time the fit measures the "
        "machine's load, not dmpctl, and is not shown.",
        "",
        "| job | serial | T(1 worker) | T(2 workers) | speed-up (2) | B | W | T(32) | "
        "speed-up (32) | others' CPU |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for job, label in jobs:
        runs = [r[f"{job}_{k}"] for k in ("serial", "d1", "d2")]
        s, t1, t2 = (x["wall"] for x in runs)
        loaded = any(x["foreign"] > FOREIGN_LIMIT * (x["cpu"] + x["foreign"]) for x in runs)
        m = model(t1, t2, 0, 0.0)
        t32 = m["B"] + m["W"] / 32
        fit = (
            "- (load) | - | - | -"
            if loaded
            else f"{m['B']:.2f} s | {m['W']:.1f} s | {t32:.2f} s | {s / t32:.1f}x"
        )
        foreign = ", ".join(f"{x['foreign']:.1f}" for x in runs)
        lines.append(
            f"| {label} | {s:.1f} s | {t1:.1f} s | {t2:.1f} s | {s / t2:.2f}x | {fit} | "
            f"{foreign} s |"
        )
    lines += ["", PQ_END]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
