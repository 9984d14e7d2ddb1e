"""Real data (issue 15): the rotor-aero library on the NeuroBEM segments (skips without them).

Fit on the two fast segments, validate on the slow one, with the airframe file the package
ships for this vehicle (geometry sources in its comments) and ``--allocation full``. Measured
when written (``benchmarks/neurobem_loso.py`` has all three folds): force vector RMSE 0.250 N
against the paper model's 0.384 N, torque 0.0062 against 0.0053 N m. The test asserts what
the library must do on any machine - its tier exists, beats the rigid body on both
quantities, and its force error on this fold stays below the paper model's - not the figures.
"""

from __future__ import annotations

import numpy as np
import pytest

from spinid.identify import FitOptions, fit_logs
from spinid.logs import read_log
from spinid.model.airframe import PROTOTYPE_DIR, load_airframe
from spinid.validate import held_out

AIRFRAME = PROTOTYPE_DIR / "neurobem_quadrotor.toml"
TRAIN = ("merged_20210223172724seg2.csv", "merged_20210218171908seg2.csv")
HELD_OUT = "merged_20210223104803seg2.csv"


@pytest.mark.slow
def test_rotor_aero_tier_on_the_slow_neurobem_segment(shared_data):
    folder = shared_data / "neurobem"
    if not (folder / HELD_OUT).is_file():
        pytest.skip(f"{folder} lacks the NeuroBEM segments")
    af = load_airframe(AIRFRAME)
    rep = fit_logs([read_log(folder / n) for n in TRAIN], af,
                   FitOptions(regressors="rotor-aero", allocation="full"))
    est = rep.aero_model
    assert est.cv_.method == "leave-one-log-out over 2 logs"
    names = {t.name for t in est.selected()}
    assert {"k_d", "c_b"} <= names, names              # rotor drag and body drag carry data
    res = held_out([read_log(folder / HELD_OUT)], af.with_aero(rep.aero()), rep.allocation,
                   aero_model=est.model())
    assert res.tiers[-1] == "regressors"

    def rmse(q, tier, scale):
        e = (res.predicted[q][tier] - res.measured[q]) * scale
        return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))

    J = np.diag(af.inertia_kg_m2)
    for q, scale in (("a_B", af.mass_kg), ("omega_dot", J)):
        assert rmse(q, "regressors", scale) < rmse(q, "rigid_body", scale)
    assert rmse("a_B", "regressors", af.mass_kg) < rmse("a_B", "drag_residual", af.mass_kg)
