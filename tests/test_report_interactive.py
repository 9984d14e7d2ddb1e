"""Interactive report figures without a browser: decimation keeps every extremum, reports
stay one offline file, and ``spinid plot`` (issue 23)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import argrelextrema

from spinid.cli import main
from spinid.report import Report, interactive, plots
from spinid.report.check import parse
from spinid.report.decimate import keep_indices, keep_rows, minmax

DATA = Path(__file__).resolve().parents[1] / "datasets" / "fit" / "II"


def test_minmax_keeps_every_local_extremum():
    rng = np.random.default_rng(2)
    n, buckets = 200_000, 500                       # 400 samples per bucket
    t = np.arange(n) * 0.002
    y = np.sin(2 * np.pi * 0.05 * t) + 0.3 * np.sin(2 * np.pi * 0.7 * t) \
        + 0.01 * rng.standard_normal(n)
    spikes = np.arange(0, n, 5000) + rng.integers(0, 400, n // 5000)   # >= 11 buckets apart
    y[spikes] += rng.choice([-5.0, 5.0], spikes.size)
    td, yd = minmax(t, y, buckets)
    assert td.size <= 2 * buckets + 2 and np.all(np.diff(td) > 0)
    kept = set(keep_indices(y, buckets).tolist())
    order = n // buckets                           # extremum of +- one bucket
    for cmp in (np.greater, np.less):
        ext = argrelextrema(y, cmp, order=order)[0]
        assert ext.size > 20
        assert set(ext.tolist()) <= kept
    assert set(spikes.tolist()) <= kept             # every spike at its time and value
    # each bucket's own min and max are drawn
    edges = np.linspace(0, n, buckets + 1).astype(int)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        assert a + int(np.argmax(y[a:b])) in kept and a + int(np.argmin(y[a:b])) in kept


def test_minmax_keeps_gaps_and_short_series():
    y = np.arange(10_000, dtype=float)
    y[5000] = np.nan
    x = np.arange(y.size, dtype=float)
    xd, yd = minmax(x, y, 100)
    assert np.isnan(yd).sum() == 1 and xd[np.isnan(yd)][0] == 5000.0
    assert minmax(x[:150], y[:150], 100)[0].size == 150          # short: untouched
    assert minmax(x, y, 0)[0].size == y.size                      # 0: every sample
    # a segment break: both neighbours kept, a NaN between them
    z = np.sin(x / 300.0)
    xd, yd = minmax(x, z, 100, breaks=np.array([7000]))
    i = int(np.flatnonzero(np.isnan(yd))[0])
    assert (xd[i - 1], xd[i + 1]) == (6999.0, 7000.0) and np.isnan(xd[i])
    # rows of several series keep every series' extremes
    two = np.column_stack([z, np.cos(x / 77.0)])
    rows = keep_rows(two, buckets=100)
    assert set(keep_indices(two[:, 0], 100)) | set(keep_indices(two[:, 1], 100)) == set(rows)


def _report(tmp_path: Path) -> Path:
    t = np.linspace(0.0, 20.0, 50_000)
    rep = Report("interactive $$x$$", command=["spinid", "test"])
    rep.summary("Interactive figures.")
    layout, note = interactive.time_panels([interactive.Panel(
        "signal", "y [m]", [interactive.Line("a $$b$$ <script>", t, np.sin(t))])])
    rep.section("Time series")
    rep.interactive(layout, caption=note, fallback=plots.residuals_over_time(
        t, {"r": np.sin(t)}, ylabel="m"))
    rep.interactive(interactive.scatter_labelled([1.0, 2.0], [0.1, 0.2], ["α=0.5", "α=0.7"],
                                                 xlabel="T_s", ylabel="e", title="tradeoff",
                                                 extra={"U95": [0.7, 0.8]}, selected="α=0.5"))
    return rep.write(tmp_path / "r.html")


def test_interactive_report_is_one_offline_file(tmp_path):
    html = _report(tmp_path).read_text(encoding="utf-8")
    doc = parse(html)
    assert doc.errors == []
    # no external URL in any src/href: BokehJS and the data are inline
    assert doc.urls and all(u.startswith(("data:", "#")) for u in doc.urls), doc.urls
    assert "<link" not in html and "@import" not in html
    assert html.count("BEGIN bokeh.min.js") == 1                 # BokehJS once, inline
    assert html.count('data-interactive="bokeh"') == 2
    assert html.count('class="print-fallback"') == 1              # the fallback image
    assert "drawn decimated" in html.lower() or "Drawn decimated" in html
    assert "a $$b$$ <script>" not in html                        # user text escaped
    assert re.search(r"PlainText", html)                          # labels never parsed as TeX


def test_plot_command_overlays_logs_and_names_near_matches(tmp_path, capsys):
    out = tmp_path / "plot.html"
    hover, lem = DATA / "hover.mcap", DATA / "lemniscate_2mps.mcap"
    rc = main(["plot", str(hover), str(lem), "-s", "gyro", "-s", "omega_b_z_radps",
               "-s", "position_error", "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    html = out.read_text(encoding="utf-8")
    assert all(u.startswith(("data:", "#")) for u in parse(html).urls)
    assert "hover.mcap: z" in html and "lemniscate_2mps.mcap: z" in html
    capsys.readouterr()
    rc = main(["plot", str(hover), "-s", "gyr", "-s", "rotorz", "-o", str(tmp_path / "x.html")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "'gyr' (did you mean gyro" in err and "rotors" in err
    assert not (tmp_path / "x.html").exists()


def test_plot_without_output_writes_a_temporary_file(tmp_path, capsys, monkeypatch):
    from spinid.logs import read_log, write_table

    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    table = write_table(read_log(DATA / "hover.mcap"), tmp_path / "hover.parquet")
    rc = main(["plot", str(table), "-s", "rotors"])
    out = capsys.readouterr().out.strip()
    assert rc == 0 and out.startswith("wrote ")
    path = Path(out.removeprefix("wrote "))
    assert path.parent == tmp_path and path.suffix == ".html" and path.stat().st_size > 0


@pytest.mark.parametrize("buckets", ["-1", "999999999"])
def test_plot_bounds_the_bucket_count(buckets, tmp_path, capsys):
    rc = main(["plot", str(DATA / "hover.mcap"), "--buckets", buckets,
               "-o", str(tmp_path / "p.html")])
    assert rc == 2 and "--buckets" in capsys.readouterr().err


def test_plot_reads_a_real_px4_ulog(shared_data, tmp_path, capsys):
    """Any format spinid reads: a real PX4 ULog's gyro, motor commands and battery."""
    out = tmp_path / "ulg.html"
    rc = main(["plot", str(shared_data / "px4" / "quadrotor_local.ulg"), "-s", "gyro",
               "-s", "motor_cmd", "-s", "battery", "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    html = out.read_text(encoding="utf-8")
    assert html.count('data-interactive="bokeh"') == 1
    for title in ('"text":"gyro"', '"text":"motor_cmd"', '"text":"battery"'):
        assert title in html
