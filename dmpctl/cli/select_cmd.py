"""``dmpctl select``: the library's primitives that fit a new goal best, ranked."""

from __future__ import annotations

import click

from dmpctl.cli.options import echo_json, json_option, library_option, open_library


def goal_spec(texts, what: str):
    """``--goal``-style values as a :class:`~dmpctl.tasks.model.GoalSpec` (None: not given)."""
    from dmpctl.cli.options import parse_floats
    from dmpctl.errors import UsageError
    from dmpctl.tasks.model import GoalSpec

    parts = [p.strip() for t in texts for p in t.split(",") if p.strip()]
    if not parts:
        return None
    pairs = [p.partition("=") for p in parts if "=" in p]
    if pairs and len(pairs) != len(parts):
        raise UsageError(f"{what}: mix of name=value pairs and plain values")
    if not pairs:
        return GoalSpec("absolute", tuple(parse_floats(",".join(parts), what)))
    named = tuple((k.strip(), parse_floats(v, f"{what} {k.strip()}")[0]) for k, _, v in pairs)
    return GoalSpec("absolute", named=named)


@click.command("select")
@click.option(
    "--goal", multiple=True, required=True, help="Goal: values in dimension order, or dim=value."
)
@click.option("--start", multiple=True, help="Start: values in dimension order, or dim=value.")
@click.option("--tag", help="Only primitives with this tag.")
@click.option("--limit", type=click.IntRange(min=1), help="Show only the best N.")
@json_option
@library_option
def select(goal, start, tag, limit, as_json, library_path):
    """Rank the library's primitives by how well they fit a new goal (and start).

    \b
    A parameterized primitive scores its regression's predicted standard
    deviation at the goal's query (relative: small between demonstrations,
    growing away from them); a plain one the distance of the goal (and start)
    from its demonstrated ones over the movement's extent. Lower is better;
    primitives without the goal's dimensions are left out.

    \b
    Examples:
      dmpctl select --goal z=0.45
      dmpctl select --goal 0.64,0.02,0.45 --tag reach --json
    """
    from dmpctl.jobs.select import rank

    ranked = rank(
        open_library(library_path),
        goal_spec(goal, "--goal"),
        start=goal_spec(start, "--start"),
        tag=tag,
    )[:limit]
    if as_json:
        lib = open_library(library_path)
        echo_json({"library": str(lib.path), "ranked": [c.to_json() for c in ranked]})
        return
    from dmpctl.cli.inspect_cmd import _table

    rows = [
        [str(i), c.name, c.kind, f"{c.score:.3g}", _detail(c.info), ",".join(c.tags)]
        for i, c in enumerate(ranked, start=1)
    ]
    click.echo(_table(rows, ["rank", "name", "kind", "score", "why", "tags"]))


def _detail(info: dict) -> str:
    shown = []
    for key, value in info.items():
        if isinstance(value, bool):
            if value:
                shown.append(key.replace("_", " "))
        elif isinstance(value, float):
            shown.append(f"{key.replace('_', ' ')} {value:.3g}")
    return ", ".join(shown)
