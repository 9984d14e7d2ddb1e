"""Closed-loop behaviour: truth plant + sensors + NMPC + INDI (the real stack)."""

import dataclasses
import pickle

import numpy as np
import pytest

from spinid.errors import DesignError
from spinid.model.airframe import AeroCoefficients, load_airframe
from spinid.model.yaw_damping import calibrated_yaw_law
from spinid.sim.disturbances import Push, RotorImpact
from spinid.sim.models import nominal_airframe, passive_rate, truth_airframe
from spinid.sim.runner import ScenarioSpec, run_scenario

POS = ["pos_x_m", "pos_y_m", "pos_z_m"]
REF = ["ref_pos_w_x_m", "ref_pos_w_y_m", "ref_pos_w_z_m"]


@pytest.fixture(scope="module")
def truth():
    return truth_airframe(load_airframe("II"))


def _truth_error(result):
    tr = result.truth
    return tr["t_s"].to_numpy(), np.linalg.norm(tr[POS].to_numpy() - tr[REF].to_numpy(), axis=1)


@pytest.fixture(scope="module")
def mismatch_runs(truth):
    """Lemniscate at 3 m/s under the documented nominal/truth mismatch, with and without INDI."""
    spec = ScenarioSpec(truth, "lemniscate", 3.0, duration_s=14.0, seed=2)
    return {indi: run_scenario(dataclasses.replace(spec, use_indi=indi))
            for indi in (True, False)}


def test_hover_from_rest_spins_up_to_the_passive_rate_and_holds_position(truth):
    result = run_scenario(ScenarioSpec(truth, "hover", duration_s=20.0, initial_spin_radps=0.0))
    t, err = _truth_error(result)
    last = t >= t[-1] - 12.0
    assert err[last].max() < 0.03                         # within a few centimetres
    law = calibrated_yaw_law().law
    omega0 = passive_rate(truth, law)
    m = result.metrics
    # spin emerges from the thrust split and the damping law: CCW (+z) at the passive rate
    assert m["omega_z_mean_radps"] == pytest.approx(omega0, rel=0.05)
    assert m["omega_z_std_radps"] < 0.2
    assert result.truth["omega_z_radps"].to_numpy()[0] == 0.0
    assert m["e_rmse_m"] < 0.02 and m["diverged"] == 0.0


def test_lemniscate_at_2mps_converges_from_an_offset_and_stays_bounded(truth):
    spec = ScenarioSpec(truth, "lemniscate", 2.0, duration_s=12.0,
                        initial_offset_m=(0.3, -0.2, 0.1))
    result = run_scenario(spec)
    t, err = _truth_error(result)
    assert err[0] == pytest.approx(np.sqrt(0.14), abs=1e-9)
    assert err[(t > 0.9) & (t < 1.1)].max() < 0.3 * err[0]          # converging
    assert err[t > 2.0].max() < 0.05                                # then tracked
    assert result.metrics["e_rmse_m"] < 0.03
    assert np.linalg.norm(result.truth[["vel_x_mps", "vel_y_mps"]].to_numpy(), axis=1).max() < 3


def test_nmpc_plus_indi_tracks_better_than_nmpc_alone_under_mismatch(mismatch_runs):
    with_indi, alone = mismatch_runs[True].metrics, mismatch_runs[False].metrics
    assert with_indi["e_rmse_m"] < 0.6 * alone["e_rmse_m"]
    assert with_indi["e_rmse_truth_m"] < 0.7 * alone["e_rmse_truth_m"]
    assert with_indi["df_rms_n"] > 0.05 and alone["df_rms_n"] == 0.0


