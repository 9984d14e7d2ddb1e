"""Spin-rate model Omega_z(alpha): eq. (3) against the identified yaw-damping law."""

import numpy as np
import pytest

from spinid.design.spin_model import fit_spin_rate_model, spin_model_from_paper
from spinid.errors import DesignError
from spinid.model.airframe import load_airframe
from spinid.model.allocation import GRAVITY_MPS2
from spinid.model.yaw_damping import YawDampingLaw

BASE = load_airframe("II")


def rates_of(law: YawDampingLaw, alphas):
    k, mg = BASE.torque_coefficient_m, BASE.mass_kg * GRAVITY_MPS2
    return np.array([law.steady_rate(k * mg * (1 - a) / (1 + a)) for a in alphas])


@pytest.mark.parametrize("law", [YawDampingLaw("linear", b_n_m_s=4.0e-3),
                                 YawDampingLaw("quadratic", k=4.0e-4, n=2.0),
                                 YawDampingLaw("affine", a_n_m=5e-3, b_n_m_s=3e-3)])
def test_recovers_a_known_law_and_predicts_unseen_alphas(law):
    alphas = [0.45, 0.55, 0.65, 0.75, 0.85]
    rng = np.random.default_rng(3)
    measured = rates_of(law, alphas) * (1 + 0.002 * rng.standard_normal(len(alphas)))
    model = fit_spin_rate_model(BASE, alphas, measured, "synthetic", kind="auto")
    assert model.law.kind == law.kind
    unseen = [0.5, 0.6, 0.7, 0.8]
    np.testing.assert_allclose(model.predict(unseen), rates_of(law, unseen), rtol=0.01)
    assert model.loo_rmse_radps < 0.1          # 0.2 % noise on ~10 rad/s rates


def test_paper_calibration_decreasing_in_alpha_with_loo():
    model = spin_model_from_paper(BASE)
    grid = np.round(np.arange(0.40, 0.90 + 1e-9, 0.025), 10)
    pred = model.predict(grid)
    assert np.all(np.diff(pred) < 0) and np.all(pred > 0)
    table = model.loo_table()
    assert list(table["alpha"]) == [0.5, 0.65, 0.75]
    # the leave-one-out entry i is the law refitted without point i, evaluated at alpha_i
    keep = [1, 2]
    refit = fit_spin_rate_model(BASE, model.alphas[keep], model.omega_measured_radps[keep],
                                "two points", kind=model.law.kind)
    assert table["omega_z_loo_radps"][0] == pytest.approx(refit.predict(0.5), rel=1e-9)
    assert model.loo_rmse_radps == pytest.approx(np.sqrt(np.mean(table["loo_error_radps"] ** 2)))
    assert set(model.loo_rmse_by_kind) == {"linear", "affine", "quadratic", "power"}
    assert model.loo_rmse_by_kind[model.law.kind] == min(model.loo_rmse_by_kind.values())
    assert "leave-one-out RMSE" in model.describe()


def test_few_points_and_bad_input():
    one = fit_spin_rate_model(BASE, [0.65], [8.2], "one hover")
    assert one.law.kind == "linear" and np.isnan(one.omega_loo_radps[0])
    assert "not available" in one.describe()
    two = fit_spin_rate_model(BASE, [0.5, 0.75], [11.0, 4.7], "two hovers")
    assert two.law.kind in ("linear", "quadratic") and np.all(np.isfinite(two.omega_loo_radps))
    with pytest.raises(DesignError, match="--spin-law: must be auto or one of"):
        fit_spin_rate_model(BASE, [0.65], [8.2], "x", kind="cubic")
    with pytest.raises(DesignError, match="spin-rate model from x: .*turn the way"):
        fit_spin_rate_model(BASE, [0.5, 0.65], [11.0, -8.2], "x", kind="linear")
    with pytest.raises(DesignError, match="equal, non-zero length"):
        fit_spin_rate_model(BASE, [], [], "x")
