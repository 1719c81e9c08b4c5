"""Rollout of each primitive kind from the CLI options, and the shared outputs.

``rollout`` parses its options once; :func:`roll` dispatches on the
primitive's kind (discrete, rhythmic, cartesian) and returns the trajectory,
the summary printed by ``--json`` and, for poses, the orientation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dmpctl.cli.options import parse_floats, parse_vector
from dmpctl.errors import UsageError

POSITION = ("x", "y", "z")


@dataclass
class RolloutRequest:
    """The ``rollout`` options, as given (None: not given)."""

    start: tuple = ()
    goal: tuple = ()
    v0: tuple = ()
    duration: float | None = None
    tau: float | None = None
    dt: float | None = None
    cycles: float | None = None
    amplitude: str | None = None
    anchor: tuple = ()
    period: float | None = None
    start_quat: str | None = None
    goal_quat: str | None = None
    limits: object = None
    fit_limits: bool = False
    obstacles: object = None  # dmpctl.core.coupling.obstacles.Obstacles
    avoidance: str = "park"
    lam: float | None = None
    beta: float | None = None
    gamma: float | None = None


@dataclass
class Rolled:
    """A rollout: the trajectory written to CSV, its summary, and poses for MCAP/Rerun."""

    traj: object
    summary: dict
    pose: tuple | None = None  # (t, xyz (n, 3), quat wxyz (n, 4))
    path: object = None  # what --rrd draws as the path (positions only for poses)
    extra: dict = field(default_factory=dict)


def check_dt(dt, duration):
    if dt is None:
        return None
    if dt <= 0:
        raise UsageError(f"--dt must be positive, got {dt!r}")
    if dt > duration:
        raise UsageError(f"--dt ({dt:g} s) is longer than the duration ({duration:g} s)")
    return dt


def resolve_duration(base: float, duration, tau):
    if duration is not None and tau is not None:
        raise UsageError("give --duration or --tau, not both")
    if tau is not None:
        if tau <= 0:
            raise UsageError(f"--tau must be positive, got {tau!r}")
        return base * tau
    if duration is not None and duration <= 0:
        raise UsageError(f"--duration must be positive, got {duration!r}")
    return base if duration is None else duration


def _refuse(req: RolloutRequest, kind: str, options: dict) -> None:
    for opt, value in options.items():
        if value not in (None, (), False):
            raise UsageError(f"{opt} does not apply to {kind} primitives")


def peaks_summary(names, traj, goal, limits) -> dict:
    from dmpctl.core.batch import peak

    pv, pa = peak(np.abs(traj.v)), peak(np.abs(traj.a))
    out = {
        "duration": float(traj.t[-1]),
        "dt": float(traj.t[1] - traj.t[0]),
        "n_steps": int(traj.n_steps),
        "start": dict(zip(names, traj.x[0].tolist(), strict=True)),
    }
    if goal is not None:
        err = np.abs(traj.x[-1] - goal)
        out["goal"] = dict(zip(names, np.asarray(goal).tolist(), strict=True))
        out["final_error"] = float(err.max())
        out["final_error_per_dim"] = dict(zip(names, err.tolist(), strict=True))
    out["peak_vel"] = dict(zip(names, pv.tolist(), strict=True))
    out["peak_acc"] = dict(zip(names, pa.tolist(), strict=True))
    out["within_limits"] = bool(limits.held(pv[None], pa[None])[0])
    return out, pv, pa


def roll(prim, req: RolloutRequest) -> Rolled:
    """Roll ``prim`` out as ``req`` asks (see the ``rollout`` command's help)."""
    if req.obstacles is not None and prim.kind != "discrete":
        raise UsageError(f"obstacle avoidance is for discrete primitives, not {prim.kind} ones")
    if prim.kind == "rhythmic":
        return _rhythmic(prim, req)
    if prim.kind == "cartesian":
        return _cartesian(prim, req)
    return _discrete(prim, req)


def _scale_for_limits(limits, pv, pa) -> float:
    return float(limits.scale_needed(pv[None], pa[None])[0]) * (1 + 1e-3)


def _discrete(prim, req: RolloutRequest) -> Rolled:
    from dmpctl.core.discrete.rollout import rollout

    _refuse(
        req,
        "discrete",
        {
            "--cycles": req.cycles,
            "--amplitude": req.amplitude,
            "--anchor": req.anchor,
            "--period": req.period,
            "--start-quat": req.start_quat,
            "--goal-quat": req.goal_quat,
        },
    )
    names = prim.names
    x0 = parse_vector(req.start, names, prim.x0, "--start")
    g = parse_vector(req.goal, names, prim.goal, "--goal")
    v = parse_vector(req.v0, names, prim.v0 * 0.0, "--v0")
    T = resolve_duration(prim.tau, req.duration, req.tau)
    dt = check_dt(req.dt, T)
    goal = prim.goal if g is None else g
    lam = req.lam
    if req.obstacles is not None and req.avoidance == "park":
        # lambda has units of length^2: it is given relative to the learned
        # movement's size.
        from dmpctl.core.coupling.obstacles import relative_lambda

        lam = relative_lambda(prim, req.lam)

    def run(duration):
        if req.obstacles is None:
            return rollout(prim, x0=x0, goal=g, duration=duration, dt=dt, v0=v)
        from dmpctl.core.coupling.obstacles import rollout_avoiding

        return rollout_avoiding(
            prim,
            req.obstacles,
            req.avoidance,
            lam=lam,
            beta=req.beta,
            gamma=req.gamma,
            x0=x0,
            goals=g,
            v0=v,
            duration=duration,
            dt=dt,
        ).run(0)

    traj = run(T)
    summary, pv, pa = peaks_summary(names, traj, goal, req.limits)
    if req.fit_limits and req.limits.active and not summary["within_limits"]:
        if v is not None:
            raise UsageError("--fit-limits cannot stretch a given --v0")
        # With obstacles the stretched rollout is not an exact rescaling: check it again.
        traj = run(T * _scale_for_limits(req.limits, pv, pa))
        summary, _, _ = peaks_summary(names, traj, goal, req.limits)
    if req.obstacles is not None:
        from dmpctl.core.coupling.obstacles import min_clearance

        summary["min_clearance"] = float(min_clearance(traj.x, req.obstacles, traj.t))
        summary["avoidance"] = req.avoidance
        if req.avoidance == "park":
            summary["lambda"] = lam
    return Rolled(traj, summary, path=traj)


def avoid_batch(prim, obstacles, method, lam, beta, gamma, starts, goals, duration, dt):
    """Rollouts of many runs around obstacles (vectorized across runs), a BatchTrajectory."""
    from dmpctl.core.coupling.obstacles import relative_lambda, rollout_avoiding

    if method == "park":
        lam = relative_lambda(prim, lam)
    return rollout_avoiding(
        prim,
        obstacles,
        method,
        lam=lam,
        beta=beta,
        gamma=gamma,
        x0=starts,
        goals=goals,
        duration=duration,
        dt=dt,
    )


def summarize_avoiding(prim, avoid: dict, starts, goals, durations, dt, limits, chunk=64):
    """Per-run summary of rollouts around obstacles, and each run's minimum clearance.

    ``avoid`` holds ``obstacles, method, lam, beta, gamma``. Runs are grouped by
    duration and integrated ``chunk`` at a time (vectorized across runs).
    """
    from dmpctl.core.batch import BatchSummary, peak
    from dmpctl.core.coupling.obstacles import min_clearance

    R, d = goals.shape
    final, pv, pa, clear = np.empty(R), np.empty((R, d)), np.empty((R, d)), np.empty(R)
    for T in np.unique(durations):
        idx = np.flatnonzero(durations == T)
        for lo in range(0, idx.size, chunk):
            sel = idx[lo : lo + chunk]
            b = avoid_batch(
                prim,
                avoid["obstacles"],
                avoid["method"],
                avoid["lam"],
                avoid["beta"],
                avoid["gamma"],
                starts[sel],
                goals[sel],
                float(T),
                dt,
            )
            pv[sel] = peak(np.abs(b.v), axis=1)
            pa[sel] = peak(np.abs(b.a), axis=1)
            final[sel] = np.abs(b.x[:, -1] - goals[sel]).max(axis=1)
            clear[sel] = min_clearance(b.x, avoid["obstacles"], b.t)
    s = BatchSummary(
        start=np.array(starts),
        goal=np.array(goals),
        duration=durations.copy(),
        final_error=final,
        peak_vel=pv,
        peak_acc=pa,
        within_limits=limits.held(pv, pa),
    )
    return s, clear


def load_obstacles(specs, path):
    """The obstacles of ``--obstacle``/``--obstacles``, or None."""
    if not specs and not path:
        return None
    from dmpctl.core.coupling.obstacles import Obstacles, parse_obstacles, read_obstacles_csv

    parts = []
    if specs:
        parts.append(parse_obstacles(specs))
    if path:
        parts.append(read_obstacles_csv(path))
    return parts[0] if len(parts) == 1 else Obstacles.stack(parts)


def _rhythmic(prim, req: RolloutRequest) -> Rolled:
    from dmpctl.core.rhythmic import rollout_rhythmic

    _refuse(
        req,
        "rhythmic",
        {
            "--goal (use --anchor)": req.goal,
            "--start-quat": req.start_quat,
            "--goal-quat": req.goal_quat,
        },
    )
    names = prim.names
    if req.duration is not None and req.cycles is not None:
        raise UsageError("give --duration or --cycles, not both")
    if req.period is not None and req.tau is not None:
        raise UsageError("give --period or --tau, not both")
    period = prim.period * req.tau if req.tau is not None else req.period
    if period is not None and period <= 0:
        raise UsageError(f"--period must be positive, got {period!r}")
    if req.cycles is not None and req.cycles <= 0:
        raise UsageError(f"--cycles must be positive, got {req.cycles!r}")
    if req.duration is not None and req.duration <= 0:
        raise UsageError(f"--duration must be positive, got {req.duration!r}")
    amp = None
    if req.amplitude is not None:
        amp = parse_floats(req.amplitude, "--amplitude")
        if len(amp) not in (1, len(names)):
            raise UsageError(f"--amplitude: 1 or {len(names)} values, got {len(amp)}")
        if any(a < 0 for a in amp):
            raise UsageError("--amplitude must not be negative")
        amp = amp[0] if len(amp) == 1 else np.array(amp)
    anchor = parse_vector(req.anchor, names, prim.anchor, "--anchor")
    x0 = parse_vector(req.start, names, prim.anchor, "--start")
    v = parse_vector(req.v0, names, np.zeros(len(names)), "--v0")

    def run(p):
        return rollout_rhythmic(
            prim,
            duration=req.duration,
            n_cycles=req.cycles,
            amplitude=amp,
            period=p,
            anchor=anchor,
            x0=x0,
            v0=v,
            dt=req.dt,
        )

    traj = run(period)
    summary, pv, pa = peaks_summary(names, traj, None, req.limits)
    used = prim.period if period is None else period
    if req.fit_limits and req.limits.active and not summary["within_limits"]:
        used = used * _scale_for_limits(req.limits, pv, pa)
        traj = run(used)
        summary, _, _ = peaks_summary(names, traj, None, req.limits)
    summary["period"] = float(used)
    summary["anchor"] = dict(
        zip(names, (prim.anchor if anchor is None else anchor).tolist(), strict=True)
    )
    return Rolled(traj, summary, path=traj)


def _quat(text: str | None, what: str):
    if text is None:
        return None
    q = np.array(parse_floats(text, what))
    if q.shape != (4,):
        raise UsageError(f"{what}: expected 4 values (w, x, y, z), got {q.size}")
    n = np.linalg.norm(q)
    if n == 0:
        raise UsageError(f"{what}: the zero quaternion is not a rotation")
    return q / n


def _position(texts, base, what: str):
    """A Cartesian position from x,y,z values or x=/y=/z= pairs (the pose's first 3 dims)."""
    return parse_vector(texts, POSITION, base, what)


def _cartesian(prim, req: RolloutRequest) -> Rolled:
    from dmpctl.core.cartesian import rollout_cartesian
    from dmpctl.core.quaternion import qdist
    from dmpctl.core.trajectory import Trajectory

    _refuse(
        req,
        "cartesian",
        {
            "--cycles": req.cycles,
            "--amplitude": req.amplitude,
            "--anchor": req.anchor,
            "--period": req.period,
        },
    )
    x0 = _position(req.start, prim.x0, "--start")
    g = _position(req.goal, prim.goal, "--goal")
    v = _position(req.v0, np.zeros(3), "--v0")
    q0 = _quat(req.start_quat, "--start-quat")
    qg = _quat(req.goal_quat, "--goal-quat")
    T = resolve_duration(prim.tau, req.duration, req.tau)
    dt = check_dt(req.dt, T)

    def run(duration):
        return rollout_cartesian(
            prim, x0=x0, goal=g, q0=q0, q_goal=qg, duration=duration, dt=dt, v0=v
        )

    def summarize(pose):
        path = Trajectory(pose.t, pose.position, pose.velocity, pose.acceleration, POSITION)
        goal = prim.goal if g is None else g
        summary, pv, pa = peaks_summary(POSITION, path, goal, req.limits)
        q_target = prim.q_goal if qg is None else qg
        summary["final_angle_error"] = float(qdist(pose.orientation[-1], q_target))
        summary["peak_angular_vel"] = float(np.linalg.norm(pose.angular_velocity, axis=1).max())
        summary["peak_angular_acc"] = float(np.linalg.norm(pose.angular_acceleration, axis=1).max())
        return path, summary, pv, pa

    pose = run(T)
    path, summary, pv, pa = summarize(pose)
    if req.fit_limits and req.limits.active and not summary["within_limits"]:
        if v is not None:
            raise UsageError("--fit-limits cannot stretch a given --v0")
        pose = run(T * _scale_for_limits(req.limits, pv, pa))
        path, summary, _, _ = summarize(pose)
    return Rolled(
        pose.to_trajectory(), summary, pose=(pose.t, pose.position, pose.orientation), path=path
    )


def limit_dims(prim) -> int:
    """Dimensions --max-vel/--max-acc apply to: a pose's position, else every dimension."""
    return 3 if prim.kind == "cartesian" else prim.n_dims
