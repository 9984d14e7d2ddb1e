"""The HTML report of ``spinid calibrate-uncertainty --report FILE.html`` and its
leave-one-out table."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from spinid.design.calibration import PREDICTED, CalibrationResult
from spinid.report import Report


def loo_table(loo: Sequence[dict]) -> pd.DataFrame:
    """Simulated / measured ratio of each held-out prototype (rows) per quantity (columns)."""
    return pd.DataFrame({r["held_out"]: {q: r["predicted"][q] / r["measured"][q]
                                         for q in PREDICTED if q in r["predicted"]
                                         and r["measured"].get(q)}
                         for r in loo}).T.rename_axis("held out")


def calibration_report(result: CalibrationResult, loo: Sequence[dict] | None, table: Path,
                       command: list[str] | None = None) -> Report:
    """Summary, the fit at the optimum, the search history and the leave-one-out table."""
    rep = Report("spinid calibrate-uncertainty: one profile for several prototypes",
                 command=command)
    b = result.best
    items = {"prototypes": ", ".join(result.prototypes), "loss": f"{b.loss:.3f}",
             "profiles": str(len(result.history)),
             "wall time": f"{result.elapsed_s:.0f} s ({result.n_runs} runs)"}
    if loo:
        worst = max(abs(r["predicted"]["e_rmse_5_m"] / r["measured"]["e_rmse_5_m"] - 1)
                    for r in loo if "e_rmse_5_m" in r["predicted"])
        items["worst held-out e_RMSE_5 miss"] = f"{100 * worst:.0f} %"
    rep.summary(result.profile.describe() + ". " + result.profile.provenance["method"] + ".",
                items)
    rep.inputs([p for p in (table, *(Path(r.airframe.source) for r in result.rows))
                if p.is_file()])
    rep.section("Fit", "Measured vs simulated at the optimum (in-sample for every row).")
    rep.table(result.fit_table().set_index(["prototype", "quantity"]), float_fmt="{:.3f}")
    rep.section("Search", "Every candidate profile simulated, with its data and prior terms; "
                "priors and bounds: " + "; ".join(
                    f"{k}: {v['prior_mean']:g} +- {v['prior_sd']:g} in [{v['bounds'][0]:g}, "
                    f"{v['bounds'][1]:g}] ({v['basis']})"
                    for k, v in result.profile.provenance["search"].items()) + ".")
    rep.table(result.history_table(), caption="Coordinate-search history.", float_fmt="{:.4g}",
              highlight_min=["loss"])
    if loo:
        rep.section("Leave-one-out", "Each prototype predicted by the profile calibrated on "
                    "the others (simulated / measured).")
        rep.table(loo_table(loo), float_fmt="{:.2f}")
    return rep
