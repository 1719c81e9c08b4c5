"""Library housekeeping: ``rm``, ``mv``, ``cp``, ``export``, ``import``."""

from __future__ import annotations

import click

from dmpctl.cli.options import complete_files, complete_primitives, library_option, open_library
from dmpctl.cli.outputs import guard_outputs


def check_unused(tx, names, why: str) -> None:
    """Refuse (UsageError ending in ``why``) if a task in the open transaction uses a name."""
    from dmpctl.errors import UsageError

    steps = {
        t: tx.get(t, namespace="tasks").data.get("primitives", ())
        for t in tx.names(namespace="tasks")
    }
    for n in names:
        users = [t for t, used in steps.items() if n in used]
        if users:
            raise UsageError(f"{n!r} is used by task {', '.join(map(repr, users))}: {why}")


@click.command("rm")
@click.argument("names", nargs=-1, required=True, shell_complete=complete_primitives)
@click.option("--task", "is_task", is_flag=True, help="Remove tasks instead of primitives.")
@click.option("--force", is_flag=True, help="Remove primitives even if a task uses them.")
@library_option
def rm(names, is_task, force, library_path):
    """Remove primitives (or tasks) from the library, in one write.

    \b
    Example:
      dmpctl rm stroke_a stroke_b
    """
    lib = open_library(library_path)
    namespace = "tasks" if is_task else "primitives"
    with lib.transaction() as tx:
        if not is_task and not force:
            check_unused(tx, names, "remove the task first, or use --force")
        tx.remove_many(names, namespace=namespace)
    click.echo(f"removed {', '.join(names)}", err=True)


@click.command("mv")
@click.argument("old", shell_complete=complete_primitives)
@click.argument("new")
@click.option("--replace", is_flag=True, help="Overwrite NEW if it exists.")
@library_option
def mv(old, new, replace, library_path):
    """Rename a primitive.

    \b
    Example:
      dmpctl mv stroke_a letter_a
    """
    lib = open_library(library_path)
    with lib.transaction() as tx:
        check_unused(tx, [old], "renaming it would break the task")
        tx.rename(old, new, replace=replace)
    click.echo(f"renamed {old} to {new}", err=True)


@click.command("cp")
@click.argument("names", nargs=-1, shell_complete=complete_primitives)
@click.option(
    "--to",
    "target",
    required=True,
    shell_complete=complete_files,
    help="Library to copy into (created if missing; a name ending in / is a folder library).",
)
@click.option("--all", "everything", is_flag=True, help="Copy every primitive and task.")
@click.option("--replace", is_flag=True, help="Overwrite entries that exist there.")
@library_option
def cp(names, target, everything, replace, library_path):
    """Copy primitives to another library (or, with --all, convert a whole library).

    \b
    Examples:
      dmpctl cp arm_reach --to ~/robot2/primitives.h5
      dmpctl cp --all --to fleet/      # a library file as a folder library
    """
    from dmpctl.errors import UsageError

    if bool(names) == everything:
        raise UsageError("give the names of the primitives to copy, or --all")
    lib = open_library(library_path)
    if everything:
        copied = lib.copy_to(target, None, replace=replace)
        click.echo(f"copied {copied} entries to {target}", err=True)
        return
    lib.copy_to(target, names, replace=replace)
    click.echo(f"copied {', '.join(names)} to {target}", err=True)


@click.command("export")
@click.argument("name", shell_complete=complete_primitives)
@click.option(
    "-o",
    "--output",
    default="-",
    show_default=True,
    shell_complete=complete_files,
    help="JSON file (- for stdout).",
)
@library_option
@guard_outputs({"output": "-o"})
def export(name, output, library_path):
    """Export one primitive as JSON (bit for bit: floats as exact values).

    \b
    Example:
      dmpctl export arm_reach -o arm_reach.json
    """
    from dmpctl.io.writers import atomic_output

    text = open_library(library_path).export_json(name)
    with atomic_output(output) as fh:
        fh.write(text if text.endswith("\n") else text + "\n")


@click.command("import")
@click.argument("file", shell_complete=complete_files)
@click.option("--name", help="Store under this name instead of the one in the file.")
@click.option("--replace", is_flag=True, help="Overwrite a primitive of that name.")
@library_option
def import_(file, name, replace, library_path):
    """Import a primitive exported with ``dmpctl export``.

    \b
    Example:
      dmpctl import arm_reach.json --name arm_reach_copy
    """
    from dmpctl.catalog import checked_entry
    from dmpctl.errors import DataError
    from dmpctl.io.common import read_text

    text, _ = read_text(file, "JSON file")
    lib = open_library(library_path)
    try:
        stored = lib.import_json(text, name, replace=replace, check=checked_entry)
    except DataError as e:
        raise DataError(f"{file}: {e}") from None
    click.echo(f"imported {stored}", err=True)


import_.name = "import"
