"""``dmpctl inspect``: what a library, a primitive or a demonstration file holds."""

from __future__ import annotations

import os

import click

from dmpctl.cli.listing import fmt, primitive_table_bytes, text_table
from dmpctl.cli.options import (
    complete_files,
    csv_layout,
    csv_layout_options,
    echo_json,
    json_option,
    library_option,
    name_completer,
    open_library,
)
from dmpctl.cli.outputs import guard_outputs, shown
from dmpctl.errors import DataError, DmpctlError, UsageError

LIBRARY_SUFFIXES = (".h5", ".hdf5")


_fmt = fmt


def _table(rows: list[list[str]], header: list[str]) -> str:
    return text_table(list(zip(*rows, strict=True)) if rows else [[] for _ in header], header)


def list_library(lib, as_json: bool) -> None:
    if as_json:
        listing = lib.listing()
        echo_json({"library": str(lib.path), **listing})
        return
    from dmpctl.storage.columns import entries
    from dmpctl.storage.view import summary_row

    columns = lib.listing_columns()  # no per-entry JSON: a fleet's library lists fast
    prims = columns["primitives"]
    tasks = [summary_row(n, e) for n, e in entries(columns["tasks"]).items()]
    if not len(prims) and not tasks:
        click.echo(f"{lib.path}: empty library", err=True)
        return
    for chunk in primitive_table_bytes(prims):  # written as it is laid out: 10^6 rows
        click.echo(chunk, nl=False)
    if tasks:
        click.echo("")
        rows = [
            [
                s["name"],
                _fmt(s.get("n_steps"), "d"),
                _fmt(s["n_dims"], "d"),
                _fmt(s["duration"], ".3f"),
                _fmt(s.get("blend"), "g"),
                _fmt(s["rmse"]),
                _primitives_cell(s),
                ",".join(s["tags"] or []),
                s["created"] or "-",
            ]
            for s in tasks
        ]
        header = ["task", "steps", "dims", "duration", "blend", "rmse", "primitives", "tags"]
        click.echo(_table(rows, [*header, "created"]))


def _primitives_cell(summary: dict, width: int = 40) -> str:
    """The primitives a task uses, shortened to about ``width`` characters."""
    names = summary.get("primitives") or []
    total = summary.get("n_primitives") or len(names)
    text = ",".join(names)
    if len(text) > width or total > len(names):
        shown = []
        for n in names:
            if len(",".join([*shown, n])) > width - 8:
                break
            shown.append(n)
        text = ",".join(shown) + f",+{total - len(shown)}"
    return text or "-"


def show_task(info: dict) -> None:
    """``dmpctl inspect TASK``: the task's settings, then one line per step."""
    skip = {"steps", "source", "segmentation", "options", "fit", "names", "kind"}
    click.echo(f"{'name:':16s}{info['name']}")
    click.echo(f"{'kind:':16s}task")
    click.echo(f"{'dims:':16s}{', '.join(info['names'])}")
    for key, value in info.items():
        if key in skip or key == "name":
            continue
        if key == "duration" and isinstance(value, float):
            value = f"{value:.3f} s"
        elif key == "dt" and value is None:
            value = "default (the smallest dt of the primitives)"
        elif key == "start" and value is None:
            value = "learned (the first primitive's start)"
        elif key == "missing":
            if not value:
                continue
            value = ", ".join(value) + " (not in the library: the task cannot run)"
        click.echo(f"{key + ':':16s}{_shown(value)}")
    fit = info.get("fit")
    if isinstance(fit, dict):
        click.echo(
            f"{'fit:':16s}reproduces its demonstration with RMSE {_fmt(fit.get('rmse'))}, "
            f"max error {_fmt(fit.get('max_error'))}"
        )
    src = info.get("source") or {}
    if src:
        where = src.get("path") or src.get("demo") or src.get("task") or "-"
        extra = f" topic={src['topic']}" if src.get("topic") else ""
        sha = src.get("sha256")
        click.echo(f"{'source:':16s}{where}{extra}{f' sha256={sha[:12]}' if sha else ''}")
    for i, st in enumerate(info["steps"]):
        goal = st["goal"]
        if goal["mode"] == "learned":
            g = "goal learned"
        else:
            vals = goal.get("values")
            if isinstance(vals, dict):
                vals = ", ".join(f"{k}={v:.6g}" for k, v in vals.items())
            g = f"goal {goal['mode']} {vals}"
        if "duration" in st:
            dur = f"duration {st['duration']:g} s"
        elif "tau" in st:
            dur = f"tau {st['tau']:g}"
        else:
            dur = "duration learned"
        parts = [st["primitive"], g, dur]
        if st.get("wait"):
            parts.append(f"wait {st['wait']:.3g} s")
        if st.get("hold"):
            parts.append(f"hold {st['hold']:.3g} s")
        if st.get("obstacles"):
            parts.append(f"{len(st['obstacles'])} obstacles")
        click.echo(f"{f'step {i + 1}:':16s}" + "; ".join(parts))


