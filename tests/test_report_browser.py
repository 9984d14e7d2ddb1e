"""Render reports in headless Chromium: every figure loads (issue 7, item 4) and every
interactive figure renders offline and zooms (issue 23, item 4).

Needs Debian's ``chromium`` (``/usr/bin/chromium`` or on PATH); skipped with the reason
when it is absent. The report's inline script writes, after the page's load event, how
many ``<img>`` elements decoded to a non-empty image into ``data-images-loaded`` /
``data-images-total`` on ``<body>``; ``--dump-dom`` returns that DOM. The interactive checks
go through :func:`spinid.report.browser.probe` (an instrumented copy of each report; every
host name resolves nowhere): each real report of ``fit logs``, ``validate held-out``,
``metrics``, ``plot`` and ``sweep-alpha`` (slow) on bundled data, and negative controls that
make each check fail.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from spinid.cli import main
from spinid.report import demo
from spinid.report.browser import probe
from spinid.report.check import parse

ROOT = Path(__file__).resolve().parents[1]
FIT, HELD_OUT = ROOT / "datasets" / "fit" / "II", ROOT / "datasets" / "heldout" / "II"


def _chromium() -> str:
    """The chromium binary; skipped with the reason when absent (``.ci/run`` installs it and
    sets ``SPINID_REQUIRE_CHROMIUM`` so a chromium that is there but not found fails, or
    ``SPINID_CHROMIUM_ABSENT`` with why it could not be installed)."""
    for candidate in ("/usr/bin/chromium", shutil.which("chromium"),
                      shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file():
            return candidate
    reason = ("headless Chromium not installed (Debian package 'chromium'; /usr/bin/chromium "
              "and 'chromium' on PATH both absent)")
    if os.environ.get("SPINID_REQUIRE_CHROMIUM"):
        pytest.fail(f"{reason}, but SPINID_REQUIRE_CHROMIUM is set (CI installed it)")
    why = os.environ.get("SPINID_CHROMIUM_ABSENT")
    pytest.skip(f"{reason}: {why}" if why else reason)


def _run(chromium: str, tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile-{len(list(tmp_path.glob('profile-*')))}"
    cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--disable-dev-shm-usage", f"--user-data-dir={profile}", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


def _image_counts(chromium: str, tmp_path: Path, html: Path) -> tuple[int, int]:
    dom = _run(chromium, tmp_path, "--virtual-time-budget=10000", "--dump-dom",
               html.resolve().as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom)
    assert body, dom[:500]
    loaded = re.search(r'data-images-loaded="(\d+)"', body.group(0))
    total = re.search(r'data-images-total="(\d+)"', body.group(0))
    assert loaded and total, f"image-check script did not run: {body.group(0)}"
    return int(loaded.group(1)), int(total.group(1))


@pytest.fixture(scope="module")
def demo_html(tmp_path_factory) -> Path:
    return demo.build(seed=3).write(tmp_path_factory.mktemp("report") / "demo.html")


def test_all_figures_load_in_chromium(demo_html, tmp_path):
    chromium = _chromium()
    n_img = len(parse(demo_html.read_text(encoding="utf-8")).images)
    assert n_img == 7  # one per plot type
    assert _image_counts(chromium, tmp_path, demo_html) == (n_img, n_img)


def test_broken_figure_is_detected(demo_html, tmp_path):
    """Negative control: corrupt one embedded PNG and the count must drop by one."""
    chromium = _chromium()
    html = demo_html.read_text(encoding="utf-8")
    start = html.index("data:image/png;base64,") + len("data:image/png;base64,")
    broken = tmp_path / "broken.html"
    broken.write_text(html[:start] + "AAAA" + html[start + 4:], encoding="utf-8")
    loaded, total = _image_counts(chromium, tmp_path, broken)
    assert (loaded, total) == (6, 7)


def test_screenshot_shows_styled_page(demo_html, tmp_path):
    chromium = _chromium()
    shot = tmp_path / "shot.png"
    _run(chromium, tmp_path, f"--screenshot={shot}", "--window-size=1200,2000",
         "--hide-scrollbars", demo_html.resolve().as_uri())
    img = mpimg.imread(shot)[..., :3]
    assert img.shape[:2] == (2000, 1200)
    # the header band is the report's dark navy (#16263d), so the inline CSS applied
    assert np.allclose(img[20, 20], np.array([0x16, 0x26, 0x3D]) / 255, atol=0.02)
    # below the header the page is mostly white but not empty (cards, tables, figures)
    content = img[300:]
    white = np.all(content > 0.97, axis=-1).mean()
    assert 0.4 < white < 0.97, white


def _check_interactive(found: dict, figures: int) -> None:
    assert found["figures"] == figures, found
    assert found["plots"] >= figures and found["rendered"] == found["plots"], found
    assert found["requests"] == [] and found["net_errors"] == [], found
    assert found["console_errors"] == [], found
    assert found["images_loaded"] == found["images_total"], found
    before, after = found["zoom"]["before"], found["zoom"]["after"]
    assert after[1] - after[0] < 0.5 * (before[1] - before[0]), found["zoom"]   # zoomed in


@pytest.fixture(scope="module")
def cli_reports(tmp_path_factory) -> dict[str, Path]:
    """The real reports of the commands on bundled data (small inputs)."""
    d = tmp_path_factory.mktemp("reports")
    logs = [str(FIT / "hover.mcap"), str(FIT / "lemniscate_3mps.mcap")]
    runs = {"fit": ["fit", "logs", *logs, "--airframe", "II", "-o", str(d / "p.toml")],
            "validate": ["validate", "held-out", str(HELD_OUT / "lemniscate_2.5mps.mcap"),
                         "--airframe", "II", "--params", str(d / "p.toml")],
            "metrics": ["metrics", *logs, "--airframe", "II"],
            "plot": ["plot", *logs, "-s", "gyro", "-s", "rotors", "-s", "position_error"]}
    out = {}
    for name, argv in runs.items():
        out[name] = d / f"{name}.html"
        flag = ["-o"] if name == "plot" else ["--report"]
        assert main([*argv, *flag, str(out[name])]) == 0, name
    return out


#: interactive figures of each report: fit (residuals, a_B, omega_dot, spin, PSDs),
#: validate (a_B, omega_dot), metrics (2 flight views, 2 PSD grids), plot (one layout)
FIGURES = {"fit": 5, "validate": 2, "metrics": 4, "plot": 1}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(FIGURES))
def test_report_figures_render_offline_and_zoom(cli_reports, name):
    chromium = _chromium()
    _check_interactive(probe(cli_reports[name], chromium), FIGURES[name])


def test_demo_interactive_figures_render(demo_html):
    _check_interactive(probe(demo_html, _chromium()), 4)


def test_probe_detects_network_console_errors_and_blank_figures(demo_html, tmp_path):
    """Negative control: an external image, a console error and a figure whose rendering
    script is removed are each caught."""
    chromium = _chromium()
    html = demo_html.read_text(encoding="utf-8")
    start = html.index("<script>\n(function() {\n  const fn = function()")
    end = html.index("</script>", start) + len("</script>")
    broken = (html[:start] + '<img src="http://example.invalid/x.png" alt="x">'
              '<script>console.error("boom")</script>' + html[end:])
    page = tmp_path / "broken.html"
    page.write_text(broken, encoding="utf-8")
    found = probe(page, chromium)
    assert found["rendered"] == 0 and found["figures"] == 4
    assert any("example.invalid" in r for r in found["requests"]), found
    assert any("boom" in e for e in found["console_errors"]), found


@pytest.mark.slow
def test_sweep_report_figures_render(tmp_path):
    chromium = _chromium()
    rep = tmp_path / "sweep.html"
    assert main(["sweep-alpha", "--alpha", "0.5,0.75", "--speeds", "4,5", "--duration", "8",
                 "--hover-duration", "13", "--jobs", "2", "--no-gates",
                 "-o", str(tmp_path / "s.csv"), "--report", str(rep)]) == 0
    # trade-off, e_RMSE per speed, top view, spin rate
    _check_interactive(probe(rep, chromium), 4)
