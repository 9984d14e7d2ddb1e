"""Trajectories, disturbances, sensor errors, the INDI law and the metrics, in isolation."""

import casadi as ca
import numpy as np
import pandas as pd
import pytest

from spinid.errors import SpinidError
from spinid.logs import schema
from spinid.model.airframe import load_airframe
from spinid.model.allocation import thrust_roll_pitch_matrix
from spinid.sim.disturbances import Gust, Push, RotorImpact, disturbance_inputs, preset
from spinid.sim.indi import (
    IndiConfig,
    control_parameters,
    filter_coefficients,
    indi_tick_expr,
    initial_filter_state,
    n_control_params,
    n_filter_states,
)
from spinid.sim.inner import LoopRates
from spinid.sim.metrics import flight_metrics, recovery
from spinid.sim.sensors import SensorConfig, imu_errors, odometry_errors
from spinid.sim.trajectories import PASSAGE, make_trajectory


@pytest.mark.parametrize("name, speed", [("lemniscate", 2.0), ("lemniscate", 5.0),
                                         ("gates", 4.0), ("passage", 3.0), ("hover", 1.0)])
def test_trajectory_derivatives_are_consistent(name, speed):
    tr = make_trajectory(name, speed)
    t = np.arange(0.0, tr.duration_s, 1e-3)
    r = tr.sample(t)
    np.testing.assert_allclose(np.gradient(r.position, t, axis=0)[2:-2], r.velocity[2:-2],
                               atol=2e-4)
    np.testing.assert_allclose(np.gradient(r.velocity, t, axis=0)[2:-2], r.acceleration[2:-2],
                               atol=2e-3)
    np.testing.assert_allclose(r.velocity[0], 0.0, atol=1e-12)       # starts at rest


def test_lemniscate_footprint_height_and_speed():
    tr = make_trajectory("lemniscate", 3.0)
    t = np.arange(0.0, tr.duration_s, 1e-3)
    r = tr.sample(t)
    span = r.position.max(axis=0) - r.position.min(axis=0)
    np.testing.assert_allclose(span[:2], [10.0, 6.0], atol=1e-3)
    assert r.position[:, 2].min() == pytest.approx(0.8, abs=1e-3)
    assert r.position[:, 2].max() == pytest.approx(1.2, abs=1e-3)
    speed = np.linalg.norm(r.velocity, axis=1)
    assert speed.max() == pytest.approx(3.0, rel=1e-6)
    # a full lap after the ramp comes back to the same point
    p = tr.sample([tr.ramp_s, tr.ramp_s + tr.lap_time_s]).position
    np.testing.assert_allclose(p[0], p[1], atol=1e-9)


def test_passage_speed_and_acceleration_limits():
    tr = make_trajectory("passage", 3.0)
    t = np.arange(0.0, tr.duration_s, 1e-3)
    r = tr.sample(t)
    inside = (r.position[:, 0] >= 0) & (r.position[:, 0] <= PASSAGE["length_m"])
    np.testing.assert_allclose(r.velocity[inside, 0], 3.0, atol=1e-9)
    assert np.abs(r.acceleration).max() == pytest.approx(4.5, rel=1e-4)
    np.testing.assert_allclose(r.velocity[-1], 0.0, atol=1e-12)       # ends at rest
    np.testing.assert_allclose(r.position[:, 1:], [[0.0, 0.6]] * len(t))


def test_bad_trajectory_arguments():
    with pytest.raises(SpinidError, match="unknown trajectory"):
        make_trajectory("spiral")
    with pytest.raises(SpinidError, match="speed"):
        make_trajectory("lemniscate", 0.0)
    with pytest.raises(SpinidError, match="duration"):
        make_trajectory("hover", duration_s=-1)


