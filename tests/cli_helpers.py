"""Running the CLI in tests exactly as a user does (through the one error boundary)."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from dmpctl.cli.main import cli

REPO = Path(__file__).resolve().parent.parent
SAMPLES = REPO / "sample_data"


def run(*args, input=None, env=None):
    """Invoke ``dmpctl ARGS``; returns click's Result (exit_code, stdout, stderr)."""
    return CliRunner().invoke(
        cli, [str(a) for a in args], input=input, env=env, catch_exceptions=False
    )