def test_indi_correction_vanishes_with_a_perfect_nominal_model(truth, mismatch_runs):
    # the nominal that equals the truth: eq. (8) xy rows as identified, the linear yaw law as
    # B_omega[z, z], same inertia; only sensor noise is left for INDI to correct
    law = calibrated_yaw_law().law
    a = truth.aero
    rate = np.vstack([a.residual_rate[:2], [0.0, 0.0, law.b_n_m_s]])
    exact = truth.with_aero(AeroCoefficients(
        drag_over_mass=a.drag_over_mass, residual_bias=np.r_[a.residual_bias[:2], 0.0],
        residual_velocity=np.vstack([a.residual_velocity[:2], np.zeros(3)]),
        residual_rate=rate))
    spec = ScenarioSpec(truth, "lemniscate", 3.0, duration_s=14.0, seed=2, nominal=exact)
    perfect = run_scenario(spec).metrics
    assert perfect["df_rms_n"] < 0.3 * mismatch_runs[True].metrics["df_rms_n"]


def test_default_nominal_is_the_documented_mismatch(truth):
    law = calibrated_yaw_law().law
    nom = ScenarioSpec(truth).resolved_nominal()
    ref = nominal_airframe(truth, law)
    np.testing.assert_allclose(nom.inertia_kg_m2, 0.9 * truth.inertia_kg_m2)
    np.testing.assert_allclose(nom.aero.residual_bias[:2], 0.0)
    np.testing.assert_allclose(nom.aero.residual_rate[2, 2], law.b_n_m_s)
    np.testing.assert_allclose(nom.aero.drag_over_mass, ref.aero.drag_over_mass)
    assert nom.mass_kg == truth.mass_kg


def test_rotor_impact_saturates_but_never_violates_thrust_bounds(truth):
    spec = ScenarioSpec(truth, "hover", duration_s=8.0,
                        disturbances=(RotorImpact(start_s=2.0, duration_s=0.25, rotor=2,
                                                  efficiency=0.2),))
    result = run_scenario(spec)
    cmd = result.table[[f"thrust_cmd_{i}_n" for i in (1, 2, 3)]].to_numpy()
    nmpc = result.table[[f"nmpc_cmd_{i}_n" for i in (1, 2, 3)]].to_numpy()
    actual = result.truth[[f"thrust_{i}_n" for i in (1, 2, 3)]].to_numpy()
    lo, hi = truth.thrust_min_n, truth.thrust_max_n
    for arr in (cmd, nmpc, actual):
        assert arr.min() >= lo and arr.max() <= hi
    assert cmd.max() == hi and cmd.min() == lo          # the saturation was active
    m = result.metrics
    assert m["max_displacement_m"] > 0.15               # a real upset ...
    assert 0.0 < m["recovery_time_s"] < 4.0              # ... recovered to 0.15 m


def test_sustained_push_displaces_and_recovers(truth):
    spec = ScenarioSpec(truth, "hover", duration_s=9.0,
                        disturbances=(Push(start_s=2.0, duration_s=2.0, force_n=(0, 4.0, 0)),))
    m = run_scenario(spec).metrics
    assert 0.15 < m["max_displacement_m"] < 0.6
    assert np.isfinite(m["recovery_time_s"]) and m["recovery_after_peak_s"] < 3.0


def test_runaway_is_flagged_and_stopped(truth):
    spec = ScenarioSpec(truth, "hover", duration_s=10.0,
                        disturbances=(Push(start_s=0.5, duration_s=9.0, force_n=(0, 0, 40.0)),))
    result = run_scenario(spec)
    assert result.metrics["diverged"] == 1.0
    assert result.metrics["duration_s"] < 5.0


def test_cannot_hover_is_a_design_error(truth):
    heavy = dataclasses.replace(truth, mass_kg=3.0)
    with pytest.raises(DesignError, match="cannot hover"):
        run_scenario(ScenarioSpec(heavy, "hover"))


def test_same_seed_same_flight_and_spec_pickles(truth):
    spec = ScenarioSpec(truth, "gates", 3.0, duration_s=3.0, seed=11)
    spec2 = pickle.loads(pickle.dumps(spec))
    a, b = run_scenario(spec), run_scenario(spec2)
    np.testing.assert_array_equal(a.table.to_numpy(), b.table.to_numpy())
    c = run_scenario(dataclasses.replace(spec, seed=12))
    assert not np.array_equal(a.table.to_numpy(), c.table.to_numpy())
    pickle.loads(pickle.dumps(a))
