"""Rhythmic and Cartesian DMPs side by side with their peers.

Run from the benchmark environment (see bench/README.md)::

    bash bench/setup_env.sh && .bench-venv/bin/python bench/bench_kinds.py

* Rhythmic: dmpctl's ``learn_rhythmic`` / ``rollout_rhythmic`` against pydmps 0.2's
  ``DMPs_rhythmic`` (movement-primitives has no rhythmic DMP), on the sample wiping demo
  and two seeded synthetic periodic demos (one of them noisy).
* Cartesian: dmpctl's ``learn_cartesian`` / ``rollout_cartesian`` against
  movement-primitives 0.9.1's ``CartesianDMP`` (pydmps has no Cartesian DMP), on the
  sample pose demo (a 200 degree turn) and two seeded synthetic pose demos (90 and 150
  degrees).

For each it measures the learn time, the time of one rollout over 1000 steps, the
reproduction accuracy and (Cartesian) the final errors after a new goal pose. It writes the
section between ``<!-- kinds:begin -->`` and ``<!-- kinds:end -->`` of bench/results.md
(leaving the rest of the file alone) and prints the same Markdown.

Peers are used as installed, with their documented entry points; what had to be done to put
them on the demo's grid is listed under "Peer quirks" in the output.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import os
import platform
import shlex
import statistics
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SAMPLES = ROOT / "sample_data"
BEGIN, END = "<!-- kinds:begin -->", "<!-- kinds:end -->"
DOC_COMMAND = "bash bench/setup_env.sh && .bench-venv/bin/python bench/bench_kinds.py"

N_KERNELS = 50
N_STEPS = 1000  # rollout length for the timings
T_CART_ROLLOUT_MS = 1.0  # issue 6: Cartesian rollout over 1000 steps <= 1 ms


# --- environment and timing ------------------------------------------------------------------


def blas_threads(n: int):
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


def versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {}
    for dist in ("dmpctl", "movement-primitives", "pydmps", "numpy", "scipy"):
        try:
            out[dist] = md.version(dist)
        except md.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def median_time(fn, budget_s: float, min_reps: int = 5, max_reps: int = 200) -> float:
    """Median wall time of fn() in seconds after one warm-up call."""
    fn()
    times: list[int] = []
    enabled = gc.isenabled()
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
        if enabled:
            gc.enable()
    return statistics.median(times) * 1e-9


# --- demos -----------------------------------------------------------------------------------


@dataclass
class RhythmicDemo:
    name: str
    t: np.ndarray
    y: np.ndarray  # (n, d) as recorded
    truth: np.ndarray  # (n, d) noise-free
    period: float  # the true period, seconds
    note: str


def _min_jerk(u):
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def rhythmic_demos() -> list[RhythmicDemo]:
    from dmpctl.io import read_demos

    wipe = read_demos(str(SAMPLES / "wiping.csv"))[0]
    demos = [
        RhythmicDemo(
            "wiping (sample)", wipe.t, wipe.y, wipe.y, 1.25, "2-D, 6 cycles of 1.25 s, 100 Hz"
        )
    ]
    rng = np.random.default_rng([6, 1])
    t = np.arange(0.0, 8 * 0.9, 1 / 200)
    w = 2 * np.pi / 0.9
    y = np.zeros((t.size, 3))
    for d in range(3):
        for k in range(1, 5):
            y[:, d] += rng.uniform(0.02, 0.08) / k * np.sin(k * w * t + rng.uniform(0, 2 * np.pi))
    y += [0.4, 0.0, 0.3]
    demos.append(
        RhythmicDemo("stir-3d", t, y, y, 0.9, "3-D, 4 harmonics, 8 cycles of 0.9 s, 200 Hz")
    )
    noisy = wipe.y + rng.normal(0.0, 5e-4, wipe.y.shape)
    demos.append(
        RhythmicDemo(
            "wiping + 0.5 mm noise", wipe.t, noisy, wipe.y, 1.25, "the sample with white noise"
        )
    )
    return demos


@dataclass
class PoseDemo:
    name: str
    t: np.ndarray
    y: np.ndarray  # (n, 7): x y z qw qx qy qz, continuous sign
    note: str


def pose_demos() -> list[PoseDemo]:
    from dmpctl.core import quaternion as Q
    from dmpctl.io import read_demos

    ee = read_demos(str(SAMPLES / "ee_pose.csv"))[0]
    y = ee.y.copy()
    y[:, 3:] = Q.make_continuous(y[:, 3:])
    demos = [PoseDemo("ee_pose (sample)", ee.t, y, "turns 200 deg about z, 361 samples")]
    rng = np.random.default_rng([6, 2])
    for angle, wobble in ((90.0, 0.0), (150.0, 0.3)):
        t = np.linspace(0.0, 3.0, 1000)
        s = _min_jerk(t / 3.0)[:, None]
        start = rng.uniform(-0.3, 0.3, 3) + [0.4, 0.0, 0.4]
        pos = start + s * rng.uniform(-0.2, 0.2, 3) + 0.05 * np.sin(np.pi * s) * [0, 0, 1]
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        side = np.cross(axis, rng.normal(size=3))
        side /= np.linalg.norm(side)
        rot = s * np.radians(angle) * axis + wobble * np.sin(np.pi * s) ** 2 * side
        q0 = Q.qnormalize(rng.normal(size=4))
        q = Q.make_continuous(Q.qmul(Q.from_rotation_vector(rot), q0))
        demos.append(
            PoseDemo(
                f"turn-{angle:.0f}",
                t,
                np.hstack([pos, q]),
                f"{angle:.0f} deg turn" + (" with a detour" if wobble else "") + ", 1000 samples",
            )
        )
    return demos


# --- adapters --------------------------------------------------------------------------------


def rms(a) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def steady_cycle_error(traj: np.ndarray, truth: np.ndarray, n_per: int, shift: bool) -> float:
    """RMSE of the last full cycle of traj against the demo's first cycle (m)."""
    last = traj[-n_per:]
    ref = truth[:n_per]
    if not shift:
        return rms(last - ref)
    return min(rms(np.roll(last, -k, axis=0) - ref) for k in range(n_per))


