"""The HTML report of ``spinid calibrate-uncertainty --report FILE.html`` and its
leave-one-out table."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from spinid.design.calibration import PREDICTED, CalibrationResult
from spinid.report import Report


def loo_table(loo: Sequence[dict]) -> pd.DataFrame:
    """Per held-out prototype (rows) and quantity (columns): ``median [lo, hi] / measured``,
    starred when the measured value is outside the 90 % interval."""
    out = {}
    for r in loo:
        cells = {}
        for q in PREDICTED:
            if q not in r["predicted"]:
                continue
            lo, hi = r["interval_90"][q]
            star = "" if r["inside"][q] else " *"
            cells[q] = (f"{r['predicted'][q]:.3g} [{lo:.3g}, {hi:.3g}] / "
                        f"{r['measured'][q]:.3g}{star}")
        out[r["held_out"]] = cells
    return pd.DataFrame(out).T.rename_axis("held out")


def calibration_report(result: CalibrationResult, loo: Sequence[dict] | None, table: Path,
                       command: list[str] | None = None) -> Report:
    """Summary, posterior, in-sample fit with the confirmation runs, the emulator's held-out
    error and the leave-one-out table."""
    rep = Report("spinid calibrate-uncertainty: one posterior for several prototypes",
                 command=command)
    post = result.posterior
    items = {"prototypes": ", ".join(result.prototypes),
             "sampler": f"emcee, {post.n_walkers} walkers x {post.n_steps} steps, acceptance "
                        f"{post.acceptance:.2f}",
             "emulator": f"{result.design_runs} design points "
                         f"({result.emulator.n_diverged} diverged)",
             "wall time": f"{result.elapsed_s:.0f} s ({result.n_runs} confirmation runs)"}
    if loo:
        inside = [v for r in loo for v in r["inside"].values()]
        items["leave-one-out inside 90 %"] = f"{sum(inside)} of {len(inside)}"
    rep.summary(result.profile.describe() + ". " + result.profile.provenance["method"] + ".",
                items)
    rep.inputs([p for p in (table, *(Path(r.airframe.source) for r in result.rows))
                if p.is_file()])
    rep.section("Posterior", "Mean and 90 % credible interval of every sampled parameter; "
                "priors and bounds: " + "; ".join(
                    f"{k}: {v['prior_mean']:g} +- {v['prior_sd']:g} in [{v['bounds'][0]:g}, "
                    f"{v['bounds'][1]:g}] ({v['basis']})"
                    for k, v in result.profile.provenance["search"].items()) + ".")
    rep.table(pd.DataFrame({k: {"mean": v["mean"], "ci90 low": v["ci90"][0],
                                "ci90 high": v["ci90"][1]}
                            for k, v in post.summary().items()}).T, float_fmt="{:.4g}")
    rep.section("Fit", "In-sample: measured, the posterior-predictive median and 90 % "
                "interval of the measured value, and at the point estimate the emulated and "
                "the really simulated value (confirmation runs).")
    rep.table(result.fit_table().set_index(["prototype", "quantity"]), float_fmt="{:.3f}")
    rep.section("What explains each quantity", "Per measured quantity, ln(measured / the "
                "simulator without mechanisms) at each prototype's yaw damping, and the share "
                "of it carried at the point estimate by each mechanism (one at a time: that "
                "mechanism set back to its default), by their interaction, by the model "
                "discrepancy (its conditional mean) and by the residual (measurement noise "
                "and emulator error). A share near 1 for one mechanism at every prototype "
                "is an alpha-independent level; the discrepancy's is what no mechanism "
                "explains. Shares of a near-zero log ratio (the hover rate, which the yaw "
                "damping carries) are not meaningful.")
    rep.table(result.explained().set_index(["prototype", "quantity"]), float_fmt="{:+.2f}")
    rep.section("Emulator", "Error on the held-out design points (log units): RMS and "
                "largest error of the latent mean, and the share of runs inside the 90 % "
                "interval of one run.")
    rep.table(pd.DataFrame(result.emulator.held_out).T, float_fmt="{:.3f}")
    if loo:
        rep.section("Leave-one-out", "Each prototype predicted by the posterior of the "
                    "others: median [90 % interval] / measured (* = outside).")
        rep.table(loo_table(loo))
    return rep
