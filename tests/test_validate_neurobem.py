"""Real data: fit on two NeuroBEM segments, validate on the third (skips without the data).

The NeuroBEM quadrotor's geometry and rotor coefficients are unknown: the airframe file only
gives mass and inertia (README of the data) and a rough X-layout guess; the fit identifies
k_t and the moment map from the logs on request (``--allocation full``); the checks of the
identified map flag what is implausible about it. ``auto`` identifies ``k_t`` (and
``kappa_tau`` where determined) and keeps the airframe's geometry.
"""

from __future__ import annotations

import pytest

from spinid.identify import FitOptions, fit_logs
from spinid.logs import read_log
from spinid.model.airframe import load_airframe
from spinid.validate import held_out

AIRFRAME = """name = "neurobem-quad"
[body]
mass_kg = 0.772
inertia_kg_m2 = [0.0025, 0.0021, 0.0043]
[rotors]
layout = "custom"
# unknown geometry: a rough X guess in the dataset's rotor order (back right, front right,
# back left, front left); no thrust coefficient, so `spinid fit logs` identifies it
positions_m = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [-0.1, 0.1, 0.0], [0.1, 0.1, 0.0]]
spin_directions = [1, -1, -1, 1]
torque_coefficient_m = 0.01
motor_time_constant_s = 0.03
thrust_min_n = 0.0
thrust_max_n = 8.0
"""

TRAIN = ("merged_20210223172724seg2.csv", "merged_20210223104803seg2.csv")
HELD_OUT = "merged_20210218171908seg2.csv"


def test_neurobem_both_added_tiers_lower_the_held_out_rmse(shared_data, tmp_path):
    folder = shared_data / "neurobem"
    if not (folder / HELD_OUT).is_file():
        pytest.skip(f"{folder} lacks the NeuroBEM segments")
    path = tmp_path / "neurobem.toml"
    path.write_text(AIRFRAME)
    af = load_airframe(path)
    rep = fit_logs([read_log(folder / name) for name in TRAIN], af,
                   FitOptions(allocation="full"))
    assert rep.allocation.source == "identified"
    # the identified map is checked against the airframe's arms (0.141 m) and limits
    assert any("rotor arm(s)" in w for w in rep.warnings), rep.warnings
    assert rep.to_json()["warnings"] == rep.warnings
    assert all(g.identified for g in rep.groups.values()), {
        k: g.reason for k, g in rep.groups.items()}
    res = held_out([read_log(folder / HELD_OUT)], af.with_aero(rep.aero()), rep.allocation)
    tr, an = res.translational, res.angular
    assert tr["drag"]["vector"] < tr["rigid_body"]["vector"]
    assert an["drag_residual"]["vector"] < an["rigid_body"]["vector"]
    assert tr["drag_residual"]["vector"] <= tr["drag"]["vector"]
    assert res.input_source.startswith("rotor_speed")         # NeuroBEM has no commands
    assert res.label_source.startswith("logged")              # the dataset's "ang acc"
