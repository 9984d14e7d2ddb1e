"""Report HTML without a browser: structure, order, provenance, escaping, images, tables."""

from __future__ import annotations

import base64
import hashlib
import io
import re

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from spinid import __version__
from spinid.errors import SpinidError
from spinid.report import Report, markup
from spinid.report.check import parse, png_size
from spinid.report.provenance import KEY_PACKAGES

EVIL = '<script>alert("x")</script> & <b>bold</b>'


def _fig(width_in=4.0, height_in=3.0) -> Figure:
    fig = Figure(figsize=(width_in, height_in))
    ax = fig.add_subplot()
    ax.plot([0, 1, 2], [0, 1, 4])
    return fig


def _report(tmp_path) -> Report:
    data = tmp_path / "log.mcap"
    data.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 10)
    rep = Report("Fit of prototype II", command=["spinid", "fit", "logs", "log.mcap"],
                 seeds={"bootstrap": 7})
    rep.section("Coefficients", "Eq. (9) drag, **bold** and `code`.")
    rep.table(pd.DataFrame({"c": [0.1, 0.02], "A_v": [1.5, np.nan]},
                           index=pd.Index(["x", "y"], name="axis")), caption="fitted")
    rep.figure(_fig(), caption="residuals")
    rep.summary("Two coefficients fitted.", {"samples": "1200", "RMSE": "0.21 m/s²"})
    rep.inputs([data])
    rep.section("Validation")
    rep.figure(_fig(6.0, 2.5), caption="predicted vs measured", alt="accel plot")
    rep.text("- first point\n- second point")
    return rep


