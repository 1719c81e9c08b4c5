"""The options that say how to roll a primitive out, parsed once into a typed request.

Start, goal, v0 and timing are common to every kind; each kind adds its own
(:func:`dmpctl.kinds.rollout_options`: ``--cycles`` for rhythmic ones,
``--goal-quat`` for poses, ...), and a kind refuses the options of another.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import click

from dmpctl.cli.options import parse_floats, parse_vector
from dmpctl.errors import UsageError


def flag(name: str) -> str:
    """The command-line flag of a kind option: ``goal_quat`` -> ``--goal-quat``."""
    return "--" + name.replace("_", "-")


def _kind_option(kinds_of: Sequence[str], opt) -> click.Option:
    label = "/".join(k.capitalize() for k in kinds_of)
    metavar = {"quaternion": "W,X,Y,Z", "floats": "A[,A...]", "query": "K=V[,K=V...]"}.get(opt.type)
    kw: dict[str, Any] = {"help": f"{label}: {opt.help}.", "metavar": metavar}
    if opt.type == "float":
        kw["type"] = float
    elif opt.type in ("vector", "query"):
        kw["multiple"] = True
    elif opt.type == "choice":
        kw["type"] = click.Choice(opt.choices)
    return click.option(flag(opt.name), opt.name, **kw)


def kind_options(skip_types: tuple[str, ...] = ()):
    """Every kind's own rollout options (but those of ``skip_types``), as click options."""
    from dmpctl import kinds

    by_name: dict[str, tuple[list[str], Any]] = {}
    for kind, opt in kinds.rollout_options():
        if opt.type not in skip_types:
            by_name.setdefault(opt.name, ([], opt))[0].append(kind)

    def decorate(f):
        for k, o in reversed(list(by_name.values())):
            f = _kind_option(k, o)(f)
        return f

    return decorate


def request_options(f):
    """``--start --goal --v0 --duration --tau --dt`` and every kind's own rollout options."""
    opts = [
        click.option(
            "--start", multiple=True, help="Start: values in dimension order, or dim=value."
        ),
        click.option(
            "--goal", multiple=True, help="Goal: values in dimension order, or dim=value."
        ),
        click.option("--v0", multiple=True, help="Initial velocity (per s), like --start."),
        click.option("--duration", type=float, help="Duration in seconds [default: learned]."),
        click.option("--tau", type=float, help="Temporal scaling factor: 2 is twice as slow."),
        click.option("--dt", type=float, help="Time step in seconds [default: learned]."),
    ]
    f = kind_options()(f)
    for opt in reversed(opts):
        f = opt(f)
    return f


def pop_kind_values(kw: dict) -> dict:
    """Remove every kind option's value from ``kw`` (the command's keyword arguments)."""
    from dmpctl import kinds

    names = {opt.name for _, opt in kinds.rollout_options()}
    return {n: kw.pop(n) for n in list(kw) if n in names}


def _option_value(prim, opt, text) -> Any:
    what = flag(opt.name)
    if opt.type in ("float", "choice"):
        return text
    if opt.type == "vector":
        return parse_vector(text, prim.point_names, prim.goal, what)
    if opt.type == "query":
        return parse_vector(text, prim.query_names, prim.query, what)
    values = parse_floats(text, what)
    if opt.type == "quaternion" and len(values) != 4:
        raise UsageError(f"{what}: expected 4 values (w, x, y, z), got {len(values)}")
    import numpy as np

    return np.array(values) if len(values) > 1 else values[0]


def kind_values(prim, given: Mapping[str, Any]) -> dict:
    """The kind options given on the command line, parsed; another kind's are refused."""
    own = {o.name: o for o in prim.rollout_options}
    out = {}
    for name, text in given.items():
        if text in (None, ()):
            continue
        if name not in own:
            raise UsageError(f"{flag(name)} does not apply to {prim.kind} primitives")
        out[name] = _option_value(prim, own[name], text)
    return out


def check_positive_options(*given: tuple[str, float | None]) -> None:
    """Each ``(option, value)`` given is a positive finite number (UsageError naming it)."""
    for opt, value in given:
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UsageError(f"{opt} must be positive, got {value!r}")


def request_from(prim, *, start, goal, v0, duration, tau, dt, options: Mapping[str, Any]):
    """The :class:`~dmpctl.core.primitive.RolloutRequest` of the rollout options."""
    from dmpctl.core.primitive import RolloutRequest

    names = prim.point_names
    if duration is not None and tau is not None:
        raise UsageError("give --duration or --tau, not both")
    check_positive_options(("--duration", duration), ("--tau", tau), ("--dt", dt))
    return RolloutRequest(
        start=parse_vector(start, names, prim.x0, "--start"),
        goal=parse_vector(goal, names, prim.goal, "--goal"),
        v0=parse_vector(v0, names, [0.0] * len(names), "--v0"),
        duration=duration,
        time_scale=1.0 if tau is None else tau,
        dt=dt,
        options=kind_values(prim, options),
    )
