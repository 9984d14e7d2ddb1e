"""Interactive reports: size and load time of the bundled fit report, and `spinid plot` of an
hour of flight, whole-process (issue 23).

    .venv/bin/python benchmarks/bench_reports.py [--minutes 10] [--keep DIR] [--skip-hour]

Each case is a fresh process, as a user runs it:

* baseline: ``spinid fit logs datasets/fit/II/*.mcap --airframe II -o params.toml``;
* the same with ``--report fit.html``: wall time, size, and in headless Chromium the load
  event (ms after navigation start, real time, :func:`spinid.report.browser.load_time`) and
  the browser process's wall time; a report with a summary only is the browser baseline;
* the hour (:func:`bench_fit_hour.make_hour`: the bundled fit logs tiled to ``--minutes``;
  10 by default so that ``make bench`` stays short, ``--minutes 60`` for the target),
  ingested once to a canonical table; baseline: a process that reads that table
  (``read_table``); then ``spinid plot table.parquet -s position -s velocity -s gyro -s rotors
  -o plot.html`` (12 signals) and the same from the raw ``.mcap`` (which ingests it).

Targets: fit report <= 6 MB and load event <= 2 s; the hour's plot <= 15 MB and <= 10 s.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_fit_hour import BIN, FIT_LOGS, run  # noqa: E402

SIGNALS = ["-s", "position", "-s", "velocity", "-s", "gyro", "-s", "rotors"]


def _mb(path: Path) -> float:
    return path.stat().st_size / 1e6


def fit_report(tmp: Path) -> None:
    from spinid.report import Report
    from spinid.report.browser import load_time

    spinid = str(BIN / "spinid")
    fit = [spinid, "fit", "logs", *map(str, FIT_LOGS), "--airframe", "II",
           "-o", str(tmp / "params.toml")]
    base, _ = run(fit)
    with_report, _ = run([*fit, "--report", str(tmp / "fit.html")])
    empty = Report("baseline page")
    empty.summary("A summary only.")
    empty.write(tmp / "empty.html")
    rows = [("summary-only page (baseline)", tmp / "empty.html"), ("fit report", tmp / "fit.html")]
    print(f"fit logs (5 bundled logs): {base:.2f} s; with --report: {with_report:.2f} s "
          f"(report adds {with_report - base:.2f} s)")
    print(f"{'page':32s} {'MB':>6s} {'load event ms':>14s} {'chromium s':>11s}")
    for label, page in rows:
        runs = [load_time(page) for _ in range(3)]
        load = sorted(r[0] for r in runs)[1]
        wall = sorted(r[1] for r in runs)[1]
        print(f"{label:32s} {_mb(page):6.2f} {load:14.0f} {wall:11.2f}   (median of 3)")
    print("targets: fit report <= 6 MB, load event <= 2000 ms")


def hour_plot(tmp: Path, minutes: float) -> None:
    hour = tmp / "hour.mcap"
    made = subprocess.run([sys.executable, str(Path(__file__).parent / "bench_fit_hour.py"),
                           "--minutes", str(minutes), "--make-only", str(hour)], check=True,
                          capture_output=True, text=True).stdout
    print(f"tiled log: {made}, {_mb(hour):.0f} MB; load average {os.getloadavg()[0]:.1f}")
    spinid = str(BIN / "spinid")
    table = tmp / "table.parquet"
    ingest, _ = run([spinid, "ingest", str(hour), "-o", str(table)])
    read, read_mb = run([sys.executable, "-c", "import sys; from spinid.logs import read_table;"
                         f" read_table({str(table)!r})"])
    plot_t, plot_mb = run([spinid, "plot", str(table), *SIGNALS, "-o", str(tmp / "plot.html")])
    raw_t, raw_mb = run([spinid, "plot", str(hour), *SIGNALS, "-o", str(tmp / "raw.html")])
    print(f"{'case':44s} {'wall s':>8s} {'peak MB':>8s} {'HTML MB':>8s}")
    print(f"{'spinid ingest (once, for the table)':44s} {ingest:8.2f}")
    print(f"{'read_table of the hour (baseline)':44s} {read:8.2f} {read_mb:8.0f}")
    print(f"{'spinid plot table.parquet (12 signals)':44s} {plot_t:8.2f} {plot_mb:8.0f} "
          f"{_mb(tmp / 'plot.html'):8.2f}   plot / read = {plot_t / read:.2f}")
    print(f"{'spinid plot hour.mcap (12 signals)':44s} {raw_t:8.2f} {raw_mb:8.0f} "
          f"{_mb(tmp / 'raw.html'):8.2f}   plot / ingest = {raw_t / ingest:.2f}")
    print("targets: <= 15 MB and <= 10 s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--keep", type=Path, help="directory for the outputs")
    ap.add_argument("--skip-hour", action="store_true", help="only the fit report")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        tmp = args.keep or Path(scratch)
        tmp.mkdir(parents=True, exist_ok=True)
        fit_report(tmp)
        if not args.skip_hour:
            hour_plot(tmp, args.minutes)


if __name__ == "__main__":
    main()
