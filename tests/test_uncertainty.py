"""Uncertainty profile: default leaves the simulator untouched; each mechanism acts as stated."""

import dataclasses

import numpy as np
import pytest

from spinid.errors import SpinidError
from spinid.model.airframe import load_airframe
from spinid.sim.disturbances import Gust
from spinid.sim.models import truth_airframe
from spinid.sim.runner import ScenarioSpec, run_scenario
from spinid.sim.uncertainty import (
    DEFAULT,
    TURBULENCE_TIME_S,
    UncertaintyProfile,
    apply_uncertainty,
    load_profile,
    save_profile,
)


def spec(proto="II", traj="lemniscate", speed=5.0, duration=7.0, seed=4):
    return ScenarioSpec(truth_airframe(load_airframe(proto)), traj, speed, duration, seed=seed)


def test_default_profile_returns_the_spec_itself():
    s = spec()
    assert apply_uncertainty(s, None) is s
    assert apply_uncertainty(s, DEFAULT) is s
    assert apply_uncertainty(s, UncertaintyProfile(name="other name, same values")) is s
    assert DEFAULT.estimator_latency_s == s.sensors.odom_latency_s


def test_profile_sets_latency_turbulence_and_truth_only_drag():
    s = spec()
    p = UncertaintyProfile(0.02, 0.7, 2.5)
    u = apply_uncertainty(s, p)
    assert u.sensors.odom_latency_s == 0.02
    assert dataclasses.replace(u.sensors, odom_latency_s=s.sensors.odom_latency_s) == s.sensors
    (gust,) = u.disturbances
    assert isinstance(gust, Gust) and gust.turbulence_mps == 0.7
    assert gust.turbulence_time_s == TURBULENCE_TIME_S and gust.peak_mps == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(u.airframe.aero.drag_over_mass,
                               2.5 * s.airframe.aero.drag_over_mass, rtol=0, atol=0)
    # the controller keeps the identified drag: a truth/nominal mismatch
    np.testing.assert_array_equal(u.resolved_nominal().aero.drag_over_mass,
                                  s.resolved_nominal().aero.drag_over_mass)
    np.testing.assert_array_equal(u.resolved_nominal().inertia_kg_m2,
                                  s.resolved_nominal().inertia_kg_m2)


@pytest.mark.parametrize("kwargs", [dict(estimator_latency_s=-0.002),
                                    dict(turbulence_mps=-1.0), dict(drag_ratio=-0.5),
                                    dict(drag_ratio=float("nan"))])
def test_bad_profile_values_are_errors(kwargs):
    with pytest.raises(SpinidError, match="uncertainty profile"):
        UncertaintyProfile(**kwargs)


def test_latency_off_the_inner_loop_grid_is_an_error():
    with pytest.raises(SpinidError, match="multiple of the inner-loop period"):
        run_scenario(apply_uncertainty(spec(duration=1.0), UncertaintyProfile(0.003)))


def test_toml_round_trip_and_bad_files(tmp_path):
    p = UncertaintyProfile(0.026, 0.5, 3.0, name="cal",
                           provenance={"prototype": "II", "targets": {"u95_5": 0.834},
                                       "grid": {"drag_ratio": (1.0, 3.0)}, "skip": None})
    path = save_profile(p, tmp_path / "sub" / "profile.toml")
    back = load_profile(path)
    assert back == p and back.name == "cal"
    assert back.provenance == {"prototype": "II", "targets": {"u95_5": 0.834},
                               "grid": {"drag_ratio": [1.0, 3.0]}}
    bad = tmp_path / "bad.toml"
    bad.write_text("[uncertainty]\nestimator_latency_s = 0.004\n")
    with pytest.raises(SpinidError, match="lacks turbulence_mps, drag_ratio"):
        load_profile(bad)
    bad.write_text("[uncertainty]\nestimator_latency_s = 0.004\nturbulence_mps = 0\n"
                   "drag_ratio = 1\ngusty = 3\n")
    with pytest.raises(SpinidError, match="unknown key"):
        load_profile(bad)
    bad.write_text("not = [toml")
    with pytest.raises(SpinidError, match="not valid TOML"):
        load_profile(bad)
    with pytest.raises(SpinidError, match=r"missing\.toml: no such file"):
        load_profile(tmp_path / "missing.toml")


