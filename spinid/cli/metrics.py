"""``spinid metrics LOG...``: Table II's quantities from flight logs, real or simulated."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from spinid.cli.guard import guarded
from spinid.config import DEFAULT_AIRFRAME, SPIN_WINDOW_S
from spinid.errors import SpinidError


def register(app: typer.Typer) -> None:
    """Add ``metrics`` to the root app."""
    app.command("metrics")(metrics)


@guarded(inputs=("logs", "airframe", "reference", "profile", "topics"),
         outputs=("output", "report"), distinct=("logs",))
def metrics(
    logs: Annotated[list[Path], typer.Argument(help="Flight logs of ONE prototype: tracking "
                                               "runs (lemniscate/gates) and hovers.")],
    airframe: Annotated[str, typer.Option(
        "--airframe", help="Airframe TOML or I/II/III: alpha, tau_n, k_t and u_max."
    )] = DEFAULT_AIRFRAME,
    prototype: Annotated[str | None, typer.Option(
        "--prototype", help="Row label in the measured table [default: I/II/III as "
        "given to --airframe, else the airframe's name].")] = None,
    task: Annotated[str, typer.Option("--task", help="Task column of the row (lemniscate or "
                                      "gates).")] = "lemniscate",
    reference: Annotated[Path | None, typer.Option(
        "--reference", help="Reference trajectory CSV (t_s, ref_pos_w_x_m, ..., times since "
        "the log start) for logs without a logged reference.")] = None,
    metric_start: Annotated[float | None, typer.Option(
        "--metric-start", help="Start of the metric window [s since the log start] "
        "[default: after the reference's speed ramp, max(2 s, v_peak x 1 s/(m/s))].")] = None,
    spin_window: Annotated[float, typer.Option(
        "--spin-window", help="Steady-hover window of hover logs [s].")] = SPIN_WINDOW_S,
    window: Annotated[str | None, typer.Option(
        "--window", help="Spin-rate window t0:t1 [s] of the hover logs (default: detect the "
        "steadiest --spin-window hover).")] = None,
    speed: Annotated[list[str] | None, typer.Option(
        "--speed", metavar="LOG=V", help="Nominal reference speed [m/s] of a tracking log "
        "(repeatable; LOG as given or its file name) [default: from the logged reference, "
        "snapped to the table's speeds within 10 %].")] = None,
    profile: Annotated[str | None, typer.Option(
        "--profile", help="Topic profile name or .toml (default: detect).")] = None,
    topics: Annotated[Path | None, typer.Option(
        "--topics", help="Topic-map TOML overriding the profile.")] = None,
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Measured-table CSV to write (paper Table II layout).")] = None,
    append: Annotated[bool, typer.Option(
        "--append", help="Merge the row into an existing -o table (replacing the same task "
        "and prototype) instead of writing a new one.")] = False,
    report: Annotated[Path | None, typer.Option("--report", help="Also write an HTML "
                                                "report.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    psd: Annotated[bool, typer.Option("--psd", help="Also list the spectral peaks of every "
                                      "flight over its metric window (spinid.validate."
                                      "spectra; --json: key psd).")] = False,
) -> None:
    """Position RMSE, INDI correction, thrust utilisation and hover spin rate (Table II)."""
    from spinid.atomic import atomic_write_bytes
    from spinid.cli.fit import parse_window
    from spinid.cli.logs import print_warnings
    from spinid.design.compare import load_measured_table
    from spinid.jsonsafe import json_safe
    from spinid.logs import read_any
    from spinid.model.airframe import PROTOTYPES, load_airframe
    from spinid.validate.flight_metrics import (
        check_columns,
        comment_header,
        log_metrics,
        measured_table,
        merge_into,
        prototype_row,
        read_reference,
        table_speeds_of,
        with_reference,
    )

    if task not in ("lemniscate", "gates"):
        raise SpinidError(f"--task: must be lemniscate or gates (got {task!r})")
    if append and output is None:
        raise SpinidError("--append: needs -o, the measured table to merge into")
    if not 0 < spin_window < float("inf"):
        raise SpinidError(f"--spin-window must be a positive number of seconds (got "
                          f"{spin_window:g})")
    af = load_airframe(airframe)
    ref = read_reference(reference) if reference is not None else None
    hover_window = parse_window(window)
    speeds = _speeds(speed, logs)
    existing = None
    if append and output is not None and output.is_file():
        existing = load_measured_table(output)
        check_columns(existing, str(output))
    table_speeds = sorted({*table_speeds_of(), *table_speeds_of(
        [] if existing is None else list(existing.columns))})
    results, kept, spectra = [], {}, []
    for log in logs:
        table = read_any(log, profile=profile, topic_map=topics)
        print_warnings(table.attrs["spinid"]["warnings"])
        if ref is not None:
            table = with_reference(table, ref, str(log))
        results.append(log_metrics(table, af, str(log), metric_start_s=metric_start,
                                   spin_window_s=spin_window, speed_mps=speeds.get(log),
                                   table_speeds=table_speeds, window=hover_window))
        if psd or report is not None:
            from spinid.validate.spectra import flight_spectra

            spectra.append(flight_spectra(table, str(log), window_s=results[-1].metric_window_s))
        if report is not None:
            kept[str(log)] = table          # the report's flight views
    label = prototype or (airframe if airframe in PROTOTYPES else af.name)
    row = prototype_row(results, af, label, task)
    new = measured_table([row])
    if output is not None:
        out, header = new, ""
        if existing is not None:
            out, header = merge_into(existing, new), comment_header(output)
        atomic_write_bytes(output, (header + out.to_csv(index=False)).encode())
    if report is not None:
        from spinid.report.metrics import metrics_report

        metrics_report(results, new, logs, af.source, tables=kept,
                       spectra=spectra).write(report)
    if as_json:
        typer.echo(json.dumps(json_safe({"row": row, "logs": [r.as_dict() for r in results],
                                         "output": None if output is None else str(output),
                                         **({"psd": [s.as_dict() for s in spectra]}
                                            if psd else {})})))
        return
    typer.echo(new.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    for r in results:
        vals = ", ".join(f"{k} {v:.4g}" for k, v in r.values.items())
        at = "" if r.speed_mps is None else f" at {r.speed_mps:g} m/s ({r.speed_source})"
        typer.echo(f"  {r.source}: {r.kind}{at}: {vals}"
                   + "".join(f" ({n})" for n in r.notes))
    for s in spectra if psd else ():
        typer.echo(s.text())
    if output is not None or report is not None:
        typer.echo("wrote " + " and ".join(str(p) for p in (output, report) if p is not None))


def _speeds(items: list[str] | None, logs: list[Path]) -> dict[Path, float]:
    """``--speed LOG=V`` as ``{log: V}``; LOG is a log as given or its file name."""
    import math

    out: dict[Path, float] = {}
    for item in items or ():
        name, sep, value = item.rpartition("=")
        try:
            v = float(value)
        except ValueError:
            v = math.nan
        if not sep or not name or not (math.isfinite(v) and 0 < v <= 100):
            raise SpinidError(f"--speed {item!r}: expected LOG=V with V a speed in (0, 100] m/s")
        match = [p for p in logs if name in (str(p), p.name)]
        if len(match) != 1:
            raise SpinidError(f"--speed {item!r}: {name!r} names "
                              f"{'no' if not match else 'more than one'} log given")
        out[match[0]] = v
    return out
