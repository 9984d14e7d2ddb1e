"""Self-contained HTML reports for spinid commands (issue 7).

:class:`Report` builds one offline HTML file (summary first, inputs with hashes, sections
of tables and figures, provenance); :mod:`spinid.report.plots` makes the standard figures.
"""

from spinid.report.document import Report

__all__ = ["Report"]