def _metrics(s, profile):
    return run_scenario(apply_uncertainty(s, profile)).metrics


def test_unmodelled_drag_grows_the_tracking_error_at_speed():
    s = spec(speed=5.0, duration=7.0)
    base, dragged = _metrics(s, DEFAULT), _metrics(s, UncertaintyProfile(drag_ratio=3.0))
    assert dragged["e_rmse_m"] > 2.5 * base["e_rmse_m"]


def test_turbulence_moves_a_hover():
    s = spec(traj="hover", speed=0.0, duration=6.0)
    still, gusty = _metrics(s, DEFAULT), _metrics(s, UncertaintyProfile(turbulence_mps=1.0))
    assert gusty["e_rmse_m"] > 3 * still["e_rmse_m"]


def test_latency_hurts_the_fast_spinner_more():
    """Yaw lags by Omega_z * latency: the same 30 ms costs prototype I (11 rad/s) more hover
    yaw-rate steadiness than prototype III (4.7 rad/s)."""
    lag = UncertaintyProfile(estimator_latency_s=0.030)
    ratio = {}
    for proto in ("I", "III"):
        s = spec(proto, "hover", 0.0, 6.0)
        ratio[proto] = (_metrics(s, lag)["omega_z_std_radps"]
                        / _metrics(s, DEFAULT)["omega_z_std_radps"])
    assert ratio["I"] > 5 * ratio["III"]


def test_optional_fields_at_their_defaults_change_nothing(tmp_path):
    s = spec()
    same = UncertaintyProfile(attitude_latency_s=None, rotor_thrust_noise=0.0)
    assert same.is_default() and apply_uncertainty(s, same) is s
    assert set(same.values) == {"estimator_latency_s", "turbulence_mps", "drag_ratio"}
    p = UncertaintyProfile(0.03, 0.0, 2.5, attitude_latency_s=0.004, rotor_thrust_noise=0.08)
    u = apply_uncertainty(s, p)
    assert u.sensors.odom_latency_s == 0.03 and u.attitude_latency_s == 0.004
    assert u.rotor_thrust_noise == 0.08
    assert "attitude latency 4 ms" in p.describe() and "8 %" in p.describe()
    back = load_profile(save_profile(p, tmp_path / "p.toml"))
    assert back == p
    with pytest.raises(SpinidError, match="rotor_thrust_noise"):
        UncertaintyProfile(rotor_thrust_noise=-0.1)
    with pytest.raises(SpinidError, match="attitude_latency_s"):
        UncertaintyProfile(attitude_latency_s=-0.002)


def test_imu_propagated_attitude_removes_the_fast_spinner_collapse():
    """30 ms on position AND attitude: prototype I's hover spin never settles (yaw lag
    Omega_z * latency = 0.35 rad); with the attitude only 4 ms old it stays within a few
    times the default's sigma."""
    s = spec("I", "hover", 0.0, 6.0)
    late = _metrics(s, UncertaintyProfile(estimator_latency_s=0.030))["omega_z_std_radps"]
    fresh = _metrics(s, UncertaintyProfile(estimator_latency_s=0.030,
                                           attitude_latency_s=0.004))["omega_z_std_radps"]
    base = _metrics(s, DEFAULT)["omega_z_std_radps"]
    assert late > 20 * fresh
    assert fresh < 3 * base


