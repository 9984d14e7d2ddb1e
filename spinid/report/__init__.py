"""Self-contained HTML reports for spinid commands (issue 7).

:class:`Report` builds one offline HTML file (summary first, inputs with hashes, sections
of tables and figures, provenance); :mod:`spinid.report.plots` makes the standard figures;
:mod:`spinid.report.check` checks a written file's structure without a browser;
``python -m spinid.report.demo OUT.html`` writes a demo with every plot type.

Typical use behind a command's ``--report FILE.html``::

    from spinid.report import Report, plots

    rep = Report("spinid fit: prototype II", seeds={"bootstrap": seed})  # argv recorded
    rep.summary("Drag and residual terms fitted on 3 logs.", {"samples": f"{n:,}"})
    rep.inputs(log_paths)
    rep.section("Coefficients", "Eq. (9) drag and eq. (8) residual terms, 95 % intervals.")
    rep.table(coeff_df, caption="Fitted coefficients", highlight_min=["rmse"])
    rep.figure(plots.residuals_over_time(t, {"a_B": res}, ylabel="residual [m/s²]"),
               caption="Fit residuals")
    rep.write(report_path)  # atomic; summary first, provenance last
"""

from spinid.report.document import Report

__all__ = ["Report"]