@dataclass
class RhythmicRow:
    demo: str
    library: str
    learn_ms: float = float("nan")
    rollout_ms: float = float("nan")
    rmse: float = float("nan")
    max_err: float = float("nan")
    period_err: float = float("nan")
    note: str = ""


def bench_rhythmic_dmpctl(demo: RhythmicDemo, budget: float) -> RhythmicRow:
    from dmpctl.core.demo import Demo
    from dmpctl.core.rhythmic import learn_rhythmic, rollout_rhythmic

    d = Demo(demo.t.copy(), demo.y.copy())  # Demo makes its arrays read-only
    row = RhythmicRow(demo.name, "dmpctl")
    row.learn_ms = median_time(lambda: learn_rhythmic(d, N_KERNELS), budget) * 1e3
    dmp = learn_rhythmic(d, N_KERNELS)
    dt = float(np.median(np.diff(demo.t)))
    row.rollout_ms = (
        median_time(lambda: rollout_rhythmic(dmp, duration=(N_STEPS - 1) * dt, dt=dt), budget) * 1e3
    )
    traj = rollout_rhythmic(dmp)  # on the demo's grid, starting on the limit cycle
    err = traj.x - demo.truth
    row.rmse, row.max_err = rms(err), float(np.abs(err).max())
    row.period_err = abs(dmp.period - demo.period) / demo.period
    first = median_time(lambda: rollout_rhythmic(learn_rhythmic(d, N_KERNELS)), budget) * 1e3
    row.note = f"period estimated; learn + first rollout {first:.3g} ms"
    return row


def bench_rhythmic_pydmps(demo: RhythmicDemo, budget: float, quirks: set[str]) -> RhythmicRow:
    from pydmps.dmp_rhythmic import DMPs_rhythmic

    row = RhythmicRow(demo.name, "pydmps")
    dt = float(np.median(np.diff(demo.t)))
    n_per = int(round(demo.period / dt))
    n_d = demo.y.shape[1]
    one = demo.y[: n_per + 1].T.copy()  # one period with its closing sample

    def make():
        m = DMPs_rhythmic(n_dmps=n_d, n_bfs=N_KERNELS, dt=2 * np.pi / n_per)
        if m.timesteps != n_per:
            quirks.add(
                "pydmps: `int(2 pi / dt)` truncates 2 pi / (2 pi / n) to n - 1 steps per "
                "period; `timesteps` and `cs.timesteps` are set to n after construction"
            )
            m.timesteps = m.cs.timesteps = n_per
        return m

    def learn():
        m = make()
        m.imitate_path(y_des=one)
        return m

    quirks.add(
        "pydmps: needs the period (given: the true one) and learns from one cycle (the first, "
        "with its closing sample); its rollout starts at rest at the first sample"
    )
    row.learn_ms = median_time(learn, budget) * 1e3
    m = learn()
    row.rollout_ms = median_time(lambda: m.rollout(timesteps=N_STEPS), budget) * 1e3
    cycles = int(np.ceil(demo.t.size / n_per)) + 2
    y, _, _ = m.rollout(timesteps=cycles * n_per)
    quirks.add(
        "pydmps: its phase starts at 1 rad, so its cycle is compared at the best circular "
        "shift (in whole samples) of its last cycle against the demo's first"
    )
    row.rmse = steady_cycle_error(y, demo.truth, n_per, shift=True)
    last = y[-n_per:]
    row.max_err = min(
        float(np.abs(np.roll(last, -k, axis=0) - demo.truth[:n_per]).max()) for k in range(n_per)
    )
    row.note = "period given, one cycle"
    return row