def _shown(value) -> str:
    """A listed value on one line: numbers to 6 digits, lists and mappings comma-separated."""
    if isinstance(value, list | tuple) and value and isinstance(value[0], float):
        return ", ".join(f"{v:.6g}" for v in value)
    if isinstance(value, list | tuple):
        return ", ".join(str(v) for v in value)
    if isinstance(value, dict):
        return ", ".join(f"{k}={_fmt(v) if isinstance(v, float) else v}" for k, v in value.items())
    return value


def describe_primitive(lib, name: str) -> dict:
    from dmpctl.catalog import primitive_from_record

    record = lib.get(name)
    prim = primitive_from_record(record, where=f"{lib.path}: {name}")
    m = prim.to_mapping()
    info = {"name": name, "kind": record.kind}
    for key, value in m.items():
        if key == "weights" or key.endswith("_weights"):  # a parameterized one's: dmp_weights
            info[f"{key}_shape"] = list(value.shape)
            continue
        info[key] = value.tolist() if hasattr(value, "tolist") else value
    # what the listing shows and the mapping may not hold (a rhythmic one's duration)
    info.update({k: v for k, v in prim.listing().items() if k not in info})
    info.update({k: v for k, v in record.meta.items()})
    if isinstance(info.get("robot"), dict):  # the URDF text is for export, not for listing
        from dmpctl.robot.store import listed

        info["robot"] = listed(info["robot"])
    return info


def show_primitive(info: dict) -> None:
    skip = {"centers", "widths", "provenance"}
    for key, value in info.items():
        if key in skip or key.endswith(("_centers", "_widths")):
            continue
        if key == "start_joints" and isinstance(value, dict):  # recorded with a TF pose
            from dmpctl.robot.start import described

            value = described(value)
        click.echo(f"{key + ':':16s}{_shown(value)}")
    prov = info.get("provenance") or {}
    for src in prov.get("sources", []):
        extra = " ".join(f"{k}={v}" for k, v in src.items() if k not in ("source", "sha256"))
        sha = src.get("sha256", "")
        click.echo(f"{'source:':16s}{src.get('source')} {extra} sha256={sha[:12]}".rstrip())
    if prov.get("options"):
        opts = ", ".join(f"{k}={v}" for k, v in prov["options"].items())
        click.echo(f"{'options:':16s}{opts}")


def show_file(path: str, topic, as_json: bool, layout: dict) -> None:
    from dmpctl.io import inspect_file

    show_info(inspect_file(path, topic=topic, **layout), as_json)


def show_info(info: dict, as_json: bool) -> None:
    """A file's description: JSON, or one ``key: value`` line per field."""
    if as_json:
        echo_json(info)
        return
    for key, value in info.items():
        if key == "topics":
            for t in value:
                click.echo(
                    f"topic {t.get('topic')}: {t.get('type')}, {t.get('messages')} messages, "
                    + ", ".join(
                        f"{k}={_fmt(v) if isinstance(v, float) else v}"
                        for k, v in t.items()
                        if k not in ("topic", "type", "messages", "joint_sets")
                    )
                )
                for js in t.get("joint_sets", []):
                    click.echo(
                        f"  joint set {', '.join(js['joints'])}: {js['messages']} messages, "
                        f"{_fmt(js['rate_hz'])} Hz"
                    )
        elif key == "tf":
            for link in value:
                kind = "static" if link["static"] else f"dynamic, {_fmt(link['rate_hz'])} Hz"
                click.echo(
                    f"tf {link['parent']} -> {link['child']}: {kind}, "
                    f"{link['transforms']} transforms ({link['topic']})"
                )
        elif key == "demos" and isinstance(value, list | dict):
            for i, d in enumerate(value if isinstance(value, list) else [value], 1):
                click.echo(
                    f"{'demo ' + str(i) + ':':16s}{d.get('samples')} samples, "
                    f"{_fmt(d.get('duration_s'))} s, {_fmt(d.get('rate_hz'))} Hz"
                    + ("" if d.get("uniform", True) else " (non-uniform)")
                )
        elif isinstance(value, list):
            click.echo(f"{key + ':':16s}{', '.join(map(str, value))}")
        else:
            click.echo(f"{key + ':':16s}{_fmt(value) if isinstance(value, float) else value}")


