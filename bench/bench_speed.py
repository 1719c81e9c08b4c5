"""The missed speed targets of issue 20, old beside new in the same run.

Usage::

    python bench/bench_speed.py [--baseline REV] [--rounds N] [--quick]
    python bench/bench_speed.py | python bench/section.py speed "Speed targets (issue 20)" \\
        "python bench/bench_speed.py"

The machine is shared, so absolute times drift with the load: every measurement runs in a
child interpreter, alternately on the checkout's ``dmpctl`` ("new") and on ``dmpctl`` of the
revision ``--baseline`` ("old", exported with ``git archive`` into a temporary folder), for
``--rounds`` rounds; each cell keeps its lowest time over the rounds, of the wall clock and
of the process's CPU time. The 1-minute load average is printed before and after. BLAS
runs on one thread (as in bench_core.py).

Measured, each the lowest of repeated calls after a warm-up, garbage collector off:

* ``rollout``: one 1000-step 3-D rollout with 5 obstacles (the scene of bench_obstacles.py's
  timings), park and steering, target <= 5 ms (compiled since issue 20's numba step: the
  process's first call loads the machine code from numba's cache, or compiles it; the
  warm-up call of ``timed`` takes that), and the fraction of samples where the field is
  exactly 0.
* ``learn``: ``learn(Demo(t, y), 50)`` on the six 1000 x 7 demos of bench/demos.py, the
  median over them, target <= 0.5 ms; and the same with every cache a learn keeps for the
  next cleared before each call (what a demonstration of a new length costs); and the
  first demo's learn stage by stage (the regression data, the regressors with the end
  rows, the normal equations), where the tree has the gated fit (``-`` in the old column
  otherwise); and how far activations rounded one unit in the last place differently move
  the weights (:func:`ulp_sensitivity`: why a faster learn must keep every rounding).
* ``each``: one 2,000-sample 7-joint JointState MCAP (100 Hz, zstd chunks) through what
  ``learn --each`` does per file, stage by stage: open (the bytes), scan (the records),
  decode (messages to a Demo), preprocess, fit, quality (reproduction errors), record (the
  library record and listing), transfer (a worker's result pickled and unpickled), write
  (the client's library write, per record of a batch of 20). Target <= 5 ms per file. The
  same file is read again and again, so what a learn keeps for the next (the kernel
  responses of a rollout grid, matrix powers, end-row weights, keyed by the
  demonstration's length) is warm; the ``new`` rows meet a length not seen before at every
  call, as a fleet's recordings of other lengths do (:func:`new_lengths`).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import pickle
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
#: The revision before issue 20's speed work.
BASELINE = "1bd3556"
BATCH = 20


def timed(fn, budget: float, min_reps: int = 5, max_reps: int = 400) -> np.ndarray:
    """Lowest wall and CPU time of ``fn()`` in seconds over repeated calls, gc off: (2,).

    After a warm-up call. The lowest, not the median: with 8 developers on 2 cores this
    process gets a fraction of a core, and a median mostly measures the time slices of
    others. The CPU time (``time.process_time``) leaves out the time the process waited
    for a core, but not what others' use of the caches costs it.
    """
    fn()
    walls: list[float] = []
    cpus: list[float] = []
    gc.disable()
    try:
        start = time.perf_counter()
        while len(walls) < min_reps or (
            time.perf_counter() - start < budget and len(walls) < max_reps
        ):
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
    finally:
        gc.enable()
    return np.array([min(walls), min(cpus)])


# --- measurements (in the child) ---------------------------------------------------------------


def measure_rollout(budget: float) -> dict:
    sys.path.insert(0, str(HERE))
    from bench_obstacles import rollout_avoiding, timing_scene

    from dmpctl.core.coupling import bind
    from dmpctl.core.coupling.avoidance import avoidance

    _, _, dmp, obs, _, _ = timing_scene()
    out = {}
    for method in ("park", "steering"):
        out[f"rollout {method}"] = timed(lambda m=method: rollout_avoiding(dmp, obs, m), budget)
        tr = rollout_avoiding(dmp, obs, method)
        try:
            (term,) = bind([avoidance(obs, method)], dmp.tau, dmp)
        except TypeError:  # the baseline's bind takes no primitive
            (term,) = bind([avoidance(obs, method)], dmp.tau)
        phi = term(tr.x[0], tr.v[0] * dmp.tau, 0.0)
        out[f"zero fraction {method}"] = np.full(2, np.mean(~np.any(phi != 0.0, axis=1)))
    return out


def measure_learn(budget: float) -> dict:
    sys.path.insert(0, str(HERE))
    from demos import make_demos

    import dmpctl

    demos = [dmpctl.Demo(d.t, d.y) for d in make_demos() if d.y.shape[1] == 7]
    times = [timed(lambda d=d: dmpctl.learn(d, 50), budget) for d in demos]
    cold = [timed(lambda d=d: (clear_caches(), dmpctl.learn(d, 50)), budget) for d in demos]
    out = {"learn": np.median(times, axis=0), "learn cold": np.median(cold, axis=0)}
    out["ulp sensitivity"] = np.full(2, ulp_sensitivity(demos))
    return {**out, **learn_stages(demos[0], budget)}


def ulp_sensitivity(demos) -> float:
    """The median over ``demos`` of ``max |dw| / max |w|`` when every kernel activation of
    the fit is moved by at most one unit in the last place (seeded): how far a learn that
    rounds differently anywhere (another order of a sum, another exp) moves the weights."""
    import dmpctl
    from dmpctl.core.basis import Kernels

    rng = np.random.default_rng(0)
    exact = [dmpctl.learn(d, 50).weights for d in demos]
    relative = Kernels._relative

    def rounded(self, s, *args, **kwargs):
        psi, dpsi = relative(self, s, *args, **kwargs)
        psi *= 1.0 + rng.integers(-1, 2, psi.shape) * np.finfo(float).eps
        return psi, dpsi

    Kernels._relative = rounded
    try:
        moved = [dmpctl.learn(d, 50).weights for d in demos]
    finally:
        Kernels._relative = relative
    change = [np.abs(b - a).max() / np.abs(a).max() for a, b in zip(exact, moved, strict=True)]
    return float(np.median(change))


def learn_stages(demo, budget: float) -> dict:
    """The learn of ``demo`` stage by stage, in a tree with the gated fit (else nothing):
    the regression data (``fit_samples``), the regressors and end rows (``columns``) and
    the normal equations (``_ridge``), on what the learn itself computes."""
    try:
        from dmpctl.core.discrete import fit as F
        from dmpctl.core.discrete import gated_fit as G
    except ImportError:
        return {}
    from dmpctl.core.basis import kernel_width_in_time, place_kernels
    from dmpctl.core.defaults import DEFAULT_GATE, DEFAULT_K, DEFAULT_RIDGE

    K, alpha = DEFAULT_K, F.DEFAULT_ALPHA
    args = ("pastor", K, 2.0 * np.sqrt(K), alpha, DEFAULT_GATE)
    x = F.fit_samples(demo, *args)
    kernels = place_kernels("time", 50, alpha)
    width = kernel_width_in_time(kernels, alpha)
    gated = G.GatedFit(DEFAULT_GATE, alpha, "pastor", K, 2.0 * np.sqrt(K))
    cols = gated.columns(kernels, x, width)
    (a, b), norms = cols.rows, np.sqrt(cols.norms)
    stacked = getattr(cols, "stacked", None)
    end = G.END_WEIGHT

    def solve() -> None:
        extra = () if stacked is None else (stacked,)
        G._ridge(cols.phi, norms, cols.f, a * end, b * end, DEFAULT_RIDGE, *extra)

    return {
        "learn: fit_samples": timed(lambda: F.fit_samples(demo, *args), budget),
        "learn: columns": timed(lambda: gated.columns(kernels, x, width), budget),
        "learn: normal equations": timed(solve, budget),
    }


def clear_caches() -> None:
    """Forget what a learn keeps for the next one (cached responses, matrix powers, end-row
    weights): a demonstration of a length not seen before. In both trees, where they exist."""
    import importlib

    for module, names in (
        ("dmpctl.core.discrete.endpoint", ("end_weights",)),
        ("dmpctl.core.lti", ("matrix_powers", "hermite_step")),
        ("dmpctl.core.discrete.responses", ("clear_cache",)),
    ):
        try:
            mod = importlib.import_module(module)
        except ImportError:
            continue
        for name in names:
            fn = getattr(mod, name, None)
            clear = getattr(fn, "cache_clear", fn if name == "clear_cache" else None)
            if clear is not None:
                clear()


def write_recording(path: str, n: int = 2000) -> None:
    """A 7-joint JointState MCAP, 100 Hz (bench_io.py's recording, shorter)."""
    sys.path.insert(0, str(HERE))
    from bench_io import make_recording

    make_recording(path, n)


def _mcap_stages(data: bytes, name: str):
    """``scan()`` (the records, the topic's messages kept) and ``decode()`` (them to demos).

    Through the internals of either layout of dmpctl.io: the old one (``_open_topic``,
    ``_decode``, ...) or the one with :mod:`dmpctl.io.recording`.
    """
    from dmpctl.io import mcap

    if hasattr(mcap, "_open_topic"):
        top = mcap._open_topic(data, name, None)

        def decode_old() -> list:
            lt, ex = mcap._decode(top, None)
            s = mcap._samples(top, lt, ex, time_source="header", dedupe=False, gap=1.0)
            return mcap._demos(top, ex, s, mcap.sha256_of(data))

        return (lambda: mcap._open_topic(data, name, None)), decode_old
    from dmpctl.io.msgdecode import Factories
    from dmpctl.io.recording import Recording, keep_channels, read_recording, read_request

    request = read_request()
    sc = mcap.scan(data, keep=keep_channels(request))

    def decode_new() -> list:
        rec = Recording(sc, name, mcap.sha256_of(data), "mcap", Factories())
        return read_recording(rec, request)

    return (lambda: mcap.scan(data, keep=keep_channels(request))), decode_new


def measure_each(budget: float, path: str, folder: str) -> dict:
    from dmpctl.catalog import provenance, record_from_primitive
    from dmpctl.io.common import load_source
    from dmpctl.io.preprocess import dimension_warnings, prepare
    from dmpctl.learning import LearnOptions, fit, fit_quality, learn_file
    from dmpctl.parallel.each import _learn_files
    from dmpctl.storage import Library, default_index

    opts = LearnOptions()
    data, name = load_source(path)
    scan, decode = _mcap_stages(data, name)
    demos = decode()
    ready = [prepare(d, resample=False, dt=None, smooth_window=None, trim=False) for d in demos]
    prim = fit(ready, opts)

    def preprocess() -> None:
        for d in demos:
            dimension_warnings(prepare(d, resample=False, dt=None, smooth_window=None, trim=False))

    def record() -> None:
        meta = {"provenance": provenance(ready, opts.record_options()), "fit": {}}
        rec = record_from_primitive(prim, meta=meta)
        {**default_index(rec), **prim.listing()}

    task = ([(0, path, "p")], opts, (), "", os.getcwd())
    result = _learn_files(*task)
    items = [learn_file(path, f"p{i}", opts) for i in range(BATCH)]
    runs = iter(range(10**6))

    def write() -> None:
        lib = Library(Path(folder) / f"lib{next(runs)}.h5")
        lib.put_many(
            {it.name: it.record for it in items}, index={it.name: it.index for it in items}
        )

    out = {
        "open": timed(lambda: load_source(path), budget),
        "scan": timed(scan, budget),
        "decode": timed(decode, budget),
        "preprocess": timed(preprocess, budget),
        "fit": timed(lambda: fit(ready, opts), budget),
        "quality": timed(lambda: fit_quality(prim, ready), budget),
        "record": timed(record, budget),
        "transfer": timed(lambda: pickle.loads(pickle.dumps(result)), budget),
        "write": timed(write, budget, 3, 20) / BATCH,
        "learn_file": timed(lambda: learn_file(path, "p", opts), budget),
        **new_lengths(budget, folder, opts),
    }
    out["per file"] = out["learn_file"] + out["transfer"] + out["write"]
    out["per file new"] = out["learn_file new"] + out["transfer"] + out["write"]
    return out


#: Recordings of as many other lengths (2,000 + k samples) for the ``new`` rows.
NEW_LENGTHS = 24


def new_lengths(budget: float, folder: str, opts) -> dict:
    """``quality`` and ``learn_file`` where every call meets a length not seen before (a
    fleet's recordings differ in length): each call on the next of NEW_LENGTHS recordings
    of 2,000 + k samples (others for the two timings), nothing cleared in between."""
    from dmpctl.learning import fit, fit_quality, learn_file, read_file

    def paths(first: int) -> list[str]:
        out = [os.path.join(folder, f"n{first + k}.mcap") for k in range(NEW_LENGTHS)]
        for k, p in enumerate(out):
            write_recording(p, first + k)
        return out

    fitted = []
    for p in paths(2100):
        ready = read_file(p, opts)
        fitted.append((fit(ready, opts), ready))
    quality = iter(fitted)
    files = iter(paths(2000))
    reps = NEW_LENGTHS - 1  # the warm-up call takes one
    return {
        "quality new": timed(lambda: fit_quality(*next(quality)), budget, reps, reps),
        "learn_file new": timed(lambda: learn_file(next(files), "p", opts), budget, reps, reps),
    }


def child(args) -> int:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1), tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "joint_states.mcap")
        write_recording(path)
        out = {}
        if "rollout" in args.parts:
            out.update(measure_rollout(args.budget))
        if "learn" in args.parts:
            out.update(measure_learn(args.budget))
        if "each" in args.parts:
            out.update(measure_each(args.budget, path, tmp))
    print(json.dumps({k: v.tolist() for k, v in out.items()}))
    return 0


