"""Aggregate run outcomes into the prototype-selection table (paper Table II layout).

One row per (task, alpha): ``lemniscate`` for every swept alpha, ``gates`` for the selected
one. Columns follow the paper's reference file: ``tau_n`` (eq. 3, normalised), the hover
spin rate ``omega_z_mean_radps`` +- ``omega_z_std_radps`` measured by the spin-rate estimator,
``T_s_s = 2 pi / |Omega_z|``, ``df_rms_<v>_n`` and ``u95_<v>`` at the criterion (highest)
speed ``v``, and ``e_rmse_<v>_m`` at every reference speed. With several seeds the flight
metrics are seed means and the spin statistics are pooled over the hover windows
(``sigma^2 = mean(sigma_i^2) + var(mean_i)``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from spinid.design.grid import speed_label
from spinid.design.plan import GATES, HOVER, LEMNISCATE, RunKey, RunOutcome, SweepPlan
from spinid.model.allocation import normalized_residual_torque


def criterion_label(plan: SweepPlan) -> str:
    """Label of the speed at which df_RMS and U95 are reported: the highest one (paper: 5)."""
    return speed_label(max(plan.speeds_mps))


def spin_statistics(outcomes: Mapping[RunKey, RunOutcome], alpha: float) -> dict[str, float]:
    """Pooled hover spin rate at one alpha over its seed indices."""
    spins = [o.spin for k, o in outcomes.items() if k.task == HOVER and k.alpha == alpha]
    if not spins:
        raise KeyError(f"no hover outcome at alpha {alpha:g}")
    means = np.array([s["omega_z_mean_radps"] for s in spins])
    stds = np.array([s["omega_z_std_radps"] for s in spins])
    mean = float(means.mean())
    std = float(np.sqrt(np.mean(stds ** 2) + means.var()))
    return {"omega_z_mean_radps": mean, "omega_z_std_radps": std,
            "T_s_s": float(2.0 * np.pi / abs(mean))}


def _flight_metrics(outcomes: Mapping[RunKey, RunOutcome], task: str, alpha: float,
                    plan: SweepPlan) -> dict[str, float] | None:
    top = max(plan.speeds_mps)
    out: dict[str, float] = {}
    for v in plan.speeds_mps:
        runs = [o.metrics for k, o in outcomes.items()
                if k.task == task and k.alpha == alpha and k.speed_mps == v]
        if not runs:
            return None
        lbl = speed_label(v)
        out[f"e_rmse_{lbl}_m"] = float(np.mean([m["e_rmse_m"] for m in runs]))
        if v == top:
            out[f"df_rms_{lbl}_n"] = float(np.mean([m["df_rms_n"] for m in runs]))
            out[f"u95_{lbl}"] = float(np.mean([m["u95"] for m in runs]))
    return out


def sweep_table(outcomes: Mapping[RunKey, RunOutcome], plan: SweepPlan,
                extra: Mapping[float, Mapping[str, float]] | None = None) -> pd.DataFrame:
    """The sweep table from the outcomes of a plan's runs.

    Parameters
    ----------
    outcomes : mapping of RunKey to RunOutcome
        Survey runs (hover + lemniscate), optionally the gate runs.
    plan : SweepPlan
    extra : mapping of alpha to dict, optional
        Further per-alpha columns (spin-model prediction, perception figures), appended.
    """
    top = criterion_label(plan)
    order = (["task", "alpha", "tau_n", "omega_z_mean_radps", "omega_z_std_radps", "T_s_s",
              f"df_rms_{top}_n", f"u95_{top}"]
             + [f"e_rmse_{speed_label(v)}_m" for v in plan.speeds_mps])
    rows = []
    for task in (LEMNISCATE, GATES):
        for a in plan.alphas:
            flight = _flight_metrics(outcomes, task, a, plan)
            if flight is None:
                continue
            row = {"task": task, "alpha": a,
                   "tau_n": normalized_residual_torque(plan.airframe(a)),
                   **spin_statistics(outcomes, a), **flight}
            row.update(extra.get(a, {}) if extra else {})
            rows.append(row)
    df = pd.DataFrame(rows)
    return df[order + [c for c in df.columns if c not in order]]


def table_json(table: pd.DataFrame, plan: SweepPlan) -> list[dict]:
    """Rows in the CLI's ``--json`` layout (``e_rmse`` keyed by speed label)."""
    top = criterion_label(plan)
    speeds = [speed_label(v) for v in plan.speeds_mps]
    base = {"task", "alpha", "tau_n", "omega_z_mean_radps", "omega_z_std_radps", "T_s_s",
            f"df_rms_{top}_n", f"u95_{top}", *(f"e_rmse_{s}_m" for s in speeds)}
    out = []
    for _, r in table.iterrows():
        row = {"task": r["task"], "alpha": float(r["alpha"]), "tau_n": float(r["tau_n"]),
               "omega_z_mean": float(r["omega_z_mean_radps"]),
               "omega_z_std": float(r["omega_z_std_radps"]), "T_s": float(r["T_s_s"]),
               f"df_rms_{top}": float(r[f"df_rms_{top}_n"]), f"u95_{top}": float(r[f"u95_{top}"]),
               "e_rmse": {s: float(r[f"e_rmse_{s}_m"]) for s in speeds}}
        row.update({c: float(r[c]) for c in table.columns if c not in base})
        out.append(row)
    return out
