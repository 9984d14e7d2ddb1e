"""``spinid link-reports``: each report of a job links the others (relative paths)."""

from __future__ import annotations

from spinid.cli import main
from spinid.report import Report
from spinid.report.check import parse


def _report(path, title):
    rep = Report(title, command=["spinid", "test"])
    rep.summary(f"{title} summary.")
    return rep.write(path)


def test_reports_link_each_other_and_relinking_replaces_the_links(tmp_path, capsys):
    a = _report(tmp_path / "fit.html", "fit")
    b = _report(tmp_path / "sub" / "sweep.html", "sweep")
    assert main(["link-reports", str(a), str(b)]) == 0
    assert "linked 2 report(s)" in capsys.readouterr().out
    page_a, page_b = (parse(p.read_text(encoding="utf-8")) for p in (a, b))
    assert not page_a.errors and not page_b.errors
    assert "sub/sweep.html" in page_a.urls and "../fit.html" in page_b.urls
    assert main(["link-reports", str(a), str(b)]) == 0           # idempotent
    assert a.read_text(encoding="utf-8").count('class="related"') == 1


def test_a_file_that_is_not_a_report_is_refused_before_any_is_rewritten(tmp_path, capsys):
    a = _report(tmp_path / "fit.html", "fit")
    before = a.read_bytes()
    other = tmp_path / "notes.html"
    other.write_text("<html><body>mine</body></html>")
    assert main(["link-reports", str(a), str(other)]) == 2
    err = capsys.readouterr().err
    assert "notes.html" in err and "not a spinid HTML report" in err
    assert a.read_bytes() == before and "mine" in other.read_text()
    assert main(["link-reports", str(a), str(a)]) == 2
