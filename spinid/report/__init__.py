"""Self-contained HTML reports for spinid commands (issue 7).

:class:`Report` builds one offline HTML file (summary first, inputs with hashes, sections
of tables and figures, provenance); :mod:`spinid.report.plots` makes the standard (static,
Matplotlib) figures, :mod:`spinid.report.interactive` the interactive ones (Bokeh, inline:
linked time axes, pan/zoom, hover; :mod:`spinid.report.decimate` keeps long series' peaks),
:mod:`spinid.report.flightplot` the flight views of ``spinid plot`` and
:mod:`spinid.report.spectra` the spectra section; :mod:`spinid.report.check` checks a
written file's structure without a browser, :mod:`spinid.report.browser` in headless
Chromium; ``python -m spinid.report.demo OUT.html`` writes a demo with every plot type.

Typical use behind a command's ``--report FILE.html``::

    from spinid.report import Report, interactive, plots

    rep = Report("spinid fit: prototype II", seeds={"bootstrap": seed})  # argv recorded
    rep.summary("Drag and residual terms fitted on 3 logs.", {"samples": f"{n:,}"})
    rep.inputs(log_paths)
    rep.section("Coefficients", "Eq. (9) drag and eq. (8) residual terms, 95 % intervals.")
    rep.table(coeff_df, caption="Fitted coefficients", highlight_min=["rmse"])
    rep.figure(plots.residuals_over_time(t, {"a_B": res}, ylabel="residual [m/s²]"),
               caption="Fit residuals")
    layout, note = interactive.time_panels([interactive.Panel("a_B", "[m/s²]", [
        interactive.Line("x", t, res[:, 0])])])
    rep.interactive(layout, caption="Fit residuals. " + note)   # BokehJS inlined once
    rep.write(report_path)  # atomic; summary first, provenance last
"""

from spinid.report.document import Report

__all__ = ["Report"]
