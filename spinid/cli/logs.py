"""CLI commands: ``spinid inspect LOG`` and ``spinid ingest LOG... -o table.parquet``."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from spinid.cli.guard import guarded

MSG_DIR_HELP = "Directory of extra .msg definitions laid out as <pkg>/msg/<Name>.msg."


def print_warnings(lines: list[str]) -> None:
    """Print a table's repair warnings (``attrs["spinid"]["warnings"]``) to stderr, one line
    each, as ``ingest`` prints them."""
    for line in lines:
        typer.echo(f"spinid: warning: {line}", err=True)


MsgDirs = Annotated[list[Path] | None, typer.Option("--msg-dir", help=MSG_DIR_HELP)]


def inspect(
    log: Annotated[Path, typer.Argument(help="Log file, ROS 2 bag directory or canonical "
                                        ".parquet table.")],
    profile: Annotated[str | None, typer.Option(
        "--profile", help="Check this topic profile (name or .toml) instead of detecting "
        "one.")] = None,
    topics: Annotated[Path | None, typer.Option(
        "--topics", help="Check this topic-map TOML (as ingest --topics uses it).")] = None,
    msg_dir: MsgDirs = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Show topics, types, counts, rates, duration, the detected profile, the canonical
    signals available, problems found, and whether `fit logs`, `fit motor` and `validate
    held-out` can run on the log (what is missing if not)."""
    from spinid.identify.readiness import command_readiness
    from spinid.logs.inspection import inspect_log

    report = inspect_log(log, msg_dirs=msg_dir or (), profile=profile, topic_map=topics)
    if report.columns:
        report.commands = command_readiness(report.columns, {
            **report.table, "parameters": report.parameters})
    typer.echo(json.dumps(report.to_dict(), indent=2) if as_json else report.to_text())


@guarded(inputs=("logs", "profile", "topics", "msg_dir"), outputs=("output",),
         distinct=("logs",))
def ingest(
    logs: Annotated[list[Path], typer.Argument(help="Log files or ROS 2 bag directories.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Parquet table to write.")],
    profile: Annotated[str | None, typer.Option(
        "--profile", help="Topic profile name or .toml (default: detect).")] = None,
    topics: Annotated[Path | None, typer.Option(
        "--topics", help="Topic-map TOML overriding the profile's topics, fields, units, "
        "frames.")] = None,
    msg_dir: MsgDirs = None,
    rate: Annotated[float | None, typer.Option(
        "--rate", help="Table rate [Hz] (default: the fastest native rate of the state "
        "signals).")] = None,
) -> None:
    """Read logs into one canonical flight table (Parquet, metadata in the file)."""
    from spinid.logs import concat_tables, read_log, write_table

    tables = []
    for log in logs:
        df = read_log(log, profile=profile, topic_map=topics, msg_dirs=msg_dir or (), rate_hz=rate,
                      progress=sys.stderr is not None and sys.stderr.isatty())
        print_warnings(df.attrs["spinid"]["warnings"])
        tables.append(df)
    table = concat_tables(tables)
    write_table(table, output)
    meta = tables[0].attrs["spinid"]
    profiles = sorted({t.attrs["spinid"]["profile"] for t in tables})
    typer.echo(f"wrote {output}: {len(table)} rows, {table['segment'].nunique()} segment(s), "
               f"{len(table.columns)} columns at {meta['rate_hz']:g} Hz from {len(tables)} "
               f"log(s) (profile {', '.join(profiles)})")


def register(app: typer.Typer) -> None:
    """Add ``inspect`` and ``ingest`` to the root app."""
    app.command("inspect")(inspect)
    app.command("ingest")(ingest)
