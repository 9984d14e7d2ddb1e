"""The HTML report of an alpha sweep (``spinid sweep-alpha --report FILE.html``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from spinid.design.compare import PAPER_TABLE
from spinid.design.grid import speed_label
from spinid.design.plan import GATES, HOVER, LEMNISCATE
from spinid.design.spin_model import held_out_check
from spinid.design.sweep import SweepResult
from spinid.design.table import criterion_label
from spinid.model.yaw_damping import CALIBRATION_TABLE
from spinid.report import Report, interactive, plots


def _label(task: str, alpha: float) -> str:
    return f"{task} α={alpha:g}"


def _indexed(table: pd.DataFrame) -> pd.DataFrame:
    out = table.copy()
    out.index = pd.Index([_label(t, a) for t, a in zip(out["task"], out["alpha"], strict=True)],
                         name="run")
    return out.drop(columns=["task"])


#: at most this many alphas are drawn in the per-alpha plots (the table has them all)
MAX_PLOTTED = 5


def _plotted_alphas(alphas: tuple[float, ...], selected: float) -> list[float]:
    """Evenly spread alphas of the grid for the plots, always including the selected one."""
    if len(alphas) <= MAX_PLOTTED:
        return list(alphas)
    idx = np.unique(np.round(np.linspace(0, len(alphas) - 1, MAX_PLOTTED - 1)).astype(int))
    return sorted({alphas[i] for i in idx} | {selected})


def _traces(result: SweepResult, task: str, alpha: float, speed: float) -> list[dict]:
    return [o.trace for k, o in result.outcomes.items()
            if k.task == task and k.alpha == alpha and k.speed_mps == speed]


def sweep_report(result: SweepResult, command: list[str] | None = None) -> Report:
    """Assemble the sweep's :class:`spinid.report.Report` (summary, tables, plots, seeds)."""
    plan, sel, table = result.plan, result.selection, result.table
    top = criterion_label(plan)
    lem = table[table["task"] == LEMNISCATE]
    chosen = lem[lem["alpha"] == sel.alpha].iloc[0]
    rep = Report("spinid sweep-alpha: rear-arm parameter selection", command=command,
                 seeds={k.label(): o.seed for k, o in result.outcomes.items()})
    rep.summary(
        f"Swept alpha over {', '.join(f'{a:g}' for a in plan.alphas)} at "
        f"{', '.join(speed_label(v) for v in plan.speeds_mps)} m/s with {plan.n_seeds} "
        f"seed(s). **Selected alpha = {sel.alpha:g}.** {sel.reason}",
        {"selected alpha": f"{sel.alpha:g}", "T_s": f"{chosen['T_s_s']:.2f} s",
         f"e_RMSE at {top} m/s": f"{chosen[f'e_rmse_{top}_m']:.3f} m",
         f"U95 at {top} m/s": f"{chosen[f'u95_{top}']:.3f}",
         "uncertainty profile": result.uncertainty.name,
         "runs": f"{len(result.outcomes)} in {result.elapsed_s:.0f} s "
                 f"(efficiency {result.efficiency:.0%})"})
    inputs = [PAPER_TABLE, CALIBRATION_TABLE]
    if Path(plan.base.source).is_file():
        inputs.insert(0, Path(plan.base.source))
    if result.uncertainty.source is not None:
        inputs.append(Path(result.uncertainty.source))
    if plan.flown is not None:
        inputs.append(Path(plan.flown.path))
    rep.inputs(inputs)
    rep.summary("Truth aerodynamics: " + result.aero_statement() + ".")

    rep.section("Sweep table", "Simulated closed-loop runs in the layout of the paper's Table "
                "II. The hover spin rate is measured by the spin-rate estimator on a "
                f"{plan.spin_window_s:g} s steady window of each simulated hover; "
                "`omega_z_model_radps` is the spin-rate model's prediction; the perception "
                "columns are the swept-FoV figures at the measured spin rate.")
    e_cols = [f"e_rmse_{speed_label(v)}_m" for v in plan.speeds_mps]
    paper_cols = ["task", "alpha", "tau_n", "omega_z_mean_radps", "omega_z_std_radps", "T_s_s",
                  f"df_rms_{top}_n", f"u95_{top}", *e_cols, "omega_z_model_radps"]
    rep.table(_indexed(table[paper_cols]), caption="Sweep table (best values highlighted, "
              "selected row marked).", float_fmt="{:.3f}",
              highlight_min=[f"df_rms_{top}_n", f"u95_{top}", "T_s_s", *e_cols],
              highlight_rows=[_label(LEMNISCATE, sel.alpha)])

    u = result.uncertainty
    rep.section("Uncertainty profile", "Simulator imperfections applied to every run "
                "(spinid.sim.uncertainty): " + u.describe() + ". "
                + (f"Set by {u.provenance.get('method')} against "
                   f"{u.provenance.get('calibrated_against')}."
                   if u.provenance.get("targets") else
                   "The simulator's own stated settings, not fitted to the paper."
                   if u.is_default() else "Given by the user, with no calibration record."))
    fitted = u.provenance.get("simulated_at_best", {})
    if fitted:
        fit = pd.DataFrame([{"prototype": p, "quantity": q, "measured": m,
                             "simulated": fitted.get(p, {}).get(q, np.nan)}
                            for p, qs in u.provenance["targets"].items() for q, m in qs.items()])
        fit["ratio"] = fit["simulated"] / fit["measured"]
        rep.table(fit.set_index(["prototype", "quantity"]), caption="Calibration fit at the "
                  "optimum (in-sample for every calibration row).", float_fmt="{:.3f}")
    if u.provenance.get("leave_one_out"):
        from spinid.report.calibration import loo_table

        rep.table(loo_table(u.provenance["leave_one_out"]), caption="Leave-one-out, beside "
                  "the in-sample rows: each prototype predicted by the posterior of the "
                  "others, median [90 % interval] / measured (* = outside).")

    rep.section("Selection", sel.reason + " " + result.sensitivity())
    if result.study is not None:
        from spinid.report.intervals import interval_panels

        rep.text(result.uncertainty_line())
        quantities = [(f"e_rmse_{top}_m", f"e_RMSE {top} m/s [m]"), (f"u95_{top}", "U95"),
                      ("T_s_s", "T_s [s]")]
        rep.figure(interval_panels(plan.alphas, result.study.intervals(), quantities,
                                   result.selection_probability(),
                                   {q: lem[q].to_numpy() for q, _ in quantities},
                                   sel.alpha),
                   caption="Posterior-predictive median and 90 % interval of the true "
                   "quantities against alpha (crosses: the simulated table of the point "
                   "estimate) and the probability that the rule selects each alpha.")
    elif result.study_note:
        rep.text(f"Selection under uncertainty: not available ({result.study_note}).")
    labels = [f"α={a:g}" for a in lem["alpha"]]
    rep.interactive(interactive.scatter_labelled(
        lem["T_s_s"], lem[f"e_rmse_{top}_m"], labels, xlabel="T_s [s]",
        ylabel=f"e_RMSE at {top} m/s [m]", title="trade-off (shorter T_s: faster FoV refresh)",
        extra={"alpha": lem["alpha"], "Omega_z [rad/s]": lem["omega_z_mean_radps"],
               f"U95 at {top} m/s": lem[f"u95_{top}"],
               f"Delta f_RMS at {top} m/s [N]": lem[f"df_rms_{top}_n"]},
        selected=f"α={sel.alpha:g}"),
        caption=f"Self-rotation period vs lemniscate e_RMSE at {top} m/s; hover a point for "
                "its alpha's values.",
        fallback=plots.tradeoff(lem["T_s_s"], lem[f"e_rmse_{top}_m"], labels,
                                selected=f"α={sel.alpha:g}"))
    rep.interactive(interactive.lines_over(
        lem["alpha"], {f"{speed_label(v)} m/s": lem[f"e_rmse_{speed_label(v)}_m"]
                       for v in plan.speeds_mps}, xlabel="alpha", ylabel="e_RMSE [m]",
        title="lemniscate e_RMSE per reference speed"),
        caption="Tracking error against alpha, one line per speed; hover reads the values.")

    shown = _plotted_alphas(plan.alphas, sel.alpha)
    note = "" if len(shown) == len(plan.alphas) else f" ({len(shown)} of {len(plan.alphas)} alphas)"
    rep.section("Tracking")
    errors = {(f"α={k.alpha:g}", k.speed_mps): o.trace["error_m"]
              for k, o in result.outcomes.items() if k.task == LEMNISCATE and k.alpha in shown}
    rep.figure(plots.tracking_error_distributions(errors),
               caption=f"Lemniscate position-error distributions per speed and alpha{note}, "
               "over the simulator's metric window (after the speed ramp).")
    vmax = max(plan.speeds_mps)
    flown = {f"α={a:g}": tr[0]["pos_m"] for a in shown
             if (tr := _traces(result, LEMNISCATE, a, vmax))}
    ref_tr = _traces(result, LEMNISCATE, sel.alpha, vmax)[0]
    rep.interactive(interactive.top_view(np.asarray(ref_tr["ref_pos_m"]), flown,
                                         title=f"lemniscate at {vmax:g} m/s, top view"),
                    caption=f"Lemniscate at {vmax:g} m/s: reference vs flown{note} (seed 0).",
                    fallback=plots.trajectories(ref_tr["ref_pos_m"], flown, t=ref_tr["t_s"]))
    gate_tr = _traces(result, GATES, sel.alpha, vmax)
    if gate_tr:
        rep.figure(plots.trajectories(gate_tr[0]["ref_pos_m"],
                                      {f"α={sel.alpha:g}": gate_tr[0]["pos_m"]},
                                      t=gate_tr[0]["t_s"]),
                   caption=f"Gate task at {vmax:g} m/s for the selected alpha.")

    rep.section("Spin rate", "Steady spin rate against alpha: eq. (3) balanced by the "
                "identified yaw-damping law. Simulator truth: "
                + result.truth_spin_model.describe() + ". All measured rates: "
                + result.paper_spin_model.describe() + ". Simulated hovers: "
                + result.sim_spin_model.describe() + ".")
    hover = next(o for k, o in result.outcomes.items()
                 if k.task == HOVER and k.alpha == sel.alpha)
    spin_args = (hover.trace["t_s"], hover.trace["omega_z_radps"], hover.spin["window"],
                 hover.spin["omega_z_mean_radps"], hover.spin["omega_z_std_radps"])
    layout, _ = interactive.time_panels([interactive.spin_panel(*spin_args)], height=280)
    rep.interactive(layout, fallback=plots.spin_window(*spin_args),
                    caption=f"Simulated hover at α={sel.alpha:g} with the estimator's window.")
    rep.table(held_out_check(result.truth_spin_model), caption="Simulator truth law at every "
              "measured prototype (rows not used for its calibration are held out).",
              float_fmt="{:.3f}")
    for model in (result.paper_spin_model, result.sim_spin_model):
        rep.table(model.loo_table(), caption=f"Leave-one-out check, {model.source}.",
                  float_fmt="{:.4g}")

    rep.section("Perception", "Swept vertical envelope of the tilted LiDAR (eq. 4) and how "
                "often it is refreshed, at each alpha's simulated spin rate.")
    cols = ["alpha", "omega_z_mean_radps", "swept_vfov_deg", "s_fov", "refresh_period_s",
            "coverage_rate_sr_per_s", "t90_s"]
    rep.table(lem[cols].set_index("alpha"), caption="Perception figures per alpha.",
              float_fmt="{:.3f}", highlight_min=["refresh_period_s", "t90_s"],
              highlight_max=["coverage_rate_sr_per_s"])
    rep.figure(plots.fov_envelope({"native (not spinning)": (plan.base.lidar.lower_deg,
                                                             plan.base.lidar.upper_deg),
                                   "swept, self-rotating": (float(chosen["envelope_lower_deg"]),
                                                            float(chosen["envelope_upper_deg"]))}),
               caption="Native vs swept vertical field of view.")

    rep.section("Comparison with the paper", "The paper's Table II holds real-flight "
                "MEASUREMENTS; it is shown for comparison only and is never an input to the "
                "simulation. ratio = simulated / paper. " + result.calibration_statement())
    comp = result.comparison
    for (task, proto), rows in comp.groupby(["task", "prototype"], sort=False):
        rep.table(rows.set_index("quantity")[["paper", "simulated", "ratio", "basis"]],
                  caption=f"{task}, prototype {proto} (α={rows['alpha'].iloc[0]:g}): measured "
                  "vs simulated, and how each simulated value came about.", float_fmt="{:.3f}")

    rep.section("Runs", "Every simulated run with its derived seed (a function of task, "
                "alpha, speed and seed index only) and the simulator's metrics.")
    runs = pd.DataFrame([{"run": k.label(), "seed": o.seed,
                          **{m: o.metrics.get(m, np.nan) for m in ("e_rmse_m", "df_rms_n", "u95")},
                          **({"omega_z_mean_radps": o.spin["omega_z_mean_radps"]}
                             if o.spin else {})}
                         for k, o in result.outcomes.items()]).set_index("run")
    rep.table(runs, caption="Every simulated run with its derived seed.", float_fmt="{:.4g}")
    return rep