# --- the parent: old and new, interleaved ------------------------------------------------------


def export(rev: str, folder: str) -> str:
    """``dmpctl`` of ``rev`` in ``folder`` (git archive)."""
    tar = os.path.join(folder, "dmpctl.tar")
    subprocess.run(
        ["git", "-C", str(ROOT), "archive", "-o", tar, rev, "dmpctl"], check=True, text=True
    )
    with tarfile.open(tar) as t:
        t.extractall(folder, filter="data")
    return folder


def run_child(tree: str, args) -> dict:
    env = {**os.environ, "PYTHONPATH": tree, "OPENBLAS_NUM_THREADS": "1"}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    cmd = [sys.executable, __file__, "--child", "--budget", str(args.budget)]
    cmd += ["--parts", ",".join(args.parts)]
    done = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
    return {k: np.array(v) for k, v in json.loads(done.stdout.strip().splitlines()[-1]).items()}


TARGETS = {
    "rollout park": 5e-3,
    "rollout steering": 5e-3,
    "learn": 0.5e-3,
    "per file": 5e-3,
    "per file new": 5e-3,
}
EACH = ("open", "scan", "decode", "preprocess", "fit", "quality", "record", "transfer", "write")


def head() -> str:
    """The checkout's commit, and whether its dmpctl has uncommitted changes."""
    git = ["git", "-C", str(ROOT)]
    rev = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    dirty = subprocess.run([*git, "diff", "--quiet", "HEAD", "--", "dmpctl"]).returncode
    return rev.stdout.strip() + (", dmpctl modified" if dirty else "")


