"""``spinid link-reports REPORT...``: cross-link the HTML reports of one job."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    """Add ``link-reports`` to the root app."""
    app.command("link-reports")(link_reports_cmd)


def link_reports_cmd(
    reports: Annotated[list[Path], typer.Argument(help="HTML reports written by spinid "
                                                  "(e.g. fit.html validate.html sweep.html).")],
) -> None:
    """Link the HTML reports of one job to each other (a link to every other report in each
    report's navigation bar, relative paths; files rewritten atomically)."""
    from spinid.report.links import link_reports

    done = link_reports(reports)
    typer.echo(f"linked {len(done)} report(s): {', '.join(str(p) for p in done)}")
