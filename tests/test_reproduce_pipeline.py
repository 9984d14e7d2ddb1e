"""End to end: ``make reproduce`` (fit -> validate held-out -> sweep-alpha) on a reduced set."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from spinid.report.check import parse

ROOT = Path(__file__).resolve().parents[1]

#: sections every report of the main job must have, in this order (issue 7, item 2)
SECTIONS = {
    "fit": ["Summary", "Inputs", "Coefficients", "Identifiability", "Fit residuals",
            "Predicted vs measured (in-sample)", "Spin rate", "Provenance"],
    "validate": ["Summary", "Inputs", "RMSE table", "Predicted vs measured (held-out)",
                 "Provenance"],
    "sweep": ["Summary", "Inputs", "Sweep table", "Selection", "Tracking", "Spin rate",
              "Comparison with the paper", "Provenance"],
}


#: the reports of the job, each linked from the other two
LINKED = {f"{name}.html" for name in SECTIONS}


def _in_order(have: list[str], want: list[str]) -> bool:
    it = iter(have)
    return all(any(h == w for h in it) for w in want)


@pytest.mark.slow
def test_make_reproduce_writes_the_three_reports_tables_and_params(tmp_path):
    make = shutil.which("make")
    if make is None:
        pytest.skip("GNU make is not installed")
    bin_dir = Path(sys.executable).parent
    fit = " ".join(f"datasets/fit/II/{n}.mcap" for n in ("hover", "lemniscate_4mps",
                                                        "lemniscate_5mps"))
    proc = subprocess.run(
        [make, "--no-print-directory", "-o", str(bin_dir / "spinid"), "reproduce",
         f"BIN={bin_dir}", f"REPORTS={tmp_path}", f"FIT_LOGS={fit}",
         "HELDOUT_LOGS=datasets/heldout/II/lemniscate_4.5mps.mcap",
         "BENCH_CSVS=datasets/bench/rotor_1.csv",
         "SWEEP_ARGS=--alpha 0.5,0.75 --speeds 5 --duration 8 --no-gates --jobs 2 "
         "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "reproduce: reports in" in proc.stdout
    assert "kappa_tau" in proc.stdout and "tau_m" in proc.stdout    # bench and motor fits

    for name, want in SECTIONS.items():
        page = parse((tmp_path / f"{name}.html").read_text(encoding="utf-8"))
        assert not page.errors, (name, page.errors)
        titles = [title for _, title in page.sections]
        assert _in_order(titles, want), (name, titles)
        assert page.images and all(u.startswith(("data:", "#")) or u in LINKED
                                   for u in page.urls), name
        # the reports link each other (spinid link-reports, run by make reproduce)
        assert set(page.urls) & LINKED == LINKED - {f"{name}.html"}, name

    params = tomllib.loads((tmp_path / "params.toml").read_text())
    truth = tomllib.loads((ROOT / "datasets/truth/prototype_II.toml").read_text())["aero"]
    d_fit = params["aero"]["drag_over_mass_per_s"]
    d_true = [truth["drag_over_mass_per_s"][i][i] for i in range(3)]
    assert d_fit == pytest.approx(d_true, rel=0.15)                 # reduced set, loose

    table = pd.read_csv(tmp_path / "validate.csv")
    vec = table.set_index(["quantity", "model"])["vector"]
    assert vec["angular", "drag_residual"] < 0.8 * vec["angular", "rigid_body"]
    assert vec["translational", "drag"] < vec["translational", "rigid_body"]

    sweep = pd.read_csv(tmp_path / "sweep.csv")
    assert sorted(sweep["alpha"].round(2)) == [0.5, 0.75]
    assert (sweep.set_index("alpha")["T_s_s"].diff().dropna() > 0).all()  # larger alpha, slower
