"""The HTML report of ``spinid metrics LOG... --report FILE.html``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import pandas as pd

from spinid.report import Report
from spinid.report.spectra import spectra_section
from spinid.validate.flight_metrics import LogMetrics
from spinid.validate.spectra import FlightSpectra


def metrics_report(results: Sequence[LogMetrics], table: pd.DataFrame, logs: Sequence[Path],
                   airframe_source: str, command: list[str] | None = None,
                   tables: Mapping[str, pd.DataFrame] | None = None,
                   spectra: Sequence[FlightSpectra] = ()) -> Report:
    """Summary, the measured-table row(s), every log's quantities with its window, each
    log's interactive flight view (``tables``: log -> canonical table) and the spectra."""
    rep = Report("spinid metrics: Table II quantities from flight logs", command=command)
    row = table.iloc[0]
    items = {"prototype": str(row["prototype"]), "alpha": f"{row['alpha']:g}",
             "logs": f"{len(results)} ({sum(r.kind == 'hover' for r in results)} hover)"}
    for col in ("omega_z_mean_radps", "T_s_s"):
        if pd.notna(row.get(col)):
            items[col] = f"{row[col]:.3f}"
    rep.summary("Position RMSE against the logged (or given) reference, RMS INDI correction "
                "|u_INDI - u_NMPC| and the 95th percentile of the largest rotor's thrust "
                "utilisation k_t varpi^2 / u_max over each tracking log's metric window; the "
                "hover spin rate on the steadiest 12 s steady-hover window of each hover log "
                "(paper Sec. VI-B, Table II).", items)
    inputs = [*logs]
    if Path(airframe_source).is_file():
        inputs.append(Path(airframe_source))
    rep.inputs(inputs)
    rep.section("Measured table", "The row(s) in the layout of the bundled paper table "
                "(spinid/data/reference/prototype_selection_paper.csv); `-o` writes them.")
    rep.table(table.set_index("prototype"), caption="Measured prototype-selection row(s).",
              float_fmt="{:.3f}")
    rep.section("Per log")
    per = pd.DataFrame([{k: v for k, v in r.as_dict().items() if k != "notes"}
                        for r in results]).set_index("log")
    rep.table(per, caption="Quantities of each log (metric window in seconds since the log "
              "start).", float_fmt="{:.4g}")
    notes = [f"{r.source}: {n}" for r in results for n in r.notes]
    if notes:
        rep.text("Notes: " + "; ".join(notes) + ".")
    if tables:
        _flight_views(rep, results, tables)
    spectra_section(rep, spectra)
    return rep


def _flight_views(rep: Report, results: Sequence[LogMetrics],
                  tables: Mapping[str, pd.DataFrame]) -> None:
    """One linked-time flight view per log, its metric window shaded."""
    from spinid.report.flightplot import FLIGHT_VIEW, flight_panels, present
    from spinid.report.interactive import time_panels

    rep.section("Flight views", "Each log's position, tracking error, velocity, gyro, "
                "accelerometer, rotor speeds, thrust commands and INDI correction on one "
                "linked time axis; shaded: the metric window (tracking) or the steady-hover "
                "window (hover).")
    for r in results:
        tab = tables.get(r.source)
        if tab is None:
            continue
        panels = flight_panels({r.source: tab}, present(FLIGHT_VIEW, set(tab.columns)))
        if r.metric_window_s is not None:
            for p in panels:
                p.bands.append((*r.metric_window_s, "metric window" if r.kind == "tracking"
                                else "steady-hover window"))
        layout, note = time_panels(panels, height=170)
        rep.interactive(layout, caption=f"{r.source} ({r.kind}). {note}")
