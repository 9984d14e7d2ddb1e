"""The truth plant flies a rotor-level aerodynamics model (issue 15, item 4)."""

import numpy as np
import pytest

from spinid.errors import AirframeError
from spinid.model import rotor_aero as ra
from spinid.model.airframe import load_airframe
from spinid.model.allocation import hover_thrusts
from spinid.model.rotations import quat_from_axis_angle, quat_to_rotmat
from spinid.model.state import Q, V, W, hover_state
from spinid.model.yaw_damping import calibrated_yaw_law
from spinid.sim.models import truth_airframe
from spinid.sim.plant import rhs_function, truth_parameters

#: NeuroBEM-sized rotor-level coefficients (as in tests/test_aero_model.py)
COEF = {"k_d": 6.5e-5, "k_z": 6.0e-5, "k_h": 2.0e-3, "c_b": 0.01, "k_d_m": 7.0e-5,
        "k_z_m": 5.0e-5, "k_h_m": 1.5e-3, "k_f": 2.0e-6, "dk_t_2": 5e-8}


def test_plant_adds_the_rotor_level_wrench_of_the_identification_functions():
    """x_dot with the coefficients minus x_dot without equals R F / m and J^-1 M, F and M from
    rotor_level_features (numpy) at the plant's air velocity, rates and rotor speeds."""
    af = truth_airframe(load_airframe("II"))
    law = calibrated_yaw_law().law
    fn = rhs_function(af.n_rotors)
    f = hover_thrusts(af) * np.array([1.1, 0.9, 1.05])
    x = hover_state([0.0, 0.0, 1.0], f, 7.5)
    x[Q] = quat_from_axis_angle(np.array([0.3, -0.5, 0.8]), 0.4)
    x[V] = [4.0, -2.5, 0.7]
    x[W] = [0.4, -0.3, 7.5]
    env = (np.zeros(3), np.zeros(3), np.zeros(3), np.ones(af.n_rotors))
    plain = np.asarray(fn(x, f, *env, truth_parameters(af, law).vector())[0]).ravel()
    flown = np.asarray(fn(x, f, *env, truth_parameters(af, law, COEF).vector())[0]).ravel()

    R = quat_to_rotmat(x[Q])
    v_b = R.T @ x[V]
    speeds = np.sqrt(f / af.thrust_coefficient_n_s2)
    per = ra.rotor_level_features(tuple(v_b), tuple(x[W]), list(speeds), af.rotor_positions_m)
    force = sum(COEF[k] * np.array(per[k][0], dtype=float) for k in per)
    moment = sum(COEF[k] * np.array(per[k][1], dtype=float) for k in per)
    force = force + COEF["dk_t_2"] * np.array([0.0, 0.0, speeds[1] ** 2])
    np.testing.assert_allclose(flown[V] - plain[V], R @ force / af.mass_kg, rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(flown[W] - plain[W],
                               np.linalg.solve(af.inertia_kg_m2, moment), rtol=1e-9, atol=1e-12)
    assert np.linalg.norm(force) > 0.05 and np.linalg.norm(moment) > 1e-3   # not a no-op


def test_unknown_rotor_level_terms_are_refused():
    af = truth_airframe(load_airframe("II"))
    with pytest.raises(AirframeError, match="cannot be flown"):
        truth_parameters(af, calibrated_yaw_law().law, {"k_q": 1.0})


def test_simulate_flies_the_aero_model_of_a_params_file(tmp_path, capsys):
    """`spinid simulate --params P.toml` with an [aero_model]: the truth flies its paper and
    rotor-level terms (a hover with strong rotor drag spins and drifts differently)."""
    import json

    import tomli_w

    from spinid.cli import main

    terms = {"D_over_m_xx": 0.3, "D_over_m_yy": 0.3, "D_over_m_zz": 0.1, "c_x": 0.0,
             "k_d": 4e-4, "k_f": 5e-5, "k_h_m": 2e-3}
    doc = {"aero": {"drag_over_mass_per_s": [0.3, 0.3, 0.1]},
           "aero_model": {"library": {"library": "rotor-aero", "drag_structure": "diagonal",
                                      "n_rotors": 3},
                          "terms": {k: {"value": v, "selected": True} for k, v in terms.items()}}}
    params = tmp_path / "fitted.toml"
    params.write_text(tomli_w.dumps(doc))
    runs = {}
    for key, extra in (("model", ["--params", str(params)]), ("plain", [])):
        assert main(["simulate", "--airframe", "II", "--trajectory", "lemniscate", "--speed",
                     "3", "--duration", "4", "--json", *extra]) == 0
        runs[key] = json.loads(capsys.readouterr().out)
    assert runs["model"]["aero"] == "model" and runs["model"]["aero_model"] == terms
    assert runs["plain"]["aero"] != "model" and runs["plain"]["aero_model"] is None
    m, p = runs["model"]["metrics"], runs["plain"]["metrics"]
    assert not m["diverged"]
    assert abs(m["df_rms_n"] - p["df_rms_n"]) > 0.01        # INDI works against the new terms

    bad = tmp_path / "user.toml"
    doc["aero_model"]["terms"]["k_q"] = {"value": 1.0, "selected": True}
    bad.write_text(tomli_w.dumps(doc))
    assert main(["simulate", "--airframe", "II", "--trajectory", "hover", "--duration", "1",
                 "--params", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "k_q" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_closed_loop_flights_of_a_rotor_drag_truth_identify_its_equivalent_lumped_drag(
        tmp_path):
    """Closed-loop lemniscates of a truth with rotor drag k_d, fitted with the paper's model:
    near hover the rotor speeds hardly change, so k_d sum_i varpi_i v_perp is a linear drag
    and the fitted D/m (x, y) is the truth's D/m + k_d sum_i varpi_i,hover / m, within 3 %
    (the speeds vary by a few per cent along the lemniscate)."""
    from spinid.identify.pipeline import FitOptions, fit_logs
    from spinid.logs import read_log
    from spinid.sim.logwriter import write_log
    from spinid.sim.runner import ScenarioSpec, run_scenario

    af = truth_airframe(load_airframe("II"))
    k_d = 3e-4
    tables = []
    for i, speed in enumerate((3.0, 5.0)):
        result = run_scenario(ScenarioSpec(af, "lemniscate", speed, duration_s=14.0,
                                           seed=40 + i, truth_rotor_aero=(("k_d", k_d),)))
        assert not result.metrics["diverged"]
        write_log(result, tmp_path / f"l{i}.mcap")
        tables.append(read_log(tmp_path / f"l{i}.mcap"))
    report = fit_logs(tables, af, FitOptions())
    fitted = np.diag(report.drag.value)[:2]
    hover_speeds = np.sqrt(hover_thrusts(af) / af.thrust_coefficient_n_s2)
    expected = np.diag(af.aero.drag_over_mass)[:2] + k_d * hover_speeds.sum() / af.mass_kg
    np.testing.assert_allclose(fitted, expected, rtol=0.03)
    assert np.all(fitted > 4 * np.diag(af.aero.drag_over_mass)[:2])   # k_d dominates
