"""The HTML report of ``spinid screen-mechanisms --report FILE.html``: the verdict, the
per-mechanism table (level, spin slope, stability) and the Morris figures."""

from __future__ import annotations

import numpy as np
import pandas as pd

from spinid.design.screen import ScreenResult
from spinid.report import Report
from spinid.report.plots import morris_plane, signed_effects
from spinid.sim import mechanisms as mech


def screen_report(result: ScreenResult, command: list[str] | None = None) -> Report:
    """Summary with the verdict, the table, the figures and every design point."""
    d = result.design
    top = d.top
    rep = Report("spinid screen-mechanisms: which mechanisms make tracking depend on spin",
                 command=command, seeds={"morris": d.seed})
    stable = int(result.points["stable"].sum())
    rep.summary(result.verdict() + ".", {
        "design": f"Morris, r = {d.trajectories}, {d.levels} levels, {len(d.mechanisms)} "
                  f"mechanisms: {len(result.points)} profiles",
        "alphas": ", ".join(f"{a:g}" for a in d.alphas),
        "speeds": ", ".join(f"{v:g}" for v in d.speeds_mps) + " m/s",
        "stable profiles": f"{stable} of {len(result.points)}",
        "wall time": f"{result.elapsed_s:.0f} s ({result.n_runs} closed-loop runs)"})
    if d.base.source:
        rep.inputs([d.base.source])
    rep.section("Method", "Each profile is flown at every alpha with the sweep's runs and "
                "seeds (a 20 s hover, spin rate by the spin-rate estimator; a lemniscate per "
                "speed). Level: ln of each quantity averaged over the alphas; spin slope: the "
                "least-squares slope of ln e_RMSE against ln of the hover rate over the "
                "alphas. mu* (mean absolute elementary effect), mu (signed) and sigma "
                "(interactions) are per whole physical range (SALib Morris, trajectories "
                "with every point stable). A stability loss is a step of that mechanism "
                "that took a stable profile unstable (or back): the value on the unstable "
                "side is listed. Fixed besides the factors: "
                + ", ".join(f"{k} = {v}" for k, v in d.settings.items()) + ".")
    rep.section("Mechanisms")
    rep.table(result.table, caption="Per mechanism: level effects (mu*), signed e_RMSE and "
              "hover-rate effects (mu), spin-slope effect and stability losses.",
              float_fmt="{:.3g}")
    rep.table(_bounds_table(d), caption="Physical bounds and their sources (the registry).")
    t = result.table
    rep.figure(morris_plane(t.index, t[f"mu* ln e{top}"], t[f"sigma ln e{top}"],
                            f"mu* of ln e_RMSE_{top} over the physical range [-]",
                            f"sigma of ln e_RMSE_{top} [-]"),
               caption=f"Morris plane of ln e_RMSE at {top} m/s.",
               alt="mu star against sigma per mechanism")
    need = result.measured["slope"] - result.base_point.get(f"slope_e_rmse_{top}_m", np.nan)
    rep.figure(signed_effects(t.index, t[f"mu slope{top}"], t[f"conf mu* slope{top}"],
                              f"mu of d ln e_RMSE_{top} / d ln Omega_z over the physical "
                              "range [-]", need,
                              f"slope change the measured table needs ({need:.2f})"),
               caption="Signed effect of each mechanism on the spin slope, with the 95 % "
               "bootstrap half-width of mu*.", alt="spin slope effect per mechanism")
    rep.section("Design points", "Every profile's factors and outputs (NaN: unstable).")
    rep.table(result.points, float_fmt="{:.4g}")
    return rep


def _bounds_table(design) -> pd.DataFrame:
    return pd.DataFrame([{"mechanism": n, "side": mech.REGISTRY[n].side,
                          "bounds": f"[{mech.REGISTRY[n].bounds[0]:g}, "
                                    f"{mech.REGISTRY[n].bounds[1]:g}] {mech.REGISTRY[n].unit}",
                          "scales with": mech.REGISTRY[n].omega_scaling,
                          "source": mech.REGISTRY[n].source}
                         for n in design.mechanisms]).set_index("mechanism")
