"""End to end: simulated lemniscate logs -> ingester -> ``fit_logs`` recovers the truth aero."""

import numpy as np
import pytest

from spinid.identify.pipeline import fit_logs
from spinid.logs.ingest import read_log
from spinid.model.airframe import load_airframe
from spinid.model.yaw_damping import calibrated_yaw_law
from spinid.sim.logwriter import write_log
from spinid.sim.models import truth_airframe
from spinid.sim.runner import ScenarioSpec, run_scenario


@pytest.mark.slow
def test_fit_logs_recovers_truth_drag_and_residual_from_simulated_logs(tmp_path):
    truth = truth_airframe(load_airframe("II"))
    tables = []
    for speed in (2.0, 3.0, 4.0, 5.0):             # the paper identifies from 2-5 m/s flights
        path = tmp_path / f"lemniscate_{speed:g}.mcap"
        write_log(run_scenario(ScenarioSpec(truth, "lemniscate", speed, seed=int(speed))), path)
        tables.append(read_log(path))
    report = fit_logs(tables, truth)
    a = truth.aero

    drag = report.drag
    d_true = np.diag(a.drag_over_mass)
    np.testing.assert_allclose(np.diag(drag.value), d_true, rtol=0.05)
    assert np.all(np.diag(drag.ci95_low) <= d_true) and np.all(d_true <= np.diag(drag.ci95_high))

    res = report.residual
    # roll and pitch rows: the identified prototype-II coefficients the truth flies with
    np.testing.assert_allclose(res["c"].value[:2], a.residual_bias[:2], atol=3e-3)
    np.testing.assert_allclose(res["A_v"].value[:2], a.residual_velocity[:2], atol=1e-3)
    np.testing.assert_allclose(res["B_omega"].value[:2], a.residual_rate[:2], atol=1e-3)
    # yaw row: the calibrated damping law (linear, D = b omega_z), not the paper's row
    b = calibrated_yaw_law().law.b_n_m_s
    assert res["B_omega"].value[2, 2] == pytest.approx(b, rel=0.1)
    assert abs(res["c"].value[2]) < 3e-3
    np.testing.assert_allclose(res["A_v"].value[2], 0.0, atol=2e-4)
