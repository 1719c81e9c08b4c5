"""Obstacle avoidance benchmark: the (lambda, beta) sweep behind the defaults, and timings.

Run from the benchmark environment (see bench/README.md)::

    bash bench/setup_env.sh && .bench-venv/bin/python bench/bench_obstacles.py

1. Sweep. Every (lambda, beta) of a grid is rolled out on a set of scenes: smooth 2-D and
   3-D demos about one unit across, each with one spherical obstacle centred near the demo's
   own path (it passes through or next to it), of several radii, slightly to either side and
   at two places along the path. For each rollout: the minimum clearance (distance to the
   surface, over time), the path deviation (the largest distance of the avoiding path from
   the unperturbed one, as a set of points, so a delay alone is no deviation) and the goal
   error at the demo's duration T and at 2 T, all relative to the demo's extent (the
   diagonal of its bounding box). The default is chosen by the rule printed with the table.
2. Timing. A 1000-step 3-D rollout with 5 obstacles (one run: <= 5 ms; 1000 runs batched:
   <= 2 s, issue 7), for the dynamic potential field and the steering angle, beside
   movement_primitives' steering-angle coupling (``obstacle_avoidance_acceleration_3d``, one
   call per obstacle, in its own ``open_loop``) on the same scene.

It writes the "Obstacle avoidance" section of bench/results.md (between
``<!-- obstacles:begin -->`` and ``<!-- obstacles:end -->``, leaving the rest of the file
alone) and prints the same Markdown.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BEGIN, END = "<!-- obstacles:begin -->", "<!-- obstacles:end -->"
DOC_COMMAND = "bash bench/setup_env.sh && .bench-venv/bin/python bench/bench_obstacles.py"

LAMS = (0.03, 0.1, 0.3, 0.5, 1.0, 2.0, 3.0, 10.0)
BETAS = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0)
RADII = (0.0, 0.05, 0.15)  # of the extent
OFFSETS = (-0.02, 0.02)  # of the extent, normal to the path
PLACES = (0.4, 0.6)  # fraction of the duration where the obstacle sits on the path

# Selection rule for the defaults.
MIN_CLEARANCE = 0.02  # of the extent, on every scene
MAX_GOAL_ERROR = 1e-3  # of the extent, at 2 T, on every scene

T_SINGLE_MS = 5.0
T_BATCH_S = 2.0
N_STEPS = 1000
N_OBSTACLES = 5
N_BATCH = 1000


# --- scenes ------------------------------------------------------------------------------------


def min_jerk(u: np.ndarray) -> np.ndarray:
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def demo_paths(n: int = 1000) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Deterministic smooth demos (t, y), about one unit across, at rest at both ends."""
    out = {}
    t = np.linspace(0.0, 1.5, n)
    s = min_jerk(t / t[-1])
    out["reach-2d"] = (t, np.stack([s, 0.2 * s + 0.15 * np.sin(np.pi * s)], 1))
    out["arc-2d"] = (
        t,
        np.stack([0.8 * np.sin(0.5 * np.pi * s), 0.8 * (1 - np.cos(0.5 * np.pi * s))], 1),
    )
    out["s-curve-2d"] = (t, np.stack([1.0 - s, 0.25 * np.sin(2 * np.pi * s)], 1))
    t3 = np.linspace(0.0, 2.0, n)
    s3 = min_jerk(t3 / t3[-1])
    out["reach-3d"] = (
        t3,
        np.stack([0.8 * s3, 0.4 * s3 + 0.1 * np.sin(np.pi * s3), 0.3 * s3**2], 1),
    )
    out["helix-3d"] = (
        t3,
        np.stack([s3, 0.2 * np.sin(np.pi * s3), 0.2 * (1 - np.cos(np.pi * s3))], 1),
    )
    return out


@dataclass
class Scene:
    name: str
    dmp: object
    extent: float
    obstacles: object
    ref_x: np.ndarray  # unperturbed rollout on [0, 2 T], (n, d)
    radius: float  # of the extent
    offset: float  # of the extent
    place: float