@click.command("inspect")
@click.argument(
    "target", required=False, shell_complete=name_completer("primitives", "tasks", files=True)
)
@click.option(
    "--task",
    "is_task",
    is_flag=True,
    help="TARGET is a task (needed only when a primitive has the same name).",
)
@click.option("--topic", help="MCAP topic to describe in detail.")
@csv_layout_options
@click.option(
    "--plot",
    "plot_path",
    type=click.Path(dir_okay=False),
    shell_complete=complete_files,
    help="Draw the primitive's rollout per dimension to this image (PNG, SVG, PDF).",
)
@click.option(
    "--demo",
    "demo_path",
    shell_complete=complete_files,
    help="Demonstrations to draw under the rollout (--plot): those of the file the primitive "
    "was learned from, else all of the file.",
)
@json_option
@library_option
@guard_outputs(
    {"plot_path": "--plot"},
    flags={"as_json": "--json"},
    inputs={"target": "the file", "demo_path": "the --demo file"},
)
def inspect(target, is_task, topic, plot_path, demo_path, as_json, library_path, **layout_kw):
    """Show the library, one primitive or task, a demonstration file or ROS bag, or a
    run output (Parquet, -o DIR/, runs.h5, .rrd: from their metadata).

    \b
    TARGET is read as a file or folder when one exists, else as a stored name.

    \b
    Examples:
      dmpctl inspect                       # list the library
      dmpctl inspect arm_reach --json      # one primitive in full
      dmpctl inspect pour                  # one task (its steps)
      dmpctl inspect sample_data/arm_reach_place.mcap
      dmpctl inspect sample_data/panda_bag   # a ROS bag: joint sets, TF tree
      dmpctl inspect echo.csv --columns t,x,y    # a CSV without a header row
      dmpctl inspect runs.parquet          # rows, runs, columns, the primitive
      dmpctl inspect arm_reach --plot arm.png --demo sample_data/arm_reach_place.csv
    """
    layout = csv_layout(layout_kw)
    # a path is always a path (a file, or a ROS bag folder); a name only when none exists
    is_file = target is not None and (target == "-" or os.path.exists(target))
    if is_file and target != "-" and _show_runs(target, plot_path, layout, as_json):
        return
    if is_file and _is_library(target):
        if plot_path:
            raise UsageError("--plot needs a primitive name")
        list_library(open_library(target), as_json)
        return
    if is_file:
        if plot_path:
            raise UsageError("--plot needs a primitive name, not a file")
        show_file(target, topic, as_json, layout)
        return
    if any(v is not None for v in layout.values()):
        raise UsageError("--columns, --time-column and --time-unit describe a CSV file")
    lib = open_library(library_path)
    if target is None:
        if plot_path:
            raise UsageError("--plot needs a primitive name")
        list_library(lib, as_json)
        return
    check_found(lib, target)
    if is_task or (not lib.exists(target) and lib.exists(target, namespace="tasks")):
        inspect_task(lib, target, plot_path, demo_path, as_json)
        return
    info = describe_primitive(lib, target)
    if plot_path:
        from dmpctl.catalog import load_primitive
        from dmpctl.cli.outputs import learned_from
        from dmpctl.core.primitive import RolloutRequest
        from dmpctl.viz.plot import plot_rollout

        prim = load_primitive(lib, target)
        demos = learned_from(demo_path, info.get("provenance")) if demo_path else None
        plot_rollout(plot_path, prim.rollout(RolloutRequest()).traj, demo=demos, title=target)
        click.echo(f"wrote {shown(plot_path)}", err=True)
    if as_json:
        echo_json(info)
    elif not plot_path:
        show_primitive(info)


def _is_library(target: str) -> bool:
    """A library file (by its suffix) or a folder library (a folder with a manifest)."""
    from dmpctl.storage.folder import MANIFEST

    if os.path.isdir(target):
        return os.path.isfile(os.path.join(target, MANIFEST))
    return os.path.isfile(target) and target.endswith(LIBRARY_SUFFIXES)


def _show_runs(target: str, plot_path, layout: dict, as_json: bool) -> bool:
    """Describe ``target`` if it is a run output (Parquet, rollouts HDF5, ``.rrd``)."""
    from dmpctl.io.inspect_runs import inspect_runs, runs_format

    fmt = runs_format(target)
    if fmt is None:
        return False
    if plot_path or any(v is not None for v in layout.values()):
        raise UsageError(f"{target}: a run output takes no --plot, --columns or --time-*")
    show_info(inspect_runs(target, fmt), as_json)
    return True


def check_found(lib, target: str) -> None:
    """Fail, naming both places looked in, when ``target`` is neither a path nor stored."""
    from dmpctl.storage import check_name

    try:
        check_name(target)
    except UsageError as e:
        raise DataError(f"{target}: no such file or folder, and not a library name ({e})") from None
    if not (lib.exists(target) or lib.exists(target, namespace="tasks")):
        try:
            lib.get(target)  # its error names the library and close names
        except DmpctlError as e:
            raise DataError(f"{target}: no such file or folder, and {e}") from None


def inspect_task(lib, name: str, plot_path, demo_path, as_json: bool) -> None:
    """``dmpctl inspect TASK``: describe a stored task (and plot its composed trajectory)."""
    from dmpctl.tasks.store import describe_task

    info = describe_task(lib, name)
    if plot_path:
        from dmpctl.cli.outputs import load_demo
        from dmpctl.tasks.sequence import compose
        from dmpctl.tasks.store import load_stored_task
        from dmpctl.viz.plot import plot_rollout

        task, _, prims = load_stored_task(lib, name)
        demo = load_demo(demo_path) if demo_path else None
        plot_rollout(plot_path, compose(task, prims).trajectory, demo=demo, title=name)
        click.echo(f"wrote {shown(plot_path)}", err=True)
    if as_json:
        echo_json(info)
    elif not plot_path:
        show_task(info)