def test_structure_order_and_provenance(tmp_path):
    path = _report(tmp_path).write(tmp_path / "out" / "fit.html")
    html = path.read_text(encoding="utf-8")
    doc = parse(html)
    assert doc.doctype
    assert doc.errors == []
    # summary first even though summary() was called after a section; inputs next;
    # user sections in call order; provenance last
    assert [s[1] for s in doc.sections] == ["Summary", "Inputs", "Coefficients", "Validation",
                                            "Provenance"]
    assert html.index('id="summary"') < html.index("Two coefficients fitted.")
    assert html.index("Two coefficients fitted.") < html.index('id="inputs"')
    prov = html[html.index('id="provenance"'):]
    assert f"spinid version</dt><dd>{__version__}" in prov
    assert "spinid fit logs log.mcap" in prov
    assert "bootstrap=7" in prov
    assert re.search(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC", prov)
    for name in KEY_PACKAGES:
        assert f"<code>{name} " in prov
    # the TOC links every section
    for sid, _ in doc.sections:
        assert f'href="#{sid}"' in html


def test_self_contained_and_images_are_valid_pngs(tmp_path):
    html = _report(tmp_path).write(tmp_path / "fit.html").read_text(encoding="utf-8")
    doc = parse(html)
    assert not re.search(r"https?://", html)
    assert "<link" not in html and "@import" not in html
    assert all(u.startswith(("data:", "#")) for u in doc.urls), doc.urls
    assert len(doc.images) == 2
    for img, (w_in, h_in) in zip(doc.images, [(4.0, 3.0), (6.0, 2.5)], strict=True):
        w, h = png_size(img["src"])
        assert (w, h) == (round(w_in * 144), round(h_in * 144))
        assert (int(img["width"]), int(img["height"])) == (w_in * 100, h_in * 100)
        raw = base64.b64decode(img["src"].split(",", 1)[1])
        pixels = mpimg.imread(io.BytesIO(raw), format="png")
        assert pixels.shape[:2] == (h, w)
        assert pixels[..., :3].std() > 0.01  # something was drawn
    assert doc.images[1]["alt"] == "accel plot"
    assert doc.images[0]["alt"] == "residuals"


def test_user_text_is_escaped_everywhere(tmp_path):
    rep = Report(EVIL, command=["spinid", EVIL], seeds={EVIL: 1})
    rep.summary(EVIL, {EVIL: EVIL})
    rep.section(EVIL, EVIL)
    rep.table(pd.DataFrame({EVIL: [EVIL]}, index=pd.Index([EVIL], name=EVIL)), caption=EVIL)
    rep.figure(_fig(), caption=EVIL, alt=EVIL)
    html = rep.write(tmp_path / "evil.html").read_text(encoding="utf-8")
    doc = parse(html)
    assert doc.errors == []
    assert doc.scripts == 1  # only the report's own image-check script
    assert '<script>alert' not in html and "<b>bold</b>" not in html
    assert "&lt;script&gt;alert(" in html
    assert EVIL in doc.text  # the parsed text equals the original string


def test_markup_subset():
    html = str(markup.render("A **b** *c* `d<e>`\nnext line\n\n- one\n- two *x*\n\n1. a\n2. b"))
    assert html == ("<p>A <strong>b</strong> <em>c</em> <code>d&lt;e&gt;</code><br>next line"
                    "</p>\n<ul><li>one</li><li>two <em>x</em></li></ul>\n"
                    "<ol><li>a</li><li>b</li></ol>")
    assert str(markup.render("`**not bold**` 2*3*4")) == (
        "<p><code>**not bold**</code> 2*3*4</p>")
    assert str(markup.render("a\x000\x00b `c`")) == "<p>a0b <code>c</code></p>"


def test_table_formatting_and_highlights(tmp_path):
    df = pd.DataFrame({"alpha": [0.5, 0.65, 0.75], "e_rmse_m": [0.241, 0.151, 0.1512],
                       "T_s": [0.57, 0.86, 1.34], "n": [3, 4, 5], "ok": [True, False, True],
                       "note": ["a", None, "c"]},
                      index=pd.Index(["I", "II", "III"], name="prototype"))
    df.loc["II", "T_s"] = np.nan
    rep = Report("t")
    rep.summary("s")
    rep.table(df, float_fmt={"alpha": "{:.2f}"}, highlight_min=["e_rmse_m"],
              highlight_max=["alpha"], highlight_rows=["II"])
    html = rep.render()
    rows = re.findall(r"<tr(?: class=\"(\w+)\")?>(.*?)</tr>", html, re.S)
    header, body = rows[0][1], rows[1:]
    assert re.findall(r"<th[^>]*>(.*?)</th>", header) == [
        "prototype", "alpha", "e_rmse_m", "T_s", "n", "ok", "note"]
    cells = [re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", r[1]) for r in body]
    assert cells[0] == ["I", "0.50", "0.241", "0.57", "3", "yes", "a"]
    assert cells[1] == ["II", "0.65", "0.151", "—", "4", "no", "—"]
    assert [r[0] for r in body] == ["", "selected", ""]
    assert '<td class="num best">0.151</td>' in body[1][1]
    assert '<td class="num best">0.75</td>' in body[2][1]
    assert html.count(" best") == 2
    with pytest.raises(ValueError, match="no column 'missing'"):
        rep.table(df, highlight_min=["missing"])
    with pytest.raises(ValueError, match="no row 'IV'"):
        rep.table(df, highlight_rows=["IV"])


def test_default_index_hidden_and_multiindex_columns():
    df = pd.DataFrame([[1.0, 2.0]], columns=pd.MultiIndex.from_tuples([("a_B", "x"),
                                                                       ("a_B", "y")]))
    rep = Report("t")
    rep.summary()
    rep.table(df)
    html = rep.render()
    assert re.findall(r"<th[^>]*>(.*?)</th>", html.split("<thead>")[1].split("</thead>")[0]) \
        == ["a_B / x", "a_B / y"]


def test_summary_required_and_content_before_section():
    rep = Report("t")
    rep.text("orphan paragraph")
    with pytest.raises(ValueError, match="summary"):
        rep.render()
    rep.summary(items={"k": "v"})
    doc = parse(rep.render())
    assert [s[1] for s in doc.sections] == ["Summary", "", "Provenance"]


def test_inputs_hash_files_and_directories(tmp_path):
    f = tmp_path / "a.csv"
    f.write_bytes(b"k_t,kappa\n1,2\n")
    d = tmp_path / "bag"
    (d / "sub").mkdir(parents=True)
    (d / "metadata.yaml").write_text("x: 1\n")
    (d / "sub" / "b_0.mcap").write_bytes(b"\0" * 3000)
    rep = Report("t")
    rep.summary()
    rep.inputs([f, d])
    html = rep.render()
    assert hashlib.sha256(f.read_bytes()).hexdigest() in html
    assert "directory, 2 files" in html and "2.9 KiB" in html and "14 B" in html
    before = rep._inputs[1].sha256
    (d / "sub" / "b_0.mcap").write_bytes(b"\1" * 3000)
    rep2 = Report("t")
    rep2.inputs([d])
    assert rep2._inputs[0].sha256 != before
    with pytest.raises(SpinidError, match="nope.mcap: report input does not exist"):
        rep.inputs([tmp_path / "nope.mcap"])


def test_deterministic_with_source_date_epoch(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    a = _report(tmp_path).render()
    b = _report(tmp_path).render()
    assert a == b
    assert "2023-11-14 22:13:20 UTC" in a


def test_svg_figures_and_figure_closed(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(3, 2))
    fig.add_subplot().plot([1, 2], [3, 4])
    rep = Report("t")
    rep.summary()
    rep.figure(fig, fmt="svg")
    assert not plt.fignum_exists(fig.number)
    src = parse(rep.render()).images[0]["src"]
    assert src.startswith("data:image/svg+xml;base64,")
    svg = base64.b64decode(src.split(",", 1)[1]).decode()
    assert "<svg" in svg and "</svg>" in svg
    with pytest.raises(ValueError, match="'png' or 'svg'"):
        rep.figure(_fig(), fmt="jpg")


def test_section_ids_unique():
    rep = Report("t")
    rep.summary()
    for title in ("Summary", "Fit", "Fit", "Provenance", "!!!"):
        rep.section(title)
    ids = [s[0] for s in parse(rep.render()).sections]
    assert len(ids) == len(set(ids))
    assert ids == ["summary", "summary-2", "fit", "fit-2", "provenance-2", "section",
                   "provenance"]
