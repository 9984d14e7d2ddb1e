"""Real PX4 logs with motor commands only (``../shared/data/px4``; skipped without it).

Neither log records rotor speeds or the vehicle's mass and inertia; the rotor geometry is in
their CA_ROTOR parameters. The thrust scale identified from the vertical force balance is
checked against PX4's own, independent hover-thrust estimator (``hover_thrust_estimate``):
``N f_max u_hover = m g`` whatever mass the user supplies.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from pyulog import ULog

from spinid.identify import fit_logs
from spinid.identify.allocation import px4_rotor_geometry
from spinid.logs import read_log
from spinid.model.airframe import airframe_from_dict
from spinid.model.allocation import GRAVITY_MPS2

MASS_KG = 2.0     #: the user's mass (PX4 logs do not record it); f_max scales with it


@functools.cache
def _table(path):
    return read_log(path)


def _airframe(params: dict):
    pos, dirs = px4_rotor_geometry(params)
    return airframe_from_dict({
        "name": "px4-quad", "body": {"mass_kg": MASS_KG, "inertia_kg_m2": [0.03, 0.03, 0.05]},
        "rotors": {"layout": "custom", "positions_m": pos.tolist(),
                   "spin_directions": dirs.tolist(), "torque_coefficient_m": 0.016,
                   "motor_time_constant_s": 0.03, "thrust_min_n": 0.0, "thrust_max_n": 30.0}})


def _hover_estimate(path) -> float:
    d = ULog(str(path), ["hover_thrust_estimate"]).get_dataset("hover_thrust_estimate").data
    return float(np.median(d["hover_thrust"][d["valid"].astype(bool)]))


@pytest.mark.parametrize("name", ["battery_brownout.ulg", "quadrotor_local.ulg"])
def test_commands_only_px4_log_fits_and_matches_px4_hover_thrust(shared_data, name):
    path = shared_data / "px4" / name
    if not path.is_file():
        pytest.skip(f"{path} absent")
    tab = _table(path)
    params = tab.attrs["spinid"]["parameters"]
    assert params["CA_ROTOR_COUNT"] == 4 and "THR_MDL_FAC" in params
    af = _airframe(params)
    rep = fit_logs([tab], af)
    cmd = rep.allocation.command
    assert rep.input == "motor commands" and cmd.signal == "motor_cmd"
    assert "THR_MDL_FAC = 0 from the log" in cmd.curve_source
    assert 0 < cmd.max_thrust_stderr_n < 0.05 * cmd.max_thrust_n
    hover = _hover_estimate(path)
    assert 4 * cmd.max_thrust_n * hover == pytest.approx(MASS_KG * GRAVITY_MPS2, rel=0.03)
    # 10 Hz commands against a ~220 Hz table: warned, with the effect
    assert any("logged at 10 Hz" in w and "biased" in w for w in rep.warnings)
    assert not any("rotor positions differ" in w for w in rep.warnings)   # geometry = log's
    assert any("PX4 logs do not record them" in n for n in rep.notes)
    out = rep.to_json()
    assert out["allocation"]["command"]["max_thrust_n"] == pytest.approx(cmd.max_thrust_n)
    if name == "quadrotor_local.ulg":      # horizontal position/velocity flagged invalid
        assert not rep.drag.identified and "no velocity" in rep.drag.reason
        assert not rep.residual["A_v"].identified and rep.residual["c"].identified
    else:
        assert rep.drag.identified


def test_airframe_geometry_against_the_logs_ca_rotor_parameters(shared_data):
    path = shared_data / "px4" / "battery_brownout.ulg"
    if not path.is_file():
        pytest.skip(f"{path} absent")
    from spinid.identify.allocation import geometry_warnings

    params = _table(path).attrs["spinid"]["parameters"]
    af = _airframe(params)
    assert geometry_warnings(af, params) == []
    pos, dirs = px4_rotor_geometry(params)
    # PX4 quad X: motor 1 front right (FLU y < 0), CCW (KM > 0)
    assert pos[0, 0] > 0 and pos[0, 1] < 0 and dirs.tolist() == [1, 1, -1, -1]
    wrong = airframe_from_dict({
        "body": {"mass_kg": 1.0, "inertia_kg_m2": [0.01, 0.01, 0.02]},
        "rotors": {"layout": "custom", "positions_m": (0.5 * pos).tolist(),
                   "spin_directions": (-dirs).tolist(), "torque_coefficient_m": 0.016,
                   "motor_time_constant_s": 0.03, "thrust_min_n": 0.0, "thrust_max_n": 30.0}})
    warns = geometry_warnings(wrong, params)
    assert len(warns) == 2 and "0.233 m" in warns[0] and "KM signs" in warns[1]