def report(old: dict, new: dict, args, loads: tuple[float, float], rev: str) -> str:
    def ms(v: float) -> str:
        return f"{v * 1e3:.3g}"

    lines = [
        f"Old: dmpctl at {rev}; new: this checkout ({head()}). {args.rounds} rounds, old and new "
        "alternating, each cell the lowest time of repeated calls over the rounds; 1-minute "
        f"load average {loads[0]:.1f} before and {loads[1]:.1f} after, on a 2-core machine "
        "shared with other developers: absolute times are inflated, compare the columns.",
        "",
        "wall: the lowest wall time; CPU: the lowest CPU time of the process (see timed()).",
        "",
        f"{'measurement':48s} {'target':>7s} {'wall ms':>17s} {'CPU ms':>17s} {'old/new':>7s}",
        f"{'':48s} {'':>7s} {'old':>8s} {'new':>8s} {'old':>8s} {'new':>8s} {'CPU':>7s}",
    ]
    rows = [
        ("rollout park", "one 1000-step 3-D rollout, 5 obstacles, park"),
        ("rollout steering", "one 1000-step 3-D rollout, 5 obstacles, steering"),
        ("learn", "learn 1000 x 7, 50 kernels (median of 6 demos)"),
        ("learn cold", "  the same with every cache cleared before each"),
        ("learn: fit_samples", "  demo 1: targets, gate signals (fit_samples)"),
        ("learn: columns", "  demo 1: regressors and end rows (columns)"),
        ("learn: normal equations", "  demo 1: normal equations and solve"),
        *[(k, f"learn --each, 2,000 x 7 MCAP: {k}") for k in EACH],
        ("learn_file", "  learn_file (open to record)"),
        ("per file", "  per file: learn_file + transfer + write"),
        ("quality new", "  quality, a length not seen before each time"),
        ("learn_file new", "  learn_file, a length not seen before each time"),
        ("per file new", "  per file, a length not seen before each time"),
    ]
    for key, label in rows:
        if key not in new:
            continue
        target = f"<= {ms(TARGETS[key])}" if key in TARGETS else ""
        (nw, nc), missing = new[key], key not in old
        (ow, oc) = (nw, nc) if missing else old[key]
        ow_, oc_, ratio = ("-", "-", "-") if missing else (ms(ow), ms(oc), f"{oc / nc:.2f}")
        lines.append(
            f"{label:48s} {target:>7s} {ow_:>8s} {ms(nw):>8s} {oc_:>8s} {ms(nc):>8s} {ratio:>7s}"
        )
    for method in ("park", "steering"):
        key = f"zero fraction {method}"
        if key in new:
            lines.append(f"{method}: the field is exactly 0 at {new[key][0]:.1%} of the samples")
    if "ulp sensitivity" in new:
        lines.append(
            "learn: activations moved by one unit in the last place move the weights by "
            f"{new['ulp sensitivity'][0]:.1e} of their largest (median of the 6 demos): a "
            "faster learn must round exactly as this one to keep the weights"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=BASELINE, help="git revision of the old column")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--budget", type=float, default=0.5, help="seconds of repeats per timing")
    ap.add_argument("--parts", default="rollout,learn,each")
    ap.add_argument("--quick", action="store_true", help="1 round, short budgets")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    args.parts = args.parts.split(",")
    if args.child:
        return child(args)
    if args.quick:
        args.rounds, args.budget = 1, 0.1
    before = os.getloadavg()[0]
    best: dict[str, dict] = {"old": {}, "new": {}}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"old": export(args.baseline, tmp), "new": str(ROOT)}
        for _ in range(args.rounds):
            for which, tree in trees.items():
                for k, v in run_child(tree, args).items():
                    best[which][k] = np.minimum(v, best[which].get(k, v))
    print(report(best["old"], best["new"], args, (before, os.getloadavg()[0]), args.baseline))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