@dataclass
class CartesianRow:
    demo: str
    library: str
    learn_ms: float = float("nan")
    rollout_ms: float = float("nan")
    pos_rmse: float = float("nan")
    ang_rmse: float = float("nan")
    ang_final: float = float("nan")
    goal_pos: float = float("nan")
    goal_ang: float = float("nan")
    unit_dev: float = 0.0
    flips: int = 0
    note: str = ""


def new_goal(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The goal pose moved by (5, -3, 4) cm and turned 30 degrees about (1, 1, 0)."""
    from dmpctl.core import quaternion as Q

    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    q = Q.qmul(Q.from_rotation_vector(np.radians(30) * axis), y[-1, 3:])
    return y[-1, :3] + [0.05, -0.03, 0.04], q


def pose_errors(row: CartesianRow, pos, quat, y) -> None:
    from dmpctl.core import quaternion as Q

    row.pos_rmse = rms(np.linalg.norm(pos - y[:, :3], axis=1))
    ang = Q.qdist(quat, y[:, 3:])
    row.ang_rmse = rms(ang)
    row.ang_final = float(ang[-1])


def quat_health(row: CartesianRow, quat) -> None:
    """Largest deviation from unit norm, and sign flips between consecutive samples."""
    row.unit_dev = max(row.unit_dev, float(np.abs(np.linalg.norm(quat, axis=1) - 1).max()))
    row.flips += int((np.einsum("ij,ij->i", quat[1:], quat[:-1]) < 0).sum())


def bench_cartesian_dmpctl(demo: PoseDemo, budget: float) -> CartesianRow:
    from dmpctl.core import quaternion as Q
    from dmpctl.core.cartesian import learn_cartesian, rollout_cartesian
    from dmpctl.core.demo import Demo
    from dmpctl.io import POSE_NAMES

    d = Demo(demo.t.copy(), demo.y.copy(), POSE_NAMES)  # Demo makes its arrays read-only
    row = CartesianRow(demo.name, "dmpctl")
    row.learn_ms = median_time(lambda: learn_cartesian(d, N_KERNELS), budget) * 1e3
    dmp = learn_cartesian(d, N_KERNELS)
    dt = dmp.tau / (N_STEPS - 1)
    row.rollout_ms = median_time(lambda: rollout_cartesian(dmp, dt=dt), budget) * 1e3
    traj = rollout_cartesian(dmp)
    pose_errors(row, traj.position, traj.orientation, demo.y)
    quat_health(row, traj.orientation)
    g, qg = new_goal(demo.y)
    moved = rollout_cartesian(dmp, goal=g, q_goal=qg)
    row.goal_pos = float(np.linalg.norm(moved.position[-1] - g))
    row.goal_ang = float(Q.qdist(moved.orientation[-1], qg))
    quat_health(row, moved.orientation)
    # A first rollout on a grid not seen before (the core caches kernel responses per
    # normalized grid, i.e. per number of steps): 1000 + k steps, k = 1, 2, ...
    k = [0]

    def cold():
        k[0] += 1
        rollout_cartesian(dmp, dt=dmp.tau / (N_STEPS - 1 + k[0]))

    row.note = f"first rollout on a new grid {median_time(cold, budget) * 1e3:.3g} ms"
    return row


def bench_cartesian_mp(demo: PoseDemo, budget: float, quirks: set[str]) -> CartesianRow:
    from movement_primitives.dmp import CartesianDMP

    from dmpctl.core import quaternion as Q

    row = CartesianRow(demo.name, "movement_primitives")
    t = demo.t - demo.t[0]
    T = float(t[-1])
    dt = float(np.median(np.diff(t)))
    n = t.size

    def learn(step):
        m = CartesianDMP(execution_time=T, dt=step, n_weights_per_dim=N_KERNELS)
        m.imitate(t, demo.y)
        m.configure(start_y=demo.y[0], goal_y=demo.y[-1])
        return m

    quirks.add(
        "movement_primitives: given quaternions already continuous in sign (dmpctl makes "
        "them continuous itself); `open_loop` results are cut to the demo's length"
    )
    row.learn_ms = median_time(lambda: learn(dt), budget) * 1e3
    m1000 = learn(T / (N_STEPS - 1))
    row.rollout_ms = median_time(m1000.open_loop, budget, min_reps=3) * 1e3
    m = learn(dt)
    _, Y = m.open_loop()
    Y = Y[:n]
    pose_errors(row, Y[:, :3], Y[:, 3:], demo.y)
    quat_health(row, Y[:, 3:])
    g, qg = new_goal(demo.y)
    m.configure(start_y=demo.y[0], goal_y=np.concatenate([g, qg]))
    _, Ym = m.open_loop()
    Ym = Ym[:n]
    row.goal_pos = float(np.linalg.norm(Ym[-1, :3] - g))
    row.goal_ang = float(Q.qdist(Ym[-1, 3:], qg))
    quat_health(row, Ym[:, 3:])
    row.note = "as installed (RK4 position, Cython quaternion Euler steps of int_dt = 1 ms)"
    return row


# --- report ----------------------------------------------------------------------------------


def fmt(x: float, digits: int = 3) -> str:
    if x != x:
        return "n/a"
    return f"{x:.{digits}g}"


def build_report(rrows, crows, quirks, meta, demos_r, demos_c) -> str:
    lines = [BEGIN, "## Rhythmic and Cartesian DMPs", ""]
    lines.append(f"Produced by `{DOC_COMMAND}`  ")
    lines.append(f"(this run: `{meta['argv']}`, {meta['date']}).")
    lines.append("")
    v = meta["versions"]
    lines += [
        f"- Machine: {meta['cpu']}, {os.cpu_count()} CPUs, {platform.platform()}; load "
        f"{meta['load']}",
        f"- Python {platform.python_version()}, numpy {v['numpy']}; BLAS threads limited to "
        f"{meta['blas']}",
        f"- Libraries: dmpctl {v['dmpctl']}, movement-primitives {v['movement-primitives']}, "
        f"pydmps {v['pydmps']} (as installed)",
        f"- {N_KERNELS} kernels everywhere; times are medians of repeated calls after a "
        f"warm-up; rollout times are for {N_STEPS} steps",
        "",
    ]
    cart = [r for r in crows if r.library == "dmpctl"]
    worst = max((r.rollout_ms for r in cart), default=float("nan"))
    ok = worst <= T_CART_ROLLOUT_MS
    lines += [
        "### Target (issue 6)",
        "",
        "| target | limit | measured (worst demo) | result |",
        "| --- | --- | --- | --- |",
        f"| Cartesian rollout over {N_STEPS} steps | <= {T_CART_ROLLOUT_MS:g} ms | "
        f"{fmt(worst)} ms | {'**pass**' if ok else '**FAIL**'} |",
        "",
        "### Rhythmic: dmpctl vs pydmps `DMPs_rhythmic`",
        "",
        "Errors are of the steady cycle against the noise-free demo, in mm: dmpctl's limit "
        "cycle over the whole demo (it starts on it), pydmps' last cycle after several.",
        "",
        "| demo | library | learn (ms) | rollout (ms) | RMSE (mm) | max error (mm) "
        "| period error | notes |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rrows:
        pe = "n/a (given)" if r.period_err != r.period_err else f"{100 * r.period_err:.2g} %"
        lines.append(
            f"| {r.demo} | {r.library} | {fmt(r.learn_ms)} | {fmt(r.rollout_ms)} | "
            f"{fmt(1e3 * r.rmse)} | {fmt(1e3 * r.max_err)} | {pe} | {r.note} |"
        )
    lines += [
        "",
        "Demos: " + "; ".join(f"{d.name}: {d.note}" for d in demos_r) + ".",
        "",
        "### Cartesian: dmpctl vs movement_primitives `CartesianDMP`",
        "",
        "Position errors in mm, angles in mrad. *Goal moved*: the goal pose moved by "
        "(5, -3, 4) cm and turned 30 deg about (1, 1, 0); the error at the end of the "
        "duration. *|q| - 1*: largest deviation from unit norm over both rollouts; *flips*: "
        "sign changes between consecutive quaternions.",
        "",
        "| demo | library | learn (ms) | rollout (ms) | position RMSE | angle RMSE | "
        "final angle | goal moved: position | goal moved: angle | \\|q\\| - 1 | flips | notes |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in crows:
        lines.append(
            f"| {r.demo} | {r.library} | {fmt(r.learn_ms)} | {fmt(r.rollout_ms)} | "
            f"{fmt(1e3 * r.pos_rmse)} | {fmt(1e3 * r.ang_rmse)} | {fmt(1e3 * r.ang_final)} | "
            f"{fmt(1e3 * r.goal_pos)} | {fmt(1e3 * r.goal_ang)} | {fmt(r.unit_dev, 2)} | "
            f"{r.flips} | {r.note} |"
        )
    lines += ["", "Demos: " + "; ".join(f"{d.name}: {d.note}" for d in demos_c) + ".", ""]
    if quirks:
        lines += ["### Peer quirks", ""]
        lines += [f"- {q}" for q in sorted(quirks)]
        lines.append("")
    lines.append(END)
    return "\n".join(lines) + "\n"


def write_section(path: Path, section: str) -> None:
    """Replace the kinds:begin/kinds:end span of path, or append it (creating the file)."""
    text = path.read_text() if path.exists() else "# Benchmark results\n\n"
    if BEGIN in text and END in text and text.index(BEGIN) < text.index(END):
        head, rest = text.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        text = head + section.rstrip("\n") + tail
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=HERE / "results.md")
    parser.add_argument("--budget", type=float, default=0.5, help="seconds of repeats per timing")
    parser.add_argument("--blas-threads", type=int, default=1)
    parser.add_argument("--libs", default="dmpctl,pydmps,movement_primitives")
    parser.add_argument("--quick", action="store_true", help="short budgets, a smoke test")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    if args.quick:
        args.budget = 0.05
    libs = {s.strip() for s in args.libs.split(",") if s.strip()}
    demos_r, demos_c = rhythmic_demos(), pose_demos()
    load_before = os.getloadavg()[0]
    quirks: set[str] = set()
    rrows: list[RhythmicRow] = []
    crows: list[CartesianRow] = []
    with warnings.catch_warnings(), blas_threads(args.blas_threads):
        warnings.simplefilter("ignore")
        for d in demos_r:
            if "dmpctl" in libs:
                rrows.append(bench_rhythmic_dmpctl(d, args.budget))
            if "pydmps" in libs:
                rrows.append(bench_rhythmic_pydmps(d, args.budget, quirks))
            for r in rrows[-2:]:
                print(f"rhythmic {r.demo:24s} {r.library:20s} {r}", file=sys.stderr)
        for d in demos_c:
            if "dmpctl" in libs:
                crows.append(bench_cartesian_dmpctl(d, args.budget))
            if "movement_primitives" in libs:
                crows.append(bench_cartesian_mp(d, args.budget, quirks))
            for r in crows[-2:]:
                print(f"cartesian {r.demo:24s} {r.library:20s} {r}", file=sys.stderr)
    exe = Path(sys.executable)
    with contextlib.suppress(ValueError):
        exe = exe.relative_to(ROOT)
    script = Path(sys.argv[0]).resolve()
    with contextlib.suppress(ValueError):
        script = script.relative_to(ROOT)
    meta = {
        "argv": shlex.join([str(exe), str(script), *sys.argv[1:]]),
        "date": time.strftime("%Y-%m-%d %H:%M %Z"),
        "cpu": cpu_model(),
        "load": f"{load_before:.2f} before the run, {os.getloadavg()[0]:.2f} after",
        "blas": str(args.blas_threads) if args.blas_threads > 0 else "the library default",
        "versions": versions(),
    }
    report = build_report(rrows, crows, quirks, meta, demos_r, demos_c)
    if not args.no_write:
        write_section(args.out, report)
        print(f"wrote the kinds section of {args.out}", file=sys.stderr)
    print(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
