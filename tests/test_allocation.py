import math

import numpy as np
import pytest

from spinid.errors import DesignError
from spinid.model.airframe import load_airframe
from spinid.model.allocation import (
    GRAVITY_MPS2,
    allocation_matrix,
    hover_thrusts,
    normalized_residual_torque,
    require_hoverable,
    residual_yaw_torque,
    summarize,
    thrust_roll_pitch_inverse,
    thrust_roll_pitch_matrix,
)

PAPER_TAU_N = {"I": 0.333, "II": 0.212, "III": 0.143}   # Table II column tau_n
PAPER_ALPHA = {"I": 0.50, "II": 0.65, "III": 0.75}


@pytest.mark.parametrize("proto", ["I", "II", "III"])
def test_allocation_rows_match_eq1(proto):
    af = load_airframe(proto)
    L, a, k = 0.125, PAPER_ALPHA[proto], 0.0125
    h = math.sqrt(3) / 2 * L
    expected = np.array([[1, 1, 1], [0, h, -h], [-L, a * L, a * L], [-k, k, k]])
    np.testing.assert_allclose(allocation_matrix(af), expected, atol=1e-15)


@pytest.mark.parametrize("proto", ["I", "II", "III"])
def test_hover_thrusts_balance_weight_without_roll_pitch(proto):
    af = load_airframe(proto)
    f = hover_thrusts(af)
    mg = af.mass_kg * GRAVITY_MPS2
    wrench = allocation_matrix(af) @ f
    assert wrench[0] == pytest.approx(mg, rel=1e-12)
    assert abs(wrench[1]) < 1e-12 and abs(wrench[2]) < 1e-12
    a = af.alpha
    np.testing.assert_allclose(f, [a * mg / (1 + a), mg / (2 * (1 + a)), mg / (2 * (1 + a))],
                               rtol=1e-12)   # eq. (2)


@pytest.mark.parametrize("proto", ["I", "II", "III"])
def test_tau_n_matches_paper_table_to_three_decimals(proto):
    af = load_airframe(proto)
    assert round(normalized_residual_torque(af), 3) == PAPER_TAU_N[proto]
    a = af.alpha
    mg = af.mass_kg * GRAVITY_MPS2
    assert residual_yaw_torque(af) == pytest.approx(0.0125 * mg * (1 - a) / (1 + a), rel=1e-12)


def test_residual_torque_decreases_with_alpha_and_front_rotor_load_grows():
    base = load_airframe("II")
    alphas = np.linspace(0.3, 0.95, 14)
    taus = [residual_yaw_torque(base.with_alpha(a)) for a in alphas]
    fronts = [hover_thrusts(base.with_alpha(a))[0] for a in alphas]
    assert np.all(np.diff(taus) < 0) and np.all(np.diff(fronts) > 0)


def test_mfxy_inverse_is_inverse():
    af = load_airframe("II")
    np.testing.assert_allclose(thrust_roll_pitch_inverse(af) @ thrust_roll_pitch_matrix(af),
                               np.eye(3), atol=1e-12)


def test_swept_fov_envelope_is_109_degrees():
    af = load_airframe("II")
    assert af.lidar.native_vfov_deg == pytest.approx(59.0)
    assert summarize(af).swept_vfov_deg == pytest.approx(109.0)
    assert summarize(af).swept_vfov_deg == 109.0


def test_unhoverable_allocation_is_refused():
    af = load_airframe("II")
    heavy = af.__class__(**{**af.__dict__, "mass_kg": 5.0})
    with pytest.raises(DesignError, match="rotor 1 would need"):
        require_hoverable(heavy)
