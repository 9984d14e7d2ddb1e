"""HTML reports of ``spinid fit logs --report`` and ``spinid validate held-out --report``.

Fit report: coefficients with intervals, identifiability, fit residuals over time, predicted
vs measured accelerations per axis, the spin-rate window on Omega_z(t), the spectra and their
peaks (:mod:`spinid.validate.spectra`). Validation report: the held-out RMSE tables (paper
Table III layout) and the prediction plots. Every time series is an interactive figure
(:mod:`spinid.report.interactive`: linked time axes, pan/zoom, hover) with its Matplotlib
figure as the print fallback.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from spinid.errors import LogError
from spinid.logs import schema as S
from spinid.report import Report, interactive, plots
from spinid.report.decimate import keep_rows
from spinid.report.spectra import spectra_section
from spinid.report.style import MEASURED_COLOR, PALETTE
from spinid.validate import held_out
from spinid.validate.heldout import TIER_LABELS
from spinid.validate.spectra import FlightSpectra, fit_log_spectra


def _plot_series(t: np.ndarray, *series: np.ndarray) -> tuple[np.ndarray, ...]:
    """For plots: concatenated logs laid end to end in time, and a NaN row at every gap
    (left-out samples, segment or log boundaries) so lines are not drawn across it."""
    t = np.asarray(t, dtype=float).copy()
    step = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    for j in np.flatnonzero(np.diff(t) < 0) + 1:
        t[j:] += t[j - 1] - t[j] + step
    gaps = np.flatnonzero(np.diff(t) > 1.5 * step) + 1
    out = [np.insert(t, gaps, np.nan)]
    for s in series:
        s = np.asarray(s, dtype=float)
        out.append(np.insert(s, gaps, np.nan, axis=0))
    return tuple(out)


def _coefficient_rows(rep):
    rows = []
    for name, g in rep.groups.items():
        if not g.identified:
            rows.append({"group": name, "entry": "-", "value": np.nan, "stderr": np.nan,
                         "ci95 low": np.nan, "ci95 high": np.nan})
            continue
        val = np.atleast_2d(g.value)
        for idx in np.ndindex(val.shape):
            if name == "D_over_m" and rep.options.drag_structure == "diagonal" \
                    and idx[0] != idx[1]:
                continue
            pick = idx if np.ndim(g.value) == 2 else idx[1:]
            rows.append({"group": name, "entry": str(list(pick)),
                         "value": float(np.asarray(g.value)[pick]),
                         "stderr": float(np.asarray(g.stderr)[pick]),
                         "ci95 low": float(np.asarray(g.ci95_low)[pick]),
                         "ci95 high": float(np.asarray(g.ci95_high)[pick])})
    return pd.DataFrame(rows)


def _aero_model_section(doc: Report, est) -> None:
    """Selected regressor-library terms with values, the rest with the reason, and the
    cross-validation that chose the sparsity threshold."""
    cv = est.cv_
    doc.section(f"Regressor library: {est.library.name}",
                "Terms of the force/torque residual model (eqs. 9-10) selected by held-out "
                "error" + (f" ({cv.method}; STLSQ threshold {cv.threshold:.3g} on unit-RMS "
                           "columns)" if cv else "") + "; separability = 1/sqrt(VIF). "
                + (est.fit_.uncertainty if est.fit_ is not None else ""))
    doc.table(pd.DataFrame([{"term": t.name, "selected": t.selected,
                             "value": np.nan if t.value is None else t.value,
                             "stderr": np.nan if t.stderr is None else t.stderr,
                             "unit": t.unit, "separability": t.separability,
                             "reason": t.reason or "", "models": t.description}
                            for t in est.terms_]), caption="Library terms")
    if cv is not None:
        doc.table(pd.DataFrame({"threshold": cv.thresholds, "held-out RMSE": cv.rmse}),
                  caption="Cross-validated error per threshold (rows scaled by their RMS)")
        doc.table(pd.DataFrame([{"held out": k, "selected": ", ".join(v)} for k, v in cv.folds]),
                  caption="Terms selected per fold at the chosen threshold")


def _residual_panels(t: np.ndarray, residuals: dict[str, np.ndarray], ylabel: str):
    return [interactive.Panel(name, ylabel, [
        interactive.Line(f"{a} (RMS {plots.rms(r[:, j]):.3g})", t, r[:, j],
                         color=PALETTE[j]) for j, a in enumerate("xyz")],
        hlines=[(0.0, "zero")]) for name, r in residuals.items()]


def fit_report(rep, tables, paths: list[Path], path: Path,
               spectra: list[FlightSpectra] | None = None) -> None:

    doc = Report(f"spinid fit logs: {rep.airframe.name}", seeds={"bootstrap": rep.options.seed})
    ident = [k for k, g in rep.groups.items() if g.identified]
    doc.summary(
        f"Identified {', '.join(ident) or 'nothing'} from {len(rep.logs)} log(s). "
        + "; ".join(f"{k}: {g.reason}" for k, g in rep.groups.items() if not g.identified),
        {"samples": f"{rep.selection.n_selected:,}",
         "uncertainty": rep.uncertainty().split(" (")[0],     # full text under Coefficients
         "spin": (f"{rep.spin.omega_z_mean_radps:.3f} rad/s, T_s {rep.spin.T_s_s:.3f} s"
                  if rep.spin else "not determined")})
    doc.inputs(paths)
    doc.section("Coefficients", "D/m of eq. (9); c, A_v, B_omega of eqs. (8), (10); "
                "standard errors and 95 % intervals: " + rep.uncertainty() + ".")
    doc.table(_coefficient_rows(rep), caption="Fitted coefficients")
    diag = [{"group": d.name, "excitation": d.excitation, "threshold": d.threshold,
             "unit": d.unit, "lambda_min": d.lambda_min, "condition": d.condition_number,
             "identifiable": d.identifiable, "reason": d.reason or ""}
            for g in rep.groups.values() for d in g.diagnostics]
    _allocation_section(doc, rep)
    doc.section("Fit quality", "R^2 of each row of eq. (9) (drag, m/s^2) and eq. (10) "
                "(rotational residual, N m) on the selected samples; pooled: "
                + ", ".join(f"{k} {v:.3f}" for k, v in rep.scores.items()) + ".")
    doc.table(pd.DataFrame([{"equation": k, "row": a, "R^2": v}
                            for k, r in rep.scores_rows.items() for a, v in r.items()]),
              caption="R^2 per row")
    doc.section("Notes and warnings", "What the fit did with these logs (time alignment, "
                "input, omitted terms) and every failed check.")
    doc.table(pd.DataFrame([{"kind": "warning", "text": w} for w in rep.warnings]
                           + [{"kind": "note", "text": n} for n in rep.notes]),
              caption="Warnings (failed checks) first, then notes")
    doc.section("Identifiability", "Excitation = sqrt of the smallest eigenvalue of each "
                "group's conditional information matrix per sample.")
    doc.table(pd.DataFrame(diag), caption="Per-group information")
    if rep.aero_model is not None:
        _aero_model_section(doc, rep.aero_model)
    data, sel = rep.data, rep.selection.mask      # evaluated (differentiated) whole, then cut
    drag, resid = rep.drag_estimator, rep.residual_estimator
    r_d = (drag.target(data) - drag.predict(data) if rep.drag.identified
           else np.full((data.n, 3), np.nan))
    t, r_d, r_w = _plot_series(data.t[sel], r_d[sel],
                               (resid.target(data) - resid.predict(data))[sel])
    doc.section("Fit residuals", "The selected samples of every log laid end to end in "
                "time (gaps where samples were left out).")
    groups = [("eta_D - (D/m) v_B (eq. 9)", r_d, "[m/s²]",
               "Translational residual after the drag fit")] if rep.drag.identified else []
    groups.append(("eta_omega - tau_aero (eq. 10)", r_w, "[N m]",
                   "Rotational residual after the residual fit"))
    layout, note = interactive.time_panels(
        [p for name, r, unit, _ in groups for p in _residual_panels(t, {name: r}, unit)])
    doc.interactive(layout, caption=" and ".join(c for *_, c in groups) + ". " + note,
                    fallback=plots.residuals_over_time(      # full data: its legends' RMS
                        t, {name: r for name, r, _, _ in groups}, ylabel="residual"))
    applied = rep.time_alignment.offset_s if rep.time_alignment.applied else "off"
    try:
        fitted = held_out(tables, rep.airframe.with_aero(rep.aero()), rep.allocation,
                          time_offset=applied,
                          aero_model=None if rep.aero_model is None else rep.aero_model.model())
    except LogError as exc:
        doc.section("Predicted vs measured (in-sample)", f"Not available: {exc}")
    else:
        _prediction_figures(doc, fitted, "in-sample")
    if rep.spin is not None:
        k = rep.logs.index(rep.spin_log)
        tab = tables[k]
        doc.section("Spin rate", f"Steady-hover window of {rep.spin_log}.")
        _spin_figure(doc, tab[S.TIME].to_numpy(), tab[S.ANGULAR_RATE[2]].to_numpy(), rep.spin)
    spectra_section(doc, fit_log_spectra(rep, tables) if spectra is None else spectra,
                    figures_for=[str(rep.spin_log)] if rep.spin is not None else None)
    doc.write(path)


def _spin_figure(doc: Report, t: np.ndarray, omega_z: np.ndarray, spin) -> None:
    """Omega_z(t) with the steady window and its mean, interactive over the static figure."""
    layout, note = interactive.time_panels([interactive.spin_panel(
        t, omega_z, spin.window, spin.omega_z_mean_radps, spin.omega_z_std_radps)], height=280)
    k = keep_rows(omega_z)                  # the print figure: the same envelope, fewer points
    doc.interactive(layout, caption="Omega_z(t) and the averaging window. " + note,
                    fallback=plots.spin_window(t[k], omega_z[k], spin.window,
                                               spin.omega_z_mean_radps, spin.omega_z_std_radps))


def _allocation_section(doc, rep) -> None:
    """Where the allocation comes from, its coefficients and its matrix M (eq. 1)."""
    doc.section("Allocation", rep.allocation_text() + ".")
    a = rep.allocation
    M = pd.DataFrame(a.matrix, index=["F", "tau_x", "tau_y", "tau_z"],
                     columns=[f"rotor {i + 1}" for i in range(a.matrix.shape[1])])
    doc.table(M, caption="Allocation matrix M: rotor thrusts [N] -> [F, tau] (eq. 1); spin "
              f"directions {a.spin_directions.astype(int).tolist()}")
    c = a.command
    if c is not None:
        rows = [("f_max [N]", c.max_thrust_n, c.max_thrust_stderr_n),
                ("curve factor a", c.curve_factor, c.curve_factor_stderr),
                ("tau_m [s]", c.motor_time_constant_s, c.motor_time_constant_stderr_s),
                ("R^2 vertical balance", c.r2, None),
                ("dynamic / hover gain", c.dynamic_gain_ratio, None)]
        doc.table(pd.DataFrame([{"coefficient": k, "value": v,
                                 "stderr": np.nan if e is None else e} for k, v, e in rows]),
                  caption=f"Thrust from motor commands ({c.signal}): f = f_max ((1 - a) u + "
                          f"a u^2) with the lag of eq. (11); a: {c.curve_source}")


def _prediction_figures(doc, res, label: str) -> None:

    doc.section(f"Predicted vs measured ({label})",
                f"Model input: {res.input_source}; omega_dot label: {res.label_source}.")
    # a_B: the residual tier equals the drag tier; omega_dot: the drag tier equals rigid body
    for key, skip, units, sym, caption in (
            ("a_B", "drag_residual", "m/s²", "a_B", "Body-frame translational acceleration"),
            ("omega_dot", "drag", "rad/s²", r"\dot\omega", "Angular acceleration")):
        tiers = [k for k in res.predicted[key] if k != skip]
        t, meas, *pred = _plot_series(res.t, res.measured[key],
                                      *[res.predicted[key][k] for k in tiers])
        panels = [interactive.Panel(f"{key} {axis}", f"{key} {axis} [{units}]", [
            interactive.Line("measured", t, meas[:, j], color=MEASURED_COLOR, alpha=0.5,
                             width=1.0),
            *(interactive.Line(f"{TIER_LABELS[k]} (RMSE {plots.rms(p[:, j] - meas[:, j]):.3g})",
                               t, p[:, j], color=PALETTE[i]) for i, (k, p) in
              enumerate(zip(tiers, pred, strict=True)))]) for j, axis in enumerate("xyz")]
        # at 500 Hz the full record is a band: open on the busiest stretch, reset shows all
        z = _busiest_window(t, meas, ZOOM_S)
        initial = None if z is None else (float(np.nanmin(t[z])), float(np.nanmax(t[z])))
        layout, note = interactive.time_panels(panels, initial=initial)
        opened = "" if initial is None else (
            f" Opens on the {ZOOM_S:g} s with the largest measured RMS "
            f"(t = {initial[0]:.1f}-{initial[1]:.1f} s); reset shows the whole record.")
        doc.interactive(layout, caption=f"{caption}: measured and predicted per axis.{opened} "
                        + note, fallback=plots.predicted_vs_measured(
                            t, meas, {TIER_LABELS[k]: p for k, p in zip(tiers, pred,
                                                                        strict=True)},
                            units=units, quantity=sym))


#: length of the predicted-vs-measured close-up shown first [s]
ZOOM_S = 3.0


def _busiest_window(t: np.ndarray, y: np.ndarray, length_s: float) -> slice | None:
    """Slice of ``t`` spanning ``length_s`` with the largest mean ``|y|^2`` (NaN rows count
    as zero); ``None`` when the record is not much longer than the window."""
    ok = np.isfinite(t)
    if ok.sum() < 3 or np.nanmax(t) - np.nanmin(t) < 2 * length_s:
        return None
    step = float(np.nanmedian(np.diff(t)))
    n = max(int(round(length_s / step)), 2)
    power = np.nan_to_num(np.sum(np.asarray(y, dtype=float) ** 2, axis=1))
    csum = np.concatenate([[0.0], np.cumsum(power)])
    start = int(np.argmax(csum[n:] - csum[:-n]))
    return slice(start, start + n)


def heldout_report(res, paths: list[Path], params: Path, path: Path) -> None:

    doc = Report("spinid validate held-out")
    v = {q: {k: r["vector"] for k, r in getattr(res, q).items()} for q in
         ("translational", "angular")}
    doc.summary(f"Held-out prediction on {len(res.logs)} log(s), {res.n_samples:,} samples. "
                f"Model input: {res.input_source}.",
                {"a_B vector RMSE rigid -> drag": f"{v['translational']['rigid_body']:.3g} -> "
                 f"{v['translational']['drag']:.3g} m/s²",
                 "omega_dot vector RMSE rigid -> full": f"{v['angular']['rigid_body']:.3g} -> "
                 f"{v['angular']['drag_residual']:.3g} rad/s²"})
    doc.inputs([*paths, params])
    doc.section("RMSE table", "Per-axis RMSE and pooled vector RMSE (root mean square of the "
                "Euclidean error norm over all samples).")
    frame = res.to_frame()
    for q in ("translational", "angular"):
        table = frame[frame["quantity"] == q].drop(columns="quantity")
        table["model"] = table["model"].map(lambda k: TIER_LABELS.get(k, k))
        doc.table(table.set_index("model"),
                  caption=f"{q} acceleration RMSE", highlight_min=["vector"])
    _prediction_figures(doc, res, "held-out")
    doc.write(path)
