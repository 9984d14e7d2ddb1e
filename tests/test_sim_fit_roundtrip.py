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

#: recovery tolerance in units of each estimate's own standard error. The stated intervals
#: under-cover slightly (0.89 for a nominal 0.95 over 8 seeds, test_identify_timing), i.e. the
#: true scatter is ~1.2 stderr, so 4.5 stderr is ~3.7 true sigma: the 17 entries checked here
#: all pass with probability > 99.5 % for any draw, not only this machine's.
K_SIGMA = 4.5


def _within(estimate, truth, k=K_SIGMA):
    z = (np.asarray(estimate.value) - truth) / np.asarray(estimate.stderr)
    return np.abs(z) <= k, z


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
    ok, z = _within(drag, a.drag_over_mass)
    assert np.all(np.diag(ok)), np.diag(z)
    np.testing.assert_allclose(np.diag(drag.value), np.diag(a.drag_over_mass), rtol=0.05)

    res = report.residual
    # roll and pitch rows: the identified prototype-II coefficients the truth flies with
    for key, want in (("c", a.residual_bias), ("A_v", a.residual_velocity),
                      ("B_omega", a.residual_rate)):
        ok, z = _within(res[key], want)
        assert np.all(ok[:2]), (key, z[:2])
    # yaw row: the calibrated damping law (linear, D = b omega_z), not the paper's row:
    # c_z = 0, A_v[z, :] = 0, B_omega[z, z] = b
    b = calibrated_yaw_law().law.b_n_m_s
    yaw = {"c": (res["c"], 0.0), "A_v": (res["A_v"], np.zeros(3))}
    for key, (est, want) in yaw.items():
        ok, z = _within(est, np.broadcast_to(want, np.shape(est.value)))
        assert np.all(ok[2]), (key, z[2])
    z_b = (res["B_omega"].value[2, 2] - b) / res["B_omega"].stderr[2, 2]
    assert abs(z_b) <= K_SIGMA, z_b
    assert res["B_omega"].value[2, 2] == pytest.approx(b, rel=0.1)