def test_rotor_thrust_noise_jitters_the_spin_and_loads_the_indi():
    """Thrust fluctuations the speed telemetry cannot see: INDI corrects them (larger
    Delta f) and the unbalanced drag torques spread the passive spin rate."""
    s = spec("II", "hover", 0.0, 6.0)
    quiet = run_scenario(s)
    noisy = run_scenario(apply_uncertainty(s, UncertaintyProfile(rotor_thrust_noise=0.1)))
    assert noisy.metrics["omega_z_std_radps"] > 4 * quiet.metrics["omega_z_std_radps"]
    assert noisy.metrics["df_rms_n"] > 2 * quiet.metrics["df_rms_n"]
    eff = noisy.truth[[c for c in noisy.truth if c.startswith("efficiency_")]].to_numpy()
    assert 0.07 < eff.std() < 0.13 and abs(eff.mean() - 1.0) < 0.05
    again = run_scenario(apply_uncertainty(s, UncertaintyProfile(rotor_thrust_noise=0.1)))
    timing = {k for k in noisy.metrics if k.startswith("solver_ms")}
    assert ({k: v for k, v in again.metrics.items() if k not in timing}
            == {k: v for k, v in noisy.metrics.items() if k not in timing})


def test_loaded_profile_remembers_its_file_for_the_report_inputs(tmp_path):
    from spinid.sim.uncertainty import UncertaintyProfile, load_profile, save_profile

    path = save_profile(UncertaintyProfile(estimator_latency_s=0.01, name="x"),
                        tmp_path / "u.toml")
    loaded = load_profile(path)
    assert loaded.source == str(path)
    assert loaded == UncertaintyProfile(estimator_latency_s=0.01, name="x")  # source not compared


def test_spin_dependent_mechanisms_reach_the_truth_and_the_odometry(tmp_path):
    truth = truth_airframe(load_airframe("I"))
    spec = ScenarioSpec(truth, trajectory="hover", duration_s=3.0, seed=2)
    prof = UncertaintyProfile(inertia_xz_kg_m2=-5e-4, imu_lever_arm_x_m=0.05,
                              lever_arm_compensated=False, command_delay_s=0.02)
    out = apply_uncertainty(spec, prof)
    assert out.airframe.inertia_kg_m2[0, 2] == out.airframe.inertia_kg_m2[2, 0] == -5e-4
    assert out.resolved_nominal().inertia_kg_m2[0, 2] == 0.0        # the controller's model
    assert out.imu_lever_arm_m == (0.05, 0.0, 0.0) and out.command_delay_s == 0.02
    res = run_scenario(out)
    odo = res.streams["odometry"]
    t = res.truth["t_s"].to_numpy()
    pos_true = np.column_stack([np.interp(odo["t_s"], t, res.truth[f"pos_{a}_m"])
                                for a in "xyz"])
    offset = np.linalg.norm(odo[["pos_x_m", "pos_y_m"]].to_numpy() - pos_true[:, :2], axis=1)
    # the estimate tracks the IMU point 5 cm off the centre (noise and drift: millimetres)
    assert np.median(offset[odo["t_s"] > 1.0]) == pytest.approx(0.05, abs=0.01)
    # the flight controller holds hover thrust until the first command arrives 20 ms late
    nmpc = res.streams["nmpc_command"]
    first = nmpc[[c for c in nmpc.columns if c.startswith("rotor_")]].to_numpy()
    assert np.allclose(first[:2], first[0]) and not np.allclose(first[2], first[0])
    back = load_profile(save_profile(prof, tmp_path / "p.toml"))
    assert back.values == prof.values and back.lever_arm_compensated is False
    with pytest.raises(SpinidError, match="inner-loop period"):
        run_scenario(dataclasses.replace(out, command_delay_s=0.015))
    with pytest.raises(SpinidError, match="physical bounds"):
        apply_uncertainty(spec, UncertaintyProfile(inertia_xz_kg_m2=1e-2))
    with pytest.raises(SpinidError, match="true or false"):
        UncertaintyProfile(lever_arm_compensated=1.0)
