"""The layout's rules, checked statically over dmpctl/ (issue 13).

No import cycles among dmpctl's modules (imports inside functions count), no
module over 600 lines, no function over 100 lines of code (docstring aside),
nothing below the CLI imports it, and no branch on a kind's name outside the
registry and the kinds' own packages.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "dmpctl"
KIND_NAMES = ("discrete", "rhythmic", "cartesian", "parameterized")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _resolve(mod: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph() -> dict[str, set[str]]:
    """Module -> the dmpctl modules it imports (anywhere in its body)."""
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for mod, path in mods.items():
        deps: set[str] = set()
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(mod, path.name == "__init__.py", node)
                targets = [f"{base}.{a.name}" for a in node.names]
                # ``from pkg import name``: the package itself, unless every name is a module
                if not all(t in mods for t in targets):
                    targets.append(base)
            else:
                continue
            for t in targets:
                # the longest prefix that is a module of ours
                parts = t.split(".")
                while parts and ".".join(parts) not in mods:
                    parts.pop()
                if parts and ".".join(parts) != mod:
                    deps.add(".".join(parts))
        graph[mod] = deps
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle (a list of modules, first = last), or None.

    A package's ``__init__`` importing its own submodules is not a cycle of
    concern when the submodule does not import the package back, so edges
    from a package to its own submodules are kept and real cycles still show.
    """
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                return stack[stack.index(d) :] + [d]
            if d not in state:
                found = visit(d)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_no_import_cycles():
    assert find_cycle(import_graph()) is None


def test_nothing_below_the_cli_imports_it():
    bad = [
        (m, d)
        for m, deps in import_graph().items()
        if not m.startswith("dmpctl.cli")
        for d in deps
        if d.startswith("dmpctl.cli")
    ]
    assert bad == []


def test_core_imports_only_core_and_errors():
    bad = [
        (m, d)
        for m, deps in import_graph().items()
        if m.startswith("dmpctl.core")
        for d in deps
        if not (d.startswith("dmpctl.core") or d == "dmpctl.errors")
    ]
    assert bad == []


def test_module_and_function_sizes():
    long_modules, long_functions = [], []
    for mod, path in _modules().items():
        text = path.read_text()
        if text.count("\n") > 600:
            long_modules.append((mod, text.count("\n")))
        for node in ast.walk(ast.parse(text)):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                body = body[1:]
            if not body:
                continue
            n = body[-1].end_lineno - body[0].lineno + 1
            if n > 100:
                long_functions.append((mod, node.name, n))
    assert long_modules == []
    assert long_functions == []


def test_no_branch_on_a_kind_name_outside_the_registry_and_the_kinds():
    names = "|".join(KIND_NAMES)
    pattern = re.compile(r"""(==|!=|\bin)\s*\(?\s*["'](""" + names + r""")["']""")
    allowed = ("dmpctl/kinds.py", *(f"dmpctl/core/{k}/" for k in KIND_NAMES))
    hits = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent).as_posix()
        if rel.startswith(allowed):
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{rel}:{i}: {line.strip()}")
    assert hits == []


@pytest.mark.parametrize(
    "module",
    sorted(m for m in _modules() if m.startswith("dmpctl.cli")),
)
def test_every_cli_module_imports_in_a_fresh_interpreter(module):
    r = subprocess.run(
        [sys.executable, "-c", f"import {module}"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr


def test_cli_main_runs_as_a_module():
    r = subprocess.run(
        [sys.executable, "-m", "dmpctl.cli.main", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert "Usage:" in r.stdout


@pytest.mark.parametrize(
    ("library_words", "command_line_words"),
    [
        ("a: 's' already exists (replace=True overwrites it)", "(use --replace to overwrite it)"),
        ("f:4: repeated timestamp (dedupe=True keeps the first)", "(--dedupe keeps the first)"),
        ("f.csv: take 4: the file holds 3", "f.csv: --take 4: the file holds 3"),
        ("scheduler tcp://h:1: cannot reach", "--scheduler tcp://h:1: cannot reach"),
    ],
)
def test_library_messages_name_options_on_the_command_line(library_words, command_line_words):
    from dmpctl.cli.main import for_the_command_line

    assert command_line_words in for_the_command_line(library_words)


def test_segment_words_on_the_command_line():
    from dmpctl.cli.main import for_the_command_line

    assert for_the_command_line("segment must be 'auto'").startswith("--segment must")
    assert for_the_command_line("rest_speed must be") == "--rest-speed must be"
    assert "(see --rest-speed and --rest-time)" in for_the_command_line(
        "no rest found (see rest_speed and rest_time)"
    )
