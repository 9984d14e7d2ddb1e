"""Held-out validation table (paper Table III): RMSE arithmetic, tiers, input and labels."""

from __future__ import annotations

import numpy as np
import pytest
from test_identify_synth import PAPER_II, random_aero, simulate

from spinid.errors import LogError
from spinid.logs import schema as S
from spinid.model.airframe import AeroCoefficients
from spinid.validate import TIERS, held_out, rmse_table

TRUTH = random_aero(np.random.default_rng(9), PAPER_II)


@pytest.fixture(scope="module")
def flight():
    (tab,) = simulate(PAPER_II.with_aero(TRUTH), seeds=[71], duration_s=15.0, speed_mps=4.0)
    return tab


def test_rmse_table_by_hand():
    err = np.array([[3.0, 0.0, 0.0], [0.0, 4.0, 0.0], [1.0, 1.0, 1.0], [-1.0, 2.0, 2.0]])
    r = rmse_table(err)
    assert r["x"] == pytest.approx(np.sqrt((9 + 0 + 1 + 1) / 4))
    assert r["y"] == pytest.approx(np.sqrt((0 + 16 + 1 + 4) / 4))
    assert r["z"] == pytest.approx(np.sqrt((0 + 0 + 1 + 4) / 4))
    assert r["vector"] == pytest.approx(np.sqrt((9 + 16 + 3 + 9) / 4))      # mean |e|^2


def test_true_coefficients_give_the_ordered_tiers(flight):
    res = held_out(flight, PAPER_II.with_aero(TRUTH))
    tr, an = res.translational, res.angular
    assert tr["drag"]["vector"] < 0.7 * tr["rigid_body"]["vector"]
    assert tr["drag_residual"] == tr["drag"]                 # the residual acts on omega only
    assert an["drag"] == an["rigid_body"]                    # drag acts on a_B only
    assert an["drag_residual"]["vector"] < 0.3 * an["rigid_body"]["vector"]
    assert res.input_source.startswith("thrust_command")
    assert res.label_source.startswith("differentiated")
    frame = res.to_frame()
    assert list(frame["model"]) == list(TIERS) * 2 and len(frame) == 6
    text = res.to_text()
    assert "Rigid body" in text and "+ drag + rotational residual" in text


def test_rotor_speed_input_and_logged_label_when_present(flight):
    tab = flight.drop(columns=S.thrust_command(3))
    for col_in, col_out in zip(S.ANGULAR_ACCELERATION, S.ANGULAR_ACCELERATION_LOGGED,
                               strict=True):
        tab[col_out] = tab[col_in]
    res = held_out(tab, PAPER_II.with_aero(TRUTH))
    assert res.input_source.startswith("rotor_speed")
    assert res.label_source.startswith("logged")
    # rotor speeds are the actual thrusts here, so the drag tier fits even better
    assert res.translational["drag"]["vector"] < held_out(
        flight, PAPER_II.with_aero(TRUTH)).translational["drag"]["vector"]


def test_missing_coefficients_are_noted_and_missing_inputs_fail(flight):
    res = held_out(flight, PAPER_II.with_aero(AeroCoefficients()))
    assert res.translational["drag"] == res.translational["rigid_body"]
    assert any("no D/m" in n for n in res.notes)
    bare = flight.drop(columns=S.thrust_command(3) + S.rotor_speed(3) + S.rotor_accel(3))
    with pytest.raises(LogError, match="has no model input: no thrust_cmd_<i>_n, "
                       "rotor_speed_<i>_radps or motor_cmd"):
        held_out(bare, PAPER_II)
    with pytest.raises(LogError, match="acc_w_x_mps2"):
        held_out(flight.drop(columns=S.ACCELERATION + S.SPECIFIC_FORCE), PAPER_II)


def test_imu_labels_when_no_velocity_or_position(flight):
    """Without velocity and position (PX4 with invalid local position) a_B comes from the IMU
    and the velocity terms are left out; the labels agree with the differentiated ones."""
    af = PAPER_II.with_aero(AeroCoefficients(drag_over_mass=TRUTH.drag_over_mass))
    full = held_out(flight, af)
    imu = held_out(flight.drop(columns=S.ACCELERATION + S.VELOCITY + S.POSITION), af)
    assert any("IMU specific force" in n for n in imu.notes)
    assert any("no velocity" in n for n in imu.notes)
    assert imu.translational["drag"] == imu.translational["rigid_body"]
    a, b = full.translational["rigid_body"]["vector"], imu.translational["rigid_body"]["vector"]
    assert b == pytest.approx(a, rel=0.2)
