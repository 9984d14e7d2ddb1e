"""CLI commands: spinid fit logs, spinid validate held-out (issue 4)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add this module's commands to the root app (commands land with their issue)."""