def test_disturbance_profiles():
    t = np.arange(0.0, 10.0, 0.002)
    rng = np.random.default_rng(0)
    dirs = np.array([1.0, -1.0, -1.0])
    d = disturbance_inputs((Gust(start_s=2.0, duration_s=1.0, peak_mps=(0, 5.0, 0)),
                            Push(start_s=4.0, duration_s=2.0, force_n=(3.0, 0, 0)),
                            RotorImpact(start_s=7.0, duration_s=0.2, rotor=2,
                                        efficiency=0.25)), t, dirs, rng)
    wind_peak = np.argmax(d["wind_w"][:, 1])
    assert d["wind_w"][wind_peak, 1] == pytest.approx(5.0, rel=1e-4)
    assert t[wind_peak] == pytest.approx(2.5, abs=0.003)
    assert d["force_w"][(t > 4.5) & (t < 5.5), 0] == pytest.approx(3.0)
    assert d["force_w"][t < 4.0].sum() == 0 and d["force_w"][t > 6.0].sum() == 0
    hit = (t >= 7.0) & (t < 7.2)
    assert np.all(d["efficiency"][hit, 1] == 0.25) and np.all(d["efficiency"][~hit] == 1.0)
    # the strike brakes rotor 2 (CW, d = -1): its reaction on the body is +z
    assert np.all(d["moment_b"][hit, 2] > 0)
    with pytest.raises(SpinidError, match="rotor must be"):
        disturbance_inputs((RotorImpact(rotor=4),), t, dirs, rng)
    with pytest.raises(SpinidError, match="unknown disturbance"):
        preset("tornado")


def test_sensor_errors_are_seeded_and_have_stated_levels():
    cfg = SensorConfig()
    g1, a1 = imu_errors(cfg, 20000, 0.002, np.random.default_rng(5))
    g2, _ = imu_errors(cfg, 20000, 0.002, np.random.default_rng(5))
    np.testing.assert_array_equal(g1, g2)
    white = np.diff(g1, axis=0).std() / np.sqrt(2)      # differencing removes the bias
    assert white == pytest.approx(cfg.gyro_noise_radps, rel=0.05)
    assert np.diff(a1, axis=0).std() / np.sqrt(2) == pytest.approx(cfg.accel_noise_mps2,
                                                                  rel=0.05)
    odo = odometry_errors(cfg, 50000, 0.01, np.random.default_rng(1))
    total = np.sqrt(cfg.odom_position_noise_m**2 + cfg.odom_position_drift_m**2)
    assert odo.position_m.std() == pytest.approx(total, rel=0.15)
    np.testing.assert_allclose(np.linalg.norm(odo.attitude_quat, axis=1), 1.0)
    with pytest.raises(SpinidError, match="latency"):
        SensorConfig(odom_latency_s=0.003).latency_ticks(500.0)


def _indi_function(n=3):
    fs, g, s = ca.SX.sym("fs", n_filter_states(n)), ca.SX.sym("g", 3), ca.SX.sym("s", n)
    u, wd, pc = ca.SX.sym("u", n), ca.SX.sym("wd", 3), ca.SX.sym("pc", n_control_params(n))
    return ca.Function("indi", [fs, g, s, u, wd, pc], list(indi_tick_expr(fs, g, s, u, wd, pc,
                                                                         n)))


def test_indi_passes_nmpc_command_through_at_equilibrium_and_adds_the_increment():
    af = load_airframe("II")
    rate = LoopRates().indi_hz
    pc = control_parameters(af, IndiConfig(), rate, True)
    coeffs = filter_coefficients(IndiConfig().cutoff_hz, rate)
    fn = _indi_function()
    u_nmpc = np.array([4.2, 3.3, 3.1])
    gyro = np.array([0.1, -0.2, 7.5])
    speeds = np.sqrt(u_nmpc / af.thrust_coefficient_n_s2)
    fs0 = initial_filter_state(coeffs, gyro, u_nmpc)
    u, wdf, fs1 = (np.asarray(a).ravel() for a in fn(fs0, gyro, speeds, u_nmpc, np.zeros(3), pc))
    np.testing.assert_allclose(wdf, 0.0, atol=1e-9)        # steady filter: no derivative
    np.testing.assert_allclose(u, u_nmpc, rtol=1e-9)       # measured = commanded: no change
    np.testing.assert_allclose(fs1, fs0, atol=1e-12)
    # desired roll acceleration 10 rad/s^2 -> extra moment J_xx * 10 at the same thrust
    u2 = np.asarray(fn(fs0, gyro, speeds, u_nmpc, [10.0, 0, 0], pc)[0]).ravel()
    d_wrench = thrust_roll_pitch_matrix(af) @ (u2 - u_nmpc)
    np.testing.assert_allclose(d_wrench, [0.0, af.inertia_kg_m2[0, 0] * 10.0, 0.0], atol=1e-9)
    # switched off: the NMPC command goes straight through (saturated)
    pc_off = control_parameters(af, IndiConfig(), rate, False)
    u3 = np.asarray(fn(fs0, gyro, speeds, [9.0, 3.3, -1.0], [10.0, 0, 0], pc_off)[0]).ravel()
    np.testing.assert_allclose(u3, [af.thrust_max_n, 3.3, af.thrust_min_n])


