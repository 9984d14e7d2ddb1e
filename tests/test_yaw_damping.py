import numpy as np
import pytest

from spinid.errors import SpinidError
from spinid.model.airframe import load_airframe
from spinid.model.allocation import residual_yaw_torque
from spinid.model.yaw_damping import (
    KINDS,
    YawDampingLaw,
    calibrated_yaw_law,
    calibration_pairs,
    compare_laws,
    fit_yaw_damping,
    leave_one_out,
    load_calibration_table,
)

TRUE_LAWS = {
    "linear": YawDampingLaw("linear", b_n_m_s=4e-3),
    "affine": YawDampingLaw("affine", a_n_m=5e-3, b_n_m_s=3e-3),
    "quadratic": YawDampingLaw("quadratic", k=4e-4, n=2.0),
    "power": YawDampingLaw("power", k=1.5e-3, n=1.4),
}


@pytest.mark.parametrize("kind", KINDS)
def test_fit_recovers_law_from_noisy_spin_rates(kind):
    # simulate-and-recover: 12 hover spins at torques 10..50 mN m, rates with 1 % noise
    law = TRUE_LAWS[kind]
    rng = np.random.default_rng(1)
    tau = np.linspace(0.010, 0.050, 12)
    omega = law.steady_rate(tau) * (1 + 0.01 * rng.standard_normal(tau.size))
    fit = fit_yaw_damping(tau, omega, kind)
    assert fit.kind == kind
    grid = np.linspace(3.0, 12.0, 10)
    # the fitted law predicts the torque to within 3 % over the calibrated range
    np.testing.assert_allclose(fit.torque(grid), law.torque(grid), rtol=0.03)


def test_torque_is_odd_opposes_spin_and_inverts():
    law = YawDampingLaw("affine", a_n_m=2e-3, b_n_m_s=3e-3)
    w = np.array([-9.0, -1.0, 1.0, 9.0])
    t = law.torque(w)
    np.testing.assert_allclose(t, -law.torque(-w))
    assert np.all(np.sign(t) == np.sign(w))       # subtracted in eq. (7): always damps
    np.testing.assert_allclose(law.steady_rate(t), w, rtol=1e-10)
    assert law.steady_rate(1e-3) == 0.0           # below the Coulomb part: no spin
    assert law.torque(0.0) == 0.0


def test_leave_one_out_is_exact_for_noise_free_data():
    law = TRUE_LAWS["power"]
    tau = np.array([0.02, 0.03, 0.045, 0.05])
    omega = law.steady_rate(tau)
    np.testing.assert_allclose(leave_one_out(tau, omega, "power"), omega, rtol=1e-6)


def test_calibration_on_paper_rates_picks_the_law_with_smallest_loo_error():
    table = load_calibration_table()
    assert list(table["alpha"]) == [0.50, 0.65, 0.75]
    tau, omega = calibration_pairs(load_airframe("II"), table)
    # eq. (3): kappa m g (1 - alpha) / (1 + alpha)
    af = load_airframe("II")
    np.testing.assert_allclose(
        tau, [residual_yaw_torque(af.with_alpha(a)) for a in table["alpha"]], rtol=1e-12)
    cmp = calibrated_yaw_law()
    assert cmp.best_kind == min(cmp.loo_rmse_radps, key=cmp.loo_rmse_radps.get)
    assert cmp.best_kind == "linear"
    # held-out predictions of 11.03, 8.20, 4.69 rad/s stay within 1.4 rad/s
    np.testing.assert_allclose(cmp.loo_pred_radps["linear"], omega, atol=1.4)
    assert cmp.loo_rmse_radps["linear"] < cmp.loo_rmse_radps["affine"]
    # the fitted law predicts a spin decreasing in alpha, the measured trend
    rates = cmp.law.steady_rate(tau)
    assert np.all(np.diff(rates) < 0)


def test_compare_laws_reports_every_kind():
    cmp = compare_laws([0.02, 0.03, 0.04], [5.0, 7.4, 9.9])
    assert set(cmp.loo_rmse_radps) == set(KINDS)
    assert cmp.law.kind == cmp.best_kind


@pytest.mark.parametrize("tau, omega, kind, msg", [
    ([0.01], [3.0], "affine", "at least 2"),
    ([0.01, 0.02], [3.0, -4.0], "linear", "turn the way"),
    ([0.01, np.nan], [3.0, 4.0], "linear", "NaN"),
    ([0.01, 0.02], [3.0, 4.0], "cubic", "kind must be"),
])
def test_bad_fit_input_is_one_line_error(tau, omega, kind, msg):
    with pytest.raises(SpinidError, match=msg):
        fit_yaw_damping(tau, omega, kind)


def test_missing_calibration_table(tmp_path):
    with pytest.raises(SpinidError, match="no such file"):
        load_calibration_table(tmp_path / "absent.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("# comment\nprototype,alpha\nI,0.5\n")
    with pytest.raises(SpinidError, match="omega_z_mean_radps"):
        load_calibration_table(bad)