def _normal(vel: np.ndarray, d: int) -> np.ndarray:
    """A unit vector normal to vel (the left normal in 2-D, a fixed choice in 3-D)."""
    u = vel / np.linalg.norm(vel)
    if d == 2:
        return np.array([-u[1], u[0]])
    ref = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    nvec = np.cross(u, ref)
    return nvec / np.linalg.norm(nvec)


def holdout_paths() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The six 2-D handwriting demos of bench/demos.py, moved to start at 0 and scaled to a
    unit extent (the sweep's scale, so that lambda means the same)."""
    sys.path.insert(0, str(HERE))
    from demos import make_demos

    out = {}
    for demo in make_demos():
        if demo.group == "2-D":
            y = (demo.y - demo.y[0]) / demo.extent
            out[demo.name] = (demo.t - demo.t[0], y)
    return out


def make_scenes(quick: bool = False, holdout: bool = False) -> list[Scene]:
    import dmpctl
    from dmpctl.core.coupling.obstacles import Obstacles

    scenes = []
    demos = holdout_paths() if holdout else demo_paths()
    if quick:
        demos = dict(list(demos.items())[:2])
    for name, (t, y) in demos.items():
        dmp = dmpctl.learn(dmpctl.Demo(t, y), 50)
        extent = float(np.linalg.norm(np.ptp(y, axis=0)))
        ref = dmpctl.rollout(dmp, t_end=2 * dmp.tau)
        d = y.shape[1]
        for place in PLACES:
            k = int(round(place * (len(t) - 1)))
            on_path = ref.x[k]
            nrm = _normal(ref.v[k], d)
            for radius in RADII:
                for offset in OFFSETS:
                    center = on_path + offset * extent * nrm
                    obs = Obstacles(center[None], [radius * extent])
                    scenes.append(
                        Scene(
                            f"{name} at {place:.0%}, r={radius:g}, offset {offset:+g}",
                            dmp,
                            extent,
                            obs,
                            ref.x,
                            radius,
                            offset,
                            place,
                        )
                    )
    return scenes


def path_deviation(x: np.ndarray, ref: np.ndarray) -> float:
    """max over x of the distance to the nearest sample of ref (both (n, d))."""
    from scipy.spatial import cKDTree

    return float(cKDTree(ref).query(x)[0].max())


@dataclass
class Outcome:
    clearance: float  # of the extent
    deviation: float
    goal_T: float
    goal_2T: float


def rollout_avoiding(dmp, obstacles, method: str = "park", lam=None, beta=None, gamma=None, **kw):
    """``rollout_coupled`` around ``obstacles`` with the field of ``method``."""
    from dmpctl.core.coupling.avoidance import avoidance
    from dmpctl.core.coupling.stepper import rollout_coupled

    term = avoidance(obstacles, method, lam=lam, beta=beta, gamma=gamma)
    return rollout_coupled(dmp, couplings=[term], **kw)


@dataclass(frozen=True)
class Vectorized:
    """A coupling term without its one-run evaluation: the stepper's numpy path, one run too."""

    term: object

    def bind(self, tau: float) -> Vectorized:
        return Vectorized(self.term.bind(tau))

    def __call__(self, x, v, t):
        return self.term(x, v, t)


def evaluate(scene: Scene, method: str, **params) -> Outcome:
    from dmpctl.core.coupling.obstacles import min_clearance

    dmp = scene.dmp
    tr = rollout_avoiding(dmp, scene.obstacles, method, t_end=2 * dmp.tau, **params)
    x = tr.x[0]
    iT = int(np.argmin(np.abs(tr.t - dmp.tau)))
    e = scene.extent
    return Outcome(
        float(min_clearance(tr.x, scene.obstacles, tr.t)[0]) / e,
        path_deviation(x, scene.ref_x) / e,
        float(np.linalg.norm(x[iT] - dmp.goal)) / e,
        float(np.linalg.norm(x[-1] - dmp.goal)) / e,
    )


def goal_error_at(scene: Scene, multiple: float, lam: float, beta: float) -> float:
    """Goal error (of the extent) at ``multiple`` T."""
    dmp = scene.dmp
    tr = rollout_avoiding(dmp, scene.obstacles, t_end=multiple * dmp.tau, lam=lam, beta=beta)
    return float(np.linalg.norm(tr.x[0, -1] - dmp.goal)) / scene.extent


@dataclass
class GridRow:
    lam: float
    beta: float
    worst_clear: float
    median_clear: float
    median_dev: float
    worst_dev: float
    worst_goal_T: float
    worst_goal_2T: float
    collisions: int
    ok: bool


def summarize(lam: float, beta: float, outs: list[Outcome]) -> GridRow:
    c = np.array([o.clearance for o in outs])
    dev = np.array([o.deviation for o in outs])
    gT = np.array([o.goal_T for o in outs])
    g2 = np.array([o.goal_2T for o in outs])
    ok = bool(c.min() >= MIN_CLEARANCE and g2.max() <= MAX_GOAL_ERROR)
    return GridRow(
        lam,
        beta,
        float(c.min()),
        float(np.median(c)),
        float(np.median(dev)),
        float(dev.max()),
        float(gT.max()),
        float(g2.max()),
        int((c <= 0).sum()),
        ok,
    )


def choose(rows: list[GridRow]) -> GridRow | None:
    """The admissible row with the most clearance per unit of path change.

    The largest ratio of the worst clearance to the median deviation: the knee of the
    admissible clearance-deviation front.
    """
    ok = [r for r in rows if r.ok]
    if not ok:
        return None
    return max(ok, key=lambda r: r.worst_clear / r.median_dev)


# --- timing ------------------------------------------------------------------------------------


def timed(fn, budget_s: float, min_reps: int = 5, max_reps: int = 200) -> tuple[float, float, int]:
    """(median, min) wall time of fn() in seconds after one warm-up call, and the repeats."""
    fn()
    times: list[float] = []
    gc_was = gc.isenabled()
    gc.disable()
    try:
        start = time.perf_counter()
        while len(times) < min_reps or (
            time.perf_counter() - start < budget_s and len(times) < max_reps
        ):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    finally:
        if gc_was:
            gc.enable()
    return statistics.median(times), min(times), len(times)


def timing_scene():
    """The 3-D scene of the timing targets: a 1000-sample demo and 5 obstacles on its path."""
    import dmpctl
    from dmpctl.core.coupling.obstacles import Obstacles

    t, y = demo_paths(N_STEPS)["reach-3d"]
    dmp = dmpctl.learn(dmpctl.Demo(t, y), 50)
    ref = dmpctl.rollout(dmp)
    rng = np.random.default_rng(7)
    extent = float(np.linalg.norm(np.ptp(y, axis=0)))
    idx = np.linspace(150, 850, N_OBSTACLES).astype(int)
    centers = ref.x[idx] + rng.normal(0.0, 0.02 * extent, (N_OBSTACLES, 3))
    radii = rng.uniform(0.0, 0.05 * extent, N_OBSTACLES)
    goals = dmp.goal + rng.uniform(-0.2, 0.2, (N_BATCH, 3)) * np.ptp(y, axis=0)
    return t, y, dmp, Obstacles(centers, radii), goals, extent


class _MPObstacles:
    """movement_primitives coupling for several point obstacles: the sum of its 3-D term."""

    def __init__(self, centers: np.ndarray, fn) -> None:
        self.centers = [np.array(c) for c in centers]
        self.fn = fn

    def coupling(self, y, yd):
        cdd = np.zeros_like(y)
        for c in self.centers:
            cdd += self.fn(y, yd, c)
        return np.zeros_like(cdd), cdd


def bench_timing(budget: float, quick: bool) -> dict:
    from dmpctl.core.coupling.avoidance import avoidance
    from dmpctl.core.coupling.obstacles import min_clearance
    from dmpctl.core.coupling.stepper import rollout_coupled

    t, y, dmp, obs, goals, extent = timing_scene()
    out: dict = {"extent": extent, "n_steps": len(t)}
    n_batch = 50 if quick else N_BATCH
    out["n_batch"] = n_batch
    for method in ("park", "steering"):
        single = timed(lambda m=method: rollout_avoiding(dmp, obs, m), budget)
        term = Vectorized(avoidance(obs, method))
        generic = timed(lambda term=term: rollout_coupled(dmp, couplings=[term]), budget, 3, 20)
        batch = timed(
            lambda m=method: rollout_avoiding(dmp, obs, m, goals=goals[:n_batch]), budget, 1, 3
        )
        tr = rollout_avoiding(dmp, obs, method)
        out[method] = {
            "single": single,
            "generic": generic,
            "batch": batch,
            "clearance": float(min_clearance(tr.x, obs, tr.t)[0]) / extent,
            "goal": float(np.linalg.norm(tr.x[0, -1] - dmp.goal)) / extent,
        }
    out["none_generic"] = timed(lambda: rollout_coupled(dmp), budget, 3, 20)
    try:
        from movement_primitives.dmp import DMP, obstacle_avoidance_acceleration_3d
    except ImportError as exc:
        out["mp"] = f"not available ({exc})"
        return out
    T = float(t[-1])
    mdmp = DMP(n_dims=3, execution_time=T, dt=T / (len(t) - 1), n_weights_per_dim=50)
    mdmp.imitate(t, y)
    mdmp.configure(start_y=y[0], goal_y=y[-1])
    coupling = _MPObstacles(obs.centers, obstacle_avoidance_acceleration_3d)
    single = timed(lambda: mdmp.open_loop(coupling_term=coupling), budget, 3, 20)
    tm, xm = mdmp.open_loop(coupling_term=coupling)
    n_loop = 5 if quick else 20
    t0 = time.perf_counter()
    for g in goals[:n_loop]:
        mdmp.configure(goal_y=g)
        mdmp.open_loop(coupling_term=coupling)
    loop_s = (time.perf_counter() - t0) * (n_batch / n_loop)
    from dmpctl.core.coupling.obstacles import Obstacles

    n = min(len(tm), len(t))
    out["mp"] = {
        "single": single,
        "batch_extrap": loop_s,
        "n_loop": n_loop,
        "samples": len(tm),
        "clearance": float(
            min_clearance(xm[None, :n], Obstacles(obs.centers, obs.radii), tm[:n])[0]
        )
        / extent,
        "goal": float(np.linalg.norm(xm[-1] - y[-1])) / extent,
    }
    return out


# --- report ------------------------------------------------------------------------------------


def fmt(v: float, digits: int = 3) -> str:
    return f"{v:.{digits}g}"


def machine_line() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        la = os.getloadavg()
        load = f", load average {la[0]:.1f} / {la[1]:.1f} / {la[2]:.1f} at the start"
    except OSError:
        load = ""
    return f"{model}, {os.cpu_count()} CPUs{load}, {platform.platform()}"


def versions() -> str:
    import importlib.metadata as md

    parts = [f"Python {platform.python_version()}"]
    for dist in ("dmpctl", "numpy", "movement-primitives"):
        try:
            parts.append(f"{dist} {md.version(dist)}")
        except md.PackageNotFoundError:
            parts.append(f"{dist} not installed")
    return ", ".join(parts)


def report(
    rows, chosen, holdout, slow, n_held, per_scene, steer_rows, timing, machine, elapsed
) -> str:
    from dmpctl.core.coupling import park, steering

    L = [BEGIN, "## Obstacle avoidance", ""]
    cmd = " ".join(["python", "bench/bench_obstacles.py", *sys.argv[1:]])
    L += [
        f"Produced by `{DOC_COMMAND}`  ",
        f"(this run: `{cmd}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
        f"{elapsed:.0f} s).",
        "",
        f"- Machine: {machine}",
        f"- {versions()}",
        "",
        "### Defaults of the dynamic potential field (Park et al. 2008)",
        "",
        f"Scenes: {len(per_scene)} = 5 demos (3 in 2-D, 2 in 3-D, about one unit across, "
        "1000 samples, 50 kernels; `demo_paths` in the script) x obstacle on the path at "
        f"{', '.join(f'{p:.0%}' for p in PLACES)} of the duration x radius "
        f"{', '.join(f'{r:g}' for r in RADII)} x centre offset "
        f"{', '.join(f'{o:+g}' for o in OFFSETS)} normal to the path (both sides), all relative "
        "to the demo's extent (bounding-box diagonal). Each rollout runs to 2 T.",
        "",
        "Columns (relative to the extent): clearance = minimum distance to the obstacle's "
        "surface over the rollout (<= 0 is a collision); deviation = largest distance of the "
        "avoiding path from the unperturbed path as a set of points; goal error at T and at 2 T.",
        "",
        f"Rule: a grid point is admissible if its clearance is >= {MIN_CLEARANCE:g} and its "
        f"goal error at 2 T <= {MAX_GOAL_ERROR:g} on every scene; the default is the "
        "admissible point with the largest ratio of worst clearance to median deviation (the "
        "most safety margin per unit of path change: the knee of the admissible "
        "clearance-deviation front).",
        "",
        "This is the third rule tried on these scenes, and it was fixed after seeing them: "
        "the smallest median deviation (on a first, coarser grid: lambda = 1, beta = 2) and "
        "the largest worst clearance within 10% of the smallest median deviation (lambda = "
        "0.5, beta = 1) were dropped because both select the weakest field that just clears "
        "the margin, and beta = 1 makes the field jump at theta = pi/2. The holdout table "
        "below checks the admissible points on demos the rule never saw.",
        "",
    ]
    if chosen is None:
        L += ["**No grid point is admissible.**", ""]
    else:
        L += [
            f"**Chosen: lambda = {chosen.lam:g}, beta = {chosen.beta:g}** "
            f"(in the code: `DEFAULT_LAM = {park.DEFAULT_LAM:g}`, "
            f"`DEFAULT_BETA = {park.DEFAULT_BETA:g}`"
            + (
                ""
                if (chosen.lam, chosen.beta) == (park.DEFAULT_LAM, park.DEFAULT_BETA)
                else " - **differs from this run's choice**"
            )
            + "). lambda has units of length squared: for a scene s units across use "
            "lambda s^2 (the field is then exactly similar).",
            "",
        ]
    L += [
        "| lambda | beta | worst clearance | median clearance | median deviation | "
        "worst deviation | worst goal error at T | worst goal error at 2 T | collisions | "
        "admissible |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        mark = "**" if chosen is not None and r is chosen else ""
        L.append(
            f"| {mark}{r.lam:g}{mark} | {mark}{r.beta:g}{mark} | {fmt(r.worst_clear)} | "
            f"{fmt(r.median_clear)} | {fmt(r.median_dev)} | {fmt(r.worst_dev)} | "
            f"{fmt(r.worst_goal_T)} | {fmt(r.worst_goal_2T)} | {r.collisions} | "
            f"{'yes' if r.ok else 'no'} |"
        )
    L += [""]
    if holdout:
        L += [
            "#### Holdout: the admissible points on other demos",
            "",
            "The six 2-D handwriting demos of `bench/demos.py` (an S, a looped l, a wave, a "
            "spiral, a 2 and an a), moved to start at the origin and scaled to a unit extent, "
            "with the same obstacle placements "
            f"({len(PLACES) * len(RADII) * len(OFFSETS)} "
            "per demo). Not used to choose.",
            "",
            "| lambda | beta | worst clearance | median clearance | median deviation | "
            "worst deviation | worst goal error at 2 T | collisions | admissible here |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for r in holdout:
            mark = (
                "**" if chosen is not None and (r.lam, r.beta) == (chosen.lam, chosen.beta) else ""
            )
            L.append(
                f"| {mark}{r.lam:g}{mark} | {mark}{r.beta:g}{mark} | {fmt(r.worst_clear)} | "
                f"{fmt(r.median_clear)} | {fmt(r.median_dev)} | {fmt(r.worst_dev)} | "
                f"{fmt(r.worst_goal_2T)} | {r.collisions} | {'yes' if r.ok else 'no'} |"
            )
        L += [""]
    if chosen is not None and holdout and not slow:
        L += [f"At the chosen default, all {n_held} holdout scenes meet the goal bound at 2 T.", ""]
    if chosen is not None and holdout and slow:
        L += [
            f"At the chosen default, {len(slow)} of {n_held} holdout scenes exceed the goal "
            f"error bound at 2 T; they settle later (goal error at 4 T below, with the "
            "distance from the goal to the obstacle's surface):",
            "",
            "| holdout scene | goal error at 2 T | at 4 T | goal to surface | clearance |",
            "| --- | --- | --- | --- | --- |",
        ]
        for sc, o, e4 in slow:
            gap = np.linalg.norm(sc.dmp.goal - sc.obstacles.centers[0]) - sc.obstacles.radii[0]
            L.append(
                f"| {sc.name} | {fmt(o.goal_2T)} | {fmt(e4)} | {fmt(gap / sc.extent)} | "
                f"{fmt(o.clearance)} |"
            )
        L += [""]
    if chosen is not None:
        L += [
            f"#### Per scene at the chosen default, beside the steering angle "
            f"(gamma = {steering.DEFAULT_GAMMA:g}, beta = 20/pi)",
            "",
            "| scene | park: clearance | park: deviation | park: goal error at T | "
            "park: at 2 T | steering: clearance | steering: deviation | "
            "steering: goal error at 2 T |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for (name, o), so in zip(per_scene, steer_rows, strict=True):
            L.append(
                f"| {name} | {fmt(o.clearance)} | {fmt(o.deviation)} | {fmt(o.goal_T)} | "
                f"{fmt(o.goal_2T)} | {fmt(so.clearance)} | {fmt(so.deviation)} | "
                f"{fmt(so.goal_2T)} |"
            )
        L += [""]
    L += timing_report(timing)
    L += [END]
    return "\n".join(L) + "\n"


def timing_report(tm: dict) -> list[str]:
    n_batch = tm["n_batch"]
    p, s = tm["park"], tm["steering"]
    L = [
        "### Timing (issue 7)",
        "",
        f"Scene: the `reach-3d` demo ({tm['n_steps']} samples, T = 2 s) with {N_OBSTACLES} "
        "spherical obstacles along its path (seeded); one run to the learned goal, and "
        f"{n_batch} runs to goals within +-20% of the range around it. Times are medians "
        "(min in brackets) of repeated calls after a warm-up, garbage collector off. "
        "`rollout_coupled` with the method's field integrates one run in plain Python floats "
        "(the field's one-run evaluation) and batches with numpy, vectorized across runs; "
        "the generic row is the numpy path for one run (the same term without its one-run "
        "evaluation).",
        "",
        "| target | limit | measured | result |",
        "| --- | --- | --- | --- |",
    ]
    for label, r in (("park", p), ("steering", s)):
        med, mn, _ = r["single"]
        L.append(
            f"| one 1000-step 3-D rollout, 5 obstacles, {label} | <= {T_SINGLE_MS:g} ms | "
            f"{med * 1e3:.3g} ms ({mn * 1e3:.3g}) | "
            f"{'pass' if med * 1e3 <= T_SINGLE_MS else '**FAIL**'} |"
        )
    for label, r in (("park", p), ("steering", s)):
        med, mn, _ = r["batch"]
        scale = N_BATCH / n_batch
        L.append(
            f"| {N_BATCH} such runs batched, {label} | <= {T_BATCH_S:g} s | "
            f"{med * scale:.3g} s ({mn * scale:.3g})"
            + ("" if scale == 1 else f" (x{scale:g} from {n_batch})")
            + f" | {'pass' if med * scale <= T_BATCH_S else '**FAIL**'} |"
        )
    L += [
        "",
        "| library / path | one run (ms) | 1000 runs (s) | clearance | goal error at T |",
        "| --- | --- | --- | --- | --- |",
    ]
    for label, r in (("park", p), ("steering", s)):
        L.append(
            f"| dmpctl `rollout_coupled`, {label} | {r['single'][0] * 1e3:.3g} | "
            f"{r['batch'][0] * N_BATCH / n_batch:.3g} | {fmt(r['clearance'])} | {fmt(r['goal'])} |"
        )
    for label, r in (("park", p), ("steering", s)):
        L.append(
            f"| dmpctl `rollout_coupled` (generic numpy path, one run), {label} | "
            f"{r['generic'][0] * 1e3:.3g} | - | - | - |"
        )
    L.append(
        f"| dmpctl `rollout_coupled`, no obstacles (one run) | "
        f"{tm['none_generic'][0] * 1e3:.3g} | - | - | - |"
    )
    mp = tm.get("mp")
    if isinstance(mp, dict):
        L.append(
            f"| movement_primitives 0.9.1 `open_loop` + `obstacle_avoidance_acceleration_3d` "
            f"x {N_OBSTACLES} (steering, point obstacles) | {mp['single'][0] * 1e3:.3g} | "
            f"{mp['batch_extrap']:.3g} (extrap. from {mp['n_loop']}) | {fmt(mp['clearance'])} | "
            f"{fmt(mp['goal'])} |"
        )
        L += [
            "",
            "movement_primitives: its default `rk4-cython` step calls the Python coupling "
            "object at every stage; its term takes the velocity dx/dt where Hoffmann et al. and "
            "dmpctl take tau dx/dt (so its gamma acts like gamma / tau here), and it ignores the "
            "radii, so its clearance is not comparable with the dmpctl rows. "
            f"open_loop returned {mp['samples']} samples.",
        ]
    else:
        L += ["", f"movement_primitives: {mp}"]
    L += [""]
    return L


def write_section(path: Path, section: str) -> None:
    """Replace the obstacles:begin/obstacles:end span of path, or append it."""
    text = path.read_text() if path.exists() else "# Benchmark results\n"
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        text = head + section.rstrip("\n") + tail
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke test (small grid, few scenes)")
    ap.add_argument("--budget", type=float, default=1.0, help="seconds of repeats per timing")
    ap.add_argument("--out", type=Path, default=HERE / "results.md")
    ap.add_argument("--no-write", action="store_true", help="print only")
    ap.add_argument("--skip-sweep", action="store_true", help="timings only (no results.md)")
    args = ap.parse_args(argv)
    from dmpctl.core.coupling import park

    machine = machine_line()
    start = time.perf_counter()
    lams, betas = ((0.3, 1.0, 3.0), (2.0, 4.0)) if args.quick else (LAMS, BETAS)
    rows: list[GridRow] = []
    chosen = None
    per_scene: list = []
    steer_rows: list = []
    holdout: list[GridRow] = []
    slow: list = []
    n_held = 0
    if not args.skip_sweep:
        scenes = make_scenes(args.quick)
        print(f"{len(scenes)} scenes x {len(lams) * len(betas)} grid points", file=sys.stderr)
        for lam in lams:
            for beta in betas:
                outs = [evaluate(sc, "park", lam=lam, beta=beta) for sc in scenes]
                rows.append(summarize(lam, beta, outs))
                r = rows[-1]
                print(
                    f"lam={lam:g} beta={beta:g}: worst clearance {r.worst_clear:.3g}, "
                    f"median deviation {r.median_dev:.3g}, worst goal 2T {r.worst_goal_2T:.2g}",
                    file=sys.stderr,
                )
        chosen = choose(rows)
        held = make_scenes(args.quick, holdout=True)
        n_held = len(held)
        print(f"holdout: {len(held)} scenes", file=sys.stderr)
        holdout = [
            summarize(r.lam, r.beta, [evaluate(sc, "park", lam=r.lam, beta=r.beta) for sc in held])
            for r in rows
            if r.ok
        ]
        if chosen is not None:
            for sc in held:
                o = evaluate(sc, "park", lam=chosen.lam, beta=chosen.beta)
                if o.goal_2T > MAX_GOAL_ERROR:
                    slow.append((sc, o, goal_error_at(sc, 4.0, chosen.lam, chosen.beta)))
            per_scene = [
                (sc.name, evaluate(sc, "park", lam=park.DEFAULT_LAM, beta=park.DEFAULT_BETA))
                for sc in scenes
            ]
            steer_rows = [evaluate(sc, "steering") for sc in scenes]
    timing = bench_timing(0.2 if args.quick else args.budget, args.quick)
    elapsed = time.perf_counter() - start
    if args.skip_sweep:
        print("\n".join(timing_report(timing)))
        return 0
    section = report(
        rows, chosen, holdout, slow, n_held, per_scene, steer_rows, timing, machine, elapsed
    )
    print(section)
    if not args.no_write and not args.quick:
        write_section(args.out, section)
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
