"""Cutting a long demonstration into movements at its rests (or at given times).

Rests (``auto``). Speed is the Euclidean norm of the velocity over all
dimensions (``numpy.gradient`` on the demo's own times). A *rest* is a run of
samples whose speed is at most ``rest_speed`` times the peak speed (default
0.02, 2 %) lasting at least ``rest_time`` seconds (default 0.2 s). Movements
slow down gradually, so each rest is then narrowed to its samples slower than
1/20 of that threshold (:data:`CORE_FRACTION`), or, on noisy data, than twice
the rest's median speed if that is higher (the slowest sample if none is):
the slow start and end of a movement belong to the movement, and the narrowed
rest becomes a hold. Rests inside the demonstration are cut points; a rest at
its start becomes the first step's ``wait`` and one at its end the last step's
``hold``, so the task of the segments lasts exactly as long as the demonstration.

Times (``at=T1,T2,...``): cuts at the samples nearest to those times (seconds
from the demonstration's start); the segments cover the demo, with no holds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dmpctl.core.demo import Demo
from dmpctl.core.numbers import finite_float
from dmpctl.errors import DataError, UsageError
from dmpctl.tasks.defaults import DEFAULT_REST_SPEED, DEFAULT_REST_TIME
from dmpctl.tasks.model import Step, Task

#: A rest is narrowed to the samples slower than this fraction of the rest threshold.
CORE_FRACTION = 0.05
#: Fewest samples of a segment (what a demonstration needs).
MIN_SEGMENT_SAMPLES = 5


@dataclass(frozen=True)
class Segmentation:
    """Where a demonstration was cut.

    ``bounds`` are inclusive sample ranges ``(i0, i1)`` of the movements;
    ``holds[k]`` the seconds of rest after movement k; ``wait`` the rest before
    the first; ``rests`` the (narrowed) rests as time ranges; ``threshold`` the
    rest speed used (absolute, units per second; None for cuts at given times).
    """

    bounds: tuple[tuple[int, int], ...]
    holds: tuple[float, ...]
    wait: float
    rests: tuple[tuple[float, float], ...]
    threshold: float | None
    method: str

    def segments(self, demo: Demo) -> list[Demo]:
        """The movements as demonstrations (times not shifted)."""
        out = []
        for k, (i0, i1) in enumerate(self.bounds):
            t0, t1 = float(demo.t[i0] - demo.t[0]), float(demo.t[i1] - demo.t[0])
            meta = dict(demo.meta)
            meta["segment"] = {"index": k + 1, "t_start": t0, "t_end": t1}
            src = f"{demo.source} [{t0:.3f}, {t1:.3f}] s" if demo.source else ""
            out.append(
                Demo(
                    demo.t[i0 : i1 + 1],
                    demo.y[i0 : i1 + 1],
                    names=demo.names,
                    units=demo.units,
                    source=src,
                    meta=meta,
                )
            )
        return out

    def task(self, names: Sequence[str]) -> Task:
        """The task sequencing the segments ``names`` (one per segment) with the rests."""
        if len(names) != len(self.bounds):
            raise UsageError(f"{len(names)} names for {len(self.bounds)} segments")
        steps = tuple(
            Step(primitive=n, hold=self.holds[k], wait=self.wait if k == 0 else 0.0)
            for k, n in enumerate(names)
        )
        return Task(steps=steps)

    def to_json(self, demo: Demo) -> dict:
        return {
            "method": self.method,
            "threshold": self.threshold,
            "segments": [
                [float(demo.t[a] - demo.t[0]), float(demo.t[b] - demo.t[0])] for a, b in self.bounds
            ],
            "rests": [list(r) for r in self.rests],
            "holds": list(self.holds),
            "wait": self.wait,
        }


def speed(demo: Demo) -> np.ndarray:
    """Euclidean norm of the velocity over all dimensions, (n_steps,)."""
    return np.linalg.norm(np.gradient(demo.y, demo.t, axis=0, edge_order=1), axis=1)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive index ranges of the runs of True in ``mask``."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts = np.flatnonzero(d == 1).tolist()
    ends = (np.flatnonzero(d == -1) - 1).tolist()
    return list(zip(starts, ends, strict=True))


def segment_auto(
    demo: Demo,
    rest_speed: float = DEFAULT_REST_SPEED,
    rest_time: float = DEFAULT_REST_TIME,
) -> Segmentation:
    """Cut ``demo`` at its rests (see the module docstring).

    Raises
    ------
    UsageError
        ``rest_speed`` not in (0, 1) or ``rest_time`` not positive.
    DataError
        The demo does not move, or has no rest to cut at.
    """
    if not np.isfinite(rest_speed) or not 0 < rest_speed < 1:
        raise UsageError(
            f"rest_speed must be a fraction of the peak speed in (0, 1), got {rest_speed!r}"
        )
    if not np.isfinite(rest_time) or rest_time <= 0:
        raise UsageError(f"rest_time must be positive, got {rest_time!r}")
    where = f"{demo.source}: " if demo.source else ""
    sp = speed(demo)
    peak = float(sp.max())
    if peak == 0 or float(np.ptp(demo.y, axis=0).max()) == 0:
        raise DataError(f"{where}cannot segment: the demonstration does not move")
    thr = rest_speed * peak
    t = demo.t
    n = demo.n_steps
    runs = [(a, b) for a, b in _runs(sp <= thr) if t[b] - t[a] >= rest_time * (1 - 1e-9)]
    # Movements too short to learn from (a blip in a long rest) join their rests.
    merged: list[tuple[int, int]] = []
    for a, b in runs:
        if merged and a - merged[-1][1] - 1 < MIN_SEGMENT_SAMPLES:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    cores = []
    for a, b in merged:
        run = sp[a : b + 1]
        # On noisy data the speed never gets near 0: the core is what is as slow as the noise.
        slow = np.flatnonzero(run <= max(CORE_FRACTION * thr, 2.0 * float(np.median(run))))
        if slow.size:
            cores.append((a + int(slow[0]), a + int(slow[-1])))
        else:
            k = a + int(np.argmin(sp[a : b + 1]))
            cores.append((k, k))
    lead = cores[0] if cores and merged[0][0] == 0 else None
    trail = cores[-1] if cores and merged[-1][1] == n - 1 else None
    inner = [c for c, r in zip(cores, merged, strict=True) if r[0] > 0 and r[1] < n - 1]
    if not inner:
        raise DataError(
            f"{where}found no rest to cut at: no run of at least {rest_time:g} s slower than "
            f"{rest_speed:g} of the peak speed ({thr:.3g}/s) inside the demonstration "
            "(see rest_speed and rest_time)"
        )
    first = lead[1] if lead else 0
    last = trail[0] if trail else n - 1
    bounds, holds = [], []
    begin = first
    for a, b in inner:
        bounds.append((begin, a))
        holds.append(float(t[b] - t[a]))
        begin = b
    bounds.append((begin, last))
    holds.append(float(t[-1] - t[last]))
    for k, (i0, i1) in enumerate(bounds):
        if i1 - i0 + 1 < MIN_SEGMENT_SAMPLES:
            raise DataError(
                f"{where}segment {k + 1} ({t[i0] - t[0]:.3f}-{t[i1] - t[0]:.3f} s) has "
                f"{i1 - i0 + 1} samples; at least {MIN_SEGMENT_SAMPLES} are needed"
            )
    rests = [(float(t[a] - t[0]), float(t[b] - t[0])) for a, b in cores]
    return Segmentation(
        bounds=tuple(bounds),
        holds=tuple(holds),
        wait=float(t[first] - t[0]),
        rests=tuple(rests),
        threshold=thr,
        method="auto",
    )


def segment_at(demo: Demo, times: Sequence[float]) -> Segmentation:
    """Cut ``demo`` at the samples nearest to ``times`` (seconds from its start)."""
    where = f"{demo.source}: " if demo.source else ""
    t = demo.t - demo.t[0]
    T = float(t[-1])
    times = [float(x) for x in times]
    if not times:
        raise UsageError("segment at=: give at least one time")
    for a, b in zip(times, times[1:], strict=False):
        if b <= a:
            raise UsageError(f"segment at=: times must increase, got {a:g} then {b:g}")
    for x in times:
        if not 0 < x < T:
            raise UsageError(f"segment at=: {x:g} s is not inside the demonstration (0 to {T:g} s)")
    cuts = [int(np.argmin(np.abs(t - x))) for x in times]
    edges = [0, *cuts, demo.n_steps - 1]
    bounds = list(zip(edges[:-1], edges[1:], strict=True))
    for k, (i0, i1) in enumerate(bounds):
        if i1 - i0 + 1 < MIN_SEGMENT_SAMPLES:
            raise DataError(
                f"{where}segment {k + 1} ({t[i0]:.3f}-{t[i1]:.3f} s) has {i1 - i0 + 1} "
                f"samples; at least {MIN_SEGMENT_SAMPLES} are needed"
            )
    return Segmentation(
        bounds=tuple(bounds),
        holds=(0.0,) * len(bounds),
        wait=0.0,
        rests=(),
        threshold=None,
        method="at",
    )


def parse_segment(text: str) -> tuple[str, list[float]]:
    """``auto`` -> ("auto", []); ``at=1.2,3.4`` -> ("at", [1.2, 3.4]); else UsageError."""
    text = text.strip()
    if text == "auto":
        return "auto", []
    key, sep, rest = text.partition("=")
    if key.strip() == "at" and sep:
        out = []
        for part in rest.split(","):
            try:
                out.append(finite_float(part))
            except ValueError as e:
                raise UsageError(f"segment at=: {part.strip()!r} is {e}") from None
        return "at", out
    raise UsageError(f"segment must be 'auto' or 'at=T1,T2,...', got {text!r}")