def test_indi_filters_are_matched():
    # a 20 rad/s roll-pitch manoeuvre with thrusts f(t) that produce exactly J omega_dot: the
    # filtered moment and the filtered derivative carry the same delay, so the INDI increment
    # cancels and u = f. A half-sample mismatch (e.g. no 2-tap mean on the thrust path) would
    # leave an error of omega dt / 2 = 2 % of the manoeuvre; matched it is below 0.3 %.
    af = load_airframe("II")
    rate = LoopRates().indi_hz
    pc = control_parameters(af, IndiConfig(), rate, True)
    fn = _indi_function()
    J = af.inertia_kg_m2
    M = thrust_roll_pitch_matrix(af)
    base = np.array([4.0, 3.3, 3.3])
    fs = initial_filter_state(filter_coefficients(40.0, rate), np.zeros(3), base)
    W, dt = 20.0, 1.0 / rate
    worst = 0.0
    for k in range(600):
        t = k * dt
        w_dot = np.array([20.0 * np.sin(W * t), -10.0 * np.cos(W * t), 0.0])
        w = np.array([20.0 / W * (1 - np.cos(W * t)), -10.0 / W * np.sin(W * t), 0.0])
        f = base + np.linalg.solve(M, [0.0, J[0, 0] * w_dot[0], J[1, 1] * w_dot[1]])
        u, wdf, fs = (np.asarray(a).ravel() for a in
                      fn(fs, w, np.sqrt(f / af.thrust_coefficient_n_s2), f, w_dot, pc))
        if k > 300:
            worst = max(worst, np.abs(u - f).max())
    amplitude = np.abs(np.linalg.solve(M, [0.0, J[0, 0] * 20.0, 0.0])).max()
    assert worst < 0.003 * amplitude


def test_recovery_metric_hand_computed():
    t = np.arange(0.0, 10.0, 0.1)
    err = np.where((t >= 2.0) & (t < 4.0), 0.5, 0.05)
    err[t.round(1) == 3.0] = 0.8
    r = recovery(t, err, onset_s=2.0)
    assert r["recovery_time_s"] == pytest.approx(2.0)       # back inside at t = 4.0
    assert r["recovery_after_peak_s"] == pytest.approx(1.0)
    assert r["max_displacement_m"] == pytest.approx(0.8)
    assert recovery(t, np.full_like(t, 0.05), 2.0)["recovery_time_s"] == 0.0
    assert np.isnan(recovery(t, np.where(t > 5, 0.5, 0.0), 2.0)["recovery_time_s"])


def test_flight_metrics_hand_computed():
    n = 200
    t = np.arange(n) * 0.1
    table = pd.DataFrame({schema.TIME: t})
    for i, c in enumerate(schema.POSITION):
        table[c] = [0.3, 0.4, 0.0][i]
    for c in schema.REFERENCE_POSITION:
        table[c] = 0.0
    for c in schema.ANGULAR_RATE:
        table[c] = 0.0
    table[schema.ANGULAR_RATE[2]] = 8.0 + 0.5 * np.where(np.arange(n) % 2, 1, -1)
    k_t = 1.5e-6
    for i, c in enumerate(schema.rotor_speed(3)):
        table[c] = np.sqrt([3.5, 7.0 * 0.5, 2.0][i] / k_t)
    for c, cn in zip(schema.thrust_command(3), schema.nmpc_command(3), strict=True):
        table[c], table[cn] = 2.0, 1.0
    m = flight_metrics(table, k_t=k_t, u_max=7.0, metric_start_s=0.0)
    assert m["e_rmse_m"] == pytest.approx(0.5)
    assert m["df_rms_n"] == pytest.approx(np.sqrt(3.0))
    assert m["u95"] == pytest.approx(0.5)
    assert m["omega_z_mean_radps"] == pytest.approx(8.0)
    assert m["omega_z_std_radps"] == pytest.approx(0.5)
