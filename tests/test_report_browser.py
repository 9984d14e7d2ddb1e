"""Render the demo report in headless Chromium and check every figure loads (issue 7, item 4).

Needs Debian's ``chromium`` (``/usr/bin/chromium`` or on PATH); skipped with the reason
when it is absent. The report's inline script writes, after the page's load event, how
many ``<img>`` elements decoded to a non-empty image into ``data-images-loaded`` /
``data-images-total`` on ``<body>``; ``--dump-dom`` returns that DOM.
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

from spinid.report import demo
from spinid.report.check import parse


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
