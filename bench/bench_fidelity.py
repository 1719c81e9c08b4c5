"""Fidelity (issue 17): the forcing term's gate and phase constant, and orientation goals.

Usage::

    python bench/bench_fidelity.py | python bench/section.py fidelity "Fidelity (issue 17)" \
        "python bench/bench_fidelity.py"

Part 1 learns every benchmark demo (bench/demos.py) and pour.2 (the second segment of
sample_data/pour.csv, as ``make library`` cuts it) with 10, 20 and 50 kernels in each
candidate form (gate x alpha, :mod:`dmpctl.core.gating`) and measures, relative to the
demo's extent (the norm of its per-dimension ranges):

* ``rmse``: reproduction RMSE (its own start, goal, duration and grid);
* ``at T``: ``|x(T) - g|``; ``after``: ``max over [T, 3T] |x - g| - |x(T) - g|`` (dt = T/1000),
  both for the reproduction;
* ``moved``: ``|x(T) - g'|`` after a goal move of 20% of each dimension's range;
* ``|w|/|f|``: the largest weight over the largest forcing target;
* pour.2's peak acceleration (the norm over joints) against the demo's.

Part 2 rolls the shipped ee_pose primitive out to goal orientations turned 10 to 180
degrees from its start, about the axis of its demonstrated turn and about two axes
perpendicular to it, in each orientation mode (``goal_relative`` option), and reports the
largest angle between the rollout and the start-goal geodesic's plane... see
:func:`orientation_rows`.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from demos import make_demos  # noqa: E402

from dmpctl.core.demo import Demo  # noqa: E402
from dmpctl.core.discrete.fit import fit_samples, learn  # noqa: E402
from dmpctl.core.discrete.quality import reproduction_residual  # noqa: E402
from dmpctl.core.discrete.rollout import rollout  # noqa: E402

#: The candidate forms: (label, gate, alpha[, kernels more than N]). The first is the form of
#: mapping version 1 with its default alpha, the second the same with alpha = 4.6 (the
#: issue's reference); a 4th entry adds kernels: N + 1 (the tail signal's weight as a kernel
#: instead), N + 2 (as many weights per dimension as the tail form's N kernels, its tail and
#: the Pastor signal).
CANDIDATES = [
    ("v1 alpha=15", "phase", 15.0),
    ("v1 alpha=4.6", "phase", 4.6),
    ("v1 alpha=4.6, N+2 kernels", "phase", 4.6, 2),
    ("linear alpha=2", "linear", 2.0),
    ("linear_half alpha=2", "linear_half", 2.0),
    ("linear_phase alpha=2", "linear_phase", 2.0),
    ("linear_fast alpha=1", "linear_fast", 1.0),
    ("linear_fast alpha=2", "linear_fast", 2.0),
    ("linear_fast alpha=3", "linear_fast", 3.0),
    ("linear_fast alpha=4.6", "linear_fast", 4.6),
    ("linear_fast alpha=2, N+1 kernels", "linear_fast", 2.0, 1),
    ("linear_tail alpha=1", "linear_tail", 1.0),
    ("linear_tail alpha=2", "linear_tail", 2.0),
    ("linear_tail alpha=3", "linear_tail", 3.0),
]
KERNELS = (10, 20, 50)


def pour_segment(k: int = 2) -> Demo:
    """The k-th movement of sample_data/pour.csv, cut as ``make library`` cuts it."""
    from dmpctl.learning import LearnOptions, read_file
    from dmpctl.tasks.segment import segment_auto

    demo = read_file(str(HERE.parent / "sample_data" / "pour.csv"), LearnOptions())[0]
    return segment_auto(demo).segments(demo)[k - 1]


def bench_demos() -> list[tuple[str, Demo]]:
    out = [
        (d.name, Demo(d.t, d.y, tuple(f"y{i}" for i in range(d.y.shape[1])))) for d in make_demos()
    ]
    return out + [("pour.2", pour_segment())]


def measure(
    demo: Demo, gate: str, alpha: float, n: int, regression: str = "ridge"
) -> dict[str, float]:
    """The numbers of one demo in one form with n kernels (module docstring)."""
    y = demo.y
    extent = float(np.linalg.norm(np.ptp(y, axis=0)))
    dmp = learn(demo, n, gate=gate, alpha=alpha, regression=regression)
    T = dmp.tau
    rmse = float(np.sqrt(np.mean(reproduction_residual(dmp, demo) ** 2)))
    tr = rollout(dmp, t_end=3 * T, dt=T / 1000)
    err = np.linalg.norm(tr.x - dmp.goal, axis=1)
    k = int(np.argmin(np.abs(tr.t - T)))
    moved_goal = dmp.goal + 0.2 * np.ptp(y, axis=0) * np.where(np.arange(y.shape[1]) % 2, 1, -1)
    moved = rollout(dmp, goal=moved_goal)
    f = fit_samples(demo, "pastor", dmp.K, dmp.D, alpha, gate).f_target
    rep = rollout(dmp, x0=y[0], goal=y[-1], duration=T, dt=T / (y.shape[0] - 1))
    return {
        "rmse": rmse / extent,
        "at_T": float(err[k]) / extent,
        "after": float(err[k:].max() - err[k]) / extent,
        "moved": float(np.linalg.norm(moved.x[-1] - moved_goal)) / extent,
        "wf": float(np.abs(dmp.weights).max() / max(np.abs(f).max(), 1e-300)),
        "peak_acc": float(np.linalg.norm(rep.a, axis=1).max()),
        "peak_acc_joint": float(np.abs(rep.a).max()),
    }


def demo_peak_acc(demo: Demo) -> tuple[float, float]:
    """The demo's peak acceleration: of the norm over joints, and of any one joint."""
    from dmpctl.core.derivatives import velocity_acceleration

    _, a = velocity_acceleration(demo.t - demo.t[0], demo.y)
    return float(np.linalg.norm(a, axis=1).max()), float(np.abs(a).max())


