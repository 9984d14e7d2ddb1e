"""``spinid plot LOG... [--signal NAME...] [-o plot.html]``: a quick interactive look at logs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from spinid.cli.guard import guarded

#: largest --buckets a user may ask for (2 points each per line; 0 draws every sample)
MAX_BUCKETS = 200_000


def register(app: typer.Typer) -> None:
    """Add ``plot`` to the root app."""
    app.command("plot")(plot)


@guarded(inputs=("logs", "profile", "topics", "msg_dir"), outputs=("output",),
         distinct=("logs",))
def plot(
    logs: Annotated[list[Path], typer.Argument(
        help="Flight logs (any format `spinid inspect` reads) or canonical .parquet tables; "
        "several are overlaid on one time axis (seconds since each log's start).")],
    signal: Annotated[list[str] | None, typer.Option(
        "--signal", "-s", help="A canonical column (omega_b_z_radps), signal (angular_rate, "
        "rotor_speed, ...), alias (gyro, accel, rotors, attitude), derivative (acceleration, "
        "omega_dot, rotor_accel) or derived group (position_error, indi_correction); "
        "repeatable [default: the flight view: position, position_error, velocity, gyro, "
        "accel, rotors, thrust_cmd, indi_correction, those present].")] = None,
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", help="HTML file to write [default: a new file in the temporary "
        "directory, path printed].")] = None,
    buckets: Annotated[int, typer.Option(
        "--buckets", help="Min/max buckets per line for display; 0 draws every sample "
        f"(big pages for long flights; at most {MAX_BUCKETS:,}).")] = 1200,
    profile: Annotated[str | None, typer.Option(
        "--profile", help="Topic profile name or .toml (default: detect).")] = None,
    topics: Annotated[Path | None, typer.Option(
        "--topics", help="Topic-map TOML overriding the profile.")] = None,
    msg_dir: Annotated[list[Path] | None, typer.Option(
        "--msg-dir", help="Directory of extra .msg definitions (<pkg>/msg/<Name>.msg).")] = None,
    rate: Annotated[float | None, typer.Option("--rate", help="Table rate [Hz] for raw "
                                               "logs.")] = None,
) -> None:
    """Plot canonical-table signals of one or more logs as one offline interactive HTML file.

    Pan, zoom (linked time axes), hover values; long logs drawn decimated (min/max per
    bucket: every peak kept). An unknown --signal fails with the near matches.
    """
    import tempfile
    import uuid

    from spinid.errors import OptionError
    from spinid.logs import read_any
    from spinid.report.flightplot import FLIGHT_VIEW, plot_report, present, resolve_signals

    if not 0 <= buckets <= MAX_BUCKETS:
        raise OptionError(f"--buckets {buckets}: must be in 0..{MAX_BUCKETS:,}")
    tables = [read_any(p, profile=profile, topic_map=topics, msg_dirs=msg_dir or (),
                       rate_hz=rate) for p in logs]
    columns = set().union(*(set(t.columns) for t in tables))
    names = resolve_signals(signal, columns) if signal else present(FLIGHT_VIEW, columns)
    dest = output if output is not None else (
        Path(tempfile.gettempdir()) / f"spinid-plot-{uuid.uuid4().hex[:12]}.html")
    rep = plot_report(dict(zip(map(str, logs), tables, strict=True)), logs, names, buckets)
    path = rep.write(dest)
    typer.echo(f"wrote {path}")
