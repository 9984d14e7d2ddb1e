"""Leave-one-segment-out on the shared NeuroBEM segments: the paper's lumped model against a
regressor library (issue 15). Not a speed benchmark (``make bench`` does not run it).

    .venv/bin/python benchmarks/neurobem_loso.py [--regressors rotor-aero|FILE.toml]

For every segment: ``spinid fit logs`` on the other two (airframe
``spinid/data/airframes/neurobem_quadrotor.toml``, ``--allocation full``: k_t and the moment
map identified), then
``spinid validate held-out`` on it. Prints, per fold and pooled over the three held-out
segments, the force vector RMSE ``m |a_B error|`` [N] and torque vector RMSE
``|J omega_dot error|`` [N m] of every tier, the library/paper ratios, and the terms the
library selected per fold (with the inner leave-one-log-out folds' selections). NeuroBEM's own
Table II (test set: 10 % of 96 flights, not these segments) for comparison: Fit (quadratic)
1.486 N / 0.087 N m, BEM 0.982 / 0.074, PolyFit 0.606 / 0.022, BEM+NN 0.335 / 0.012.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "neurobem"
SEGMENTS = ("merged_20210223172724seg2.csv", "merged_20210218171908seg2.csv",
            "merged_20210223104803seg2.csv")
AIRFRAME = ROOT / "spinid" / "data" / "airframes" / "neurobem_quadrotor.toml"


def wrench_errors(res, af, tier):
    """Force [N] and torque [N m] errors ``(n, 3)`` of one tier."""
    ea = res.predicted["a_B"][tier] - res.measured["a_B"]
    ew = res.predicted["omega_dot"][tier] - res.measured["omega_dot"]
    return af.mass_kg * ea, ew @ af.inertia_kg_m2.T


def vector_rmse(e):
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regressors", default="rotor-aero")
    args = ap.parse_args()
    if not all((DATA / s).is_file() for s in SEGMENTS):
        print(f"skipped: {DATA} lacks the NeuroBEM segments")
        return 0
    from spinid.identify import FitOptions, fit_logs
    from spinid.logs import read_log
    from spinid.model.airframe import load_airframe
    from spinid.validate import held_out

    af = load_airframe(AIRFRAME)
    tables = [read_log(DATA / s) for s in SEGMENTS]
    pooled: dict[str, list] = {}
    print(f"regressors: {args.regressors}; airframe {AIRFRAME.name}")
    print(f"{'held out':<32}{'tier':<16}{'force N':>9}{'torque Nm':>11}")
    for k, name in enumerate(SEGMENTS):
        train = [t for j, t in enumerate(tables) if j != k]
        rep = fit_logs(train, af, FitOptions(regressors=args.regressors, allocation="full"))
        res = held_out([tables[k]], af.with_aero(rep.aero()), rep.allocation,
                       aero_model=rep.aero_model.model())
        row = {}
        for tier in res.tiers:
            ef, et = wrench_errors(res, af, tier)
            pooled.setdefault(tier, []).append((ef, et))
            row[tier] = (vector_rmse(ef), vector_rmse(et))
            print(f"{name:<32}{tier:<16}{row[tier][0]:>9.3f}{row[tier][1]:>11.4f}")
        lib, paper = row["regressors"], row["drag_residual"]
        print(f"{'':<32}{'ratio lib/paper':<16}{lib[0] / paper[0]:>9.2f}{lib[1] / paper[1]:>11.2f}")
        est = rep.aero_model
        print(f"  selected ({est.cv_.method}, threshold {est.cv_.threshold:.3g}): "
              + ", ".join(f"{t.name}={t.value:.3g}" for t in est.selected()))
        for held, sel in est.cv_.folds:
            print(f"    inner fold holding out {Path(held).name}: {', '.join(sel)}")
        left = [t for t in est.terms_ if t.reason and t.reason.startswith("not identifiable")]
        for t in left:
            print(f"    {t.name}: {t.reason}")
    print("pooled over the three held-out segments")
    out = {}
    for tier, parts in pooled.items():
        ef = np.concatenate([p[0] for p in parts])
        et = np.concatenate([p[1] for p in parts])
        out[tier] = (vector_rmse(ef), vector_rmse(et))
        print(f"{'all':<32}{tier:<16}{out[tier][0]:>9.3f}{out[tier][1]:>11.4f}")
    lib, paper = out["regressors"], out["drag_residual"]
    print(f"{'all':<32}{'ratio lib/paper':<16}{lib[0] / paper[0]:>9.2f}{lib[1] / paper[1]:>11.2f}"
          "   (targets: force <= 0.60, torque <= 0.80)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