def form_table(demos) -> tuple[list[str], dict]:
    """Rows of the form comparison and the raw numbers per (label, n)."""
    raw = {}
    for label, gate, alpha, *more in CANDIDATES:
        for n in KERNELS:
            k = n + (more[0] if more else 0)
            raw[label, n] = {name: measure(d, gate, alpha, k) for name, d in demos}
    lines = [
        f"{'form':33s} {'N':>3s} {'rmse med':>9s} {'rmse max':>9s} {'at T max':>9s} "
        f"{'after max':>9s} {'moved max':>9s} {'|w|/|f|':>9s} {'pour.2 acc':>16s}"
    ]
    for (label, n), per in raw.items():
        col = {k: np.array([m[k] for m in per.values()]) for k in next(iter(per.values()))}
        pour = per["pour.2"]
        lines.append(
            f"{label:33s} {n:3d} {np.median(col['rmse']):9.2e} {col['rmse'].max():9.2e} "
            f"{col['at_T'].max():9.2e} {col['after'].max():9.2e} {col['moved'].max():9.2e} "
            f"{col['wf'].max():9.2e} {pour['peak_acc']:7.3f} / {pour['peak_acc_joint']:6.3f}"
        )
    return lines, raw


def ee_pose_primitive():
    """The shipped ee_pose primitive as ``make library`` learns it (this code's defaults)."""
    from dmpctl.learning import LearnOptions, fit, read_file

    opts = LearnOptions()
    return fit(read_file(str(HERE.parent / "sample_data" / "ee_pose_ros2.mcap"), opts), opts)


def orientation_rows(prim) -> tuple[list[str], dict]:
    """Turns of 10 to 180 degrees from the learned start about the demonstrated axis and
    two axes perpendicular to it, in each orientation mode.

    Per mode and axis, over the angles: the largest ``swing`` (how much farther from the
    goal the orientation gets than it started, max over t of ``angle(q(t), g) - angle(q0,
    g)``), the largest ``path`` ratio (angle travelled, the integral of |omega|, over the
    start-goal angle) and the largest final error ``angle(q(T), g)``.
    """
    from dmpctl.core import quaternion as Q
    from dmpctl.core.primitive import RolloutRequest

    q0 = prim.q0
    turn = Q.to_rotation_vector(Q.qmul(prim.q_goal, Q.qconj(q0)))
    a = turn / np.linalg.norm(turn)
    b = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    b /= np.linalg.norm(b)
    axes = {"demonstrated": a, "perpendicular 1": b, "perpendicular 2": np.cross(a, b)}
    angles = np.array([10, 17, 30, 45, 60, 90, 120, 150, 180])
    raw, lines = {}, []
    for mode in ("absolute", "relative"):
        for label, axis in axes.items():
            rows = []
            for deg in angles:
                th = np.radians(deg) - 1e-9  # 180: the short way, not its sign flip
                g = Q.qmul(Q.from_rotation_vector(th * axis), q0)
                req = RolloutRequest(
                    options={"goal_quat": g, "orientation": mode},
                    dt=prim.dt / 4,
                    t_end=2 * prim.tau,
                )
                r = prim.rollout(req)
                q, t = r.orientation, r.traj.t
                dist = Q.qdist(q, g[None])
                k = int(np.argmin(np.abs(t - prim.tau)))
                w = np.linalg.norm(
                    Q.angular_velocity_from_rate(q, np.gradient(q, t, axis=0)), axis=1
                )
                travelled = float(np.sum(0.5 * (w[1:] + w[:-1]) * np.diff(t)))
                rows.append(
                    (dist[: k + 1].max() - dist[0], travelled / th, dist[k], dist[k:].max())
                )
            raw[mode, label] = rows
            col = np.array(rows)
            lines.append(
                f"{mode:9s} {label:16s} {np.degrees(col[:, 0].max()):10.2f} "
                f"{col[:, 1].max():8.3f} {col[:, 2].max():10.2e} {col[:, 3].max():12.2e}"
            )
    head = f"{'mode':9s} {'axis':16s} {'swing deg':>10s} {'path':>8s} {'err at T':>10s} "
    head += f"{'max after T':>12s}"
    return [head] + lines, raw


def library_rows(path: Path) -> list[str]:
    """Every discrete and Cartesian primitive of the library at ``path``: its default
    rollout to 3T at a tenth of its dt; ``|x(T) - g|`` and ``max over [T, 3T] |x - g| -
    |x(T) - g|`` relative to the extent of the rollout's positions (the norm of their
    ranges), and for a pose the same of the angle to the goal orientation (rad)."""
    from dmpctl.catalog import load_primitive
    from dmpctl.core import quaternion as Q
    from dmpctl.core.primitive import RolloutRequest
    from dmpctl.storage import Library

    lib = Library(path)
    lines = [
        f"{'primitive':14s} {'kind':9s} {'form':12s} {'at T':>9s} {'after':>9s} {'angle at T':>10s}"
    ]
    worst = [0.0, 0.0]
    for name in lib.names():
        prim = load_primitive(lib, name)
        if prim.kind not in ("discrete", "cartesian"):
            continue
        T = prim.duration
        r = prim.rollout(RolloutRequest(dt=prim.dt / 10, t_end=3 * T))
        x, t = r.path.x, r.path.t
        extent = float(np.linalg.norm(np.ptp(x, axis=0)))
        err = np.linalg.norm(x - r.goal, axis=1) / extent
        k = int(np.argmin(np.abs(t - T)))
        after = float(err[k:].max() - err[k])
        worst = [max(worst[0], err[k]), max(worst[1], after)]
        angle = ""
        if r.orientation is not None:
            dist = Q.qdist(r.orientation, prim.q_goal[None])
            angle = f"{dist[k]:10.1e}"
        form = getattr(getattr(prim, "dmp", prim), "gate", "")
        lines.append(f"{name:14s} {prim.kind:9s} {form:12s} {err[k]:9.1e} {after:9.1e} {angle}")
    lines.append(f"{'worst':14s} {'':9s} {'':12s} {worst[0]:9.1e} {worst[1]:9.1e}")
    return lines


def target_rows(raw: dict, demo_acc: tuple[float, float]) -> list[str]:
    """Issue 17's targets for the default form (DEFAULT_GATE, DEFAULT_ALPHA)."""
    from dmpctl.core.defaults import DEFAULT_ALPHA, DEFAULT_GATE

    label = next(c[0] for c in CANDIDATES if c[1:] == (DEFAULT_GATE, DEFAULT_ALPHA))

    def col(form: str, n: int, key: str) -> np.ndarray:
        return np.array([m[key] for m in raw[form, n].values()])

    out = [f"default form: {label}"]
    at_t = max(col(label, n, "at_T").max() for n in KERNELS)
    after = max(col(label, n, "after").max() for n in KERNELS)
    out.append(f"max |x(T) - g| / extent, every demo and N: {at_t:.1e} (target <= 1e-4)")
    out.append(f"max over [T, 3T] |x - g| - |x(T) - g|, / extent: {after:.1e} (target <= 1e-6)")
    for n in KERNELS:
        new, ref = col(label, n, "rmse"), col("v1 alpha=4.6", n, "rmse")
        out.append(
            f"rmse at {n} kernels / alpha 4.6 ungated: "
            f"median {np.median(new) / np.median(ref):.2f}, "
            f"max {new.max() / ref.max():.2f}, demos no worse {int((new <= ref).sum())}/{new.size}"
            " (target <= 1)"
        )
    for n in KERNELS:
        new, ref = col(label, n, "rmse"), col("v1 alpha=4.6, N+2 kernels", n, "rmse")
        out.append(
            f"rmse at {n} kernels / alpha 4.6 ungated at {n + 2} kernels (as many weights): "
            f"median {np.median(new) / np.median(ref):.2f}, max {new.max() / ref.max():.2f}"
        )
    for n in KERNELS:
        new, ref = col(label, n, "rmse"), col("linear_fast alpha=2", n, "rmse")
        more = col("linear_fast alpha=2, N+1 kernels", n, "rmse")
        out.append(
            f"rmse at {n} kernels / linear_fast at {n} kernels: median "
            f"{np.median(new) / np.median(ref):.2f}; linear_fast at {n + 1} / at {n}: median "
            f"{np.median(more) / np.median(ref):.2f}"
        )
    new, old = col(label, 10, "rmse"), col("v1 alpha=15", 10, "rmse")
    out.append(
        "rmse at 10 kernels, today's default / this: "
        f"median {np.median(old) / np.median(new):.1f}, "
        f"max {old.max() / new.max():.1f} (target >= 3)"
    )
    pour = raw[label, 20]["pour.2"]
    out.append(
        f"pour.2 at 20 kernels, peak acceleration / the demo's: "
        f"{pour['peak_acc'] / demo_acc[0]:.3f} (norm), {pour['peak_acc_joint'] / demo_acc[1]:.3f} "
        "(one joint) (target within 5%)"
    )
    return out


def lwr_rows(demos) -> list[str]:
    """The end of the default form fitted by locally weighted regression (whose last kernel,
    tail and Pastor weights are refitted under the end rows), per kernel count."""
    from dmpctl.core.defaults import DEFAULT_ALPHA, DEFAULT_GATE

    out = []
    for n in KERNELS:
        per = [measure(d, DEFAULT_GATE, DEFAULT_ALPHA, n, "lwr") for _, d in demos]
        out.append(
            f"lwr at {n} kernels: max |x(T) - g| / extent {max(m['at_T'] for m in per):.1e}, "
            f"max excess over [T, 3T] {max(m['after'] for m in per):.1e}, "
            f"median rmse {np.median([m['rmse'] for m in per]):.2e}"
        )
    return out


def main() -> int:
    demos = bench_demos()
    lines, raw = form_table(demos)
    print("Part 1: forms of the forcing term (errors relative to each demo's extent; max over")
    print(f"the {len(demos)} demos: the 12 benchmark demos and pour.2)")
    norm, joint = demo_peak_acc(demos[-1][1])
    print(f"pour.2 demo peak acceleration: {norm:.3f} (norm over joints) / {joint:.3f} (one joint)")
    print()
    print("\n".join(lines))
    print()
    print("\n".join(target_rows(raw, (norm, joint))))
    print("\n".join(lwr_rows(demos)))
    prim = ee_pose_primitive()
    rows, _ = orientation_rows(prim)
    print()
    print("Part 2: goal orientations turned 10, 17, 30, 45, 60, 90, 120, 150 and 180 degrees from")
    print(
        "ee_pose's start (its demo turns "
        f"{np.degrees(np.linalg.norm(prim.dmp.x0[3:])):.0f} degrees); worst over the angles:"
    )
    print("swing = max over [0, T] of angle(q, goal) - angle(start, goal); path = angle")
    print("travelled / angle(start, goal); errors in rad")
    print()
    print("\n".join(rows))
    print()
    print("Part 3: every discrete and Cartesian primitive of library/primitives.h5 (its default")
    print("rollout to 3T; errors relative to the extent of its positions)")
    print()
    print("\n".join(library_rows(HERE.parent / "library" / "primitives.h5")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
