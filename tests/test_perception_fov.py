"""Swept-FoV geometry: envelope (eq. 4), solid angle, refresh, against the direction grid."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from spinid.model.airframe import load_airframe
from spinid.model.lidar import LidarModel, envelope_deg, swept_vfov_deg
from spinid.model.rotations import quat_from_axis_angle, quat_multiply
from spinid.perception import fov, perception_metrics
from spinid.perception.trajectory import Trajectory, hover_spin

MID360 = LidarModel()            # (-7, 52) deg, 25 deg tilt
HORIZONTAL = LidarModel(tilt_deg=0.0)
GRID = fov.DirectionGrid(n_el=240, n_az=480)


def test_swept_envelope_is_native_plus_two_beta():
    assert swept_vfov_deg(MID360) == pytest.approx(109.0)
    assert envelope_deg(MID360) == pytest.approx((-32.0, 77.0))
    for beta in (0.0, 10.0, 25.0, 30.0):
        li = LidarModel(tilt_deg=beta)
        assert swept_vfov_deg(li) == pytest.approx(59.0 + 2 * beta)
    # clipped at the zenith once theta_u + beta passes 90 deg
    assert swept_vfov_deg(LidarModel(tilt_deg=45.0)) == pytest.approx(90.0 + 52.0)


def test_fixed_references_downward_reach():
    # horizontal reference: 7 deg downward all around, never more
    assert envelope_deg(HORIZONTAL)[0] == pytest.approx(-7.0)
    assert fov.omni_band_deg(HORIZONTAL, spinning=False) == pytest.approx((-7.0, 52.0))
    # tilted reference: reaches 32 deg down, but the all-around band starts 18 deg UP
    assert envelope_deg(MID360)[0] == pytest.approx(-32.0)
    assert fov.omni_band_deg(MID360, spinning=False) == pytest.approx((18.0, 27.0))
    e = np.radians([-32.0 + 1e-6, -20.0, 0.0, 17.9])
    # only a forward arc is seen below 18 deg: the covered length is < 2 pi
    assert np.all(fov.covered_azimuth_rad(MID360, e, 0.0) < 2 * math.pi - 1e-6)


def test_solid_angles_closed_form_and_quadrature():
    native = 2 * math.pi * (math.sin(math.radians(52)) + math.sin(math.radians(7)))
    full = 2 * math.pi * (math.sin(math.radians(77)) + math.sin(math.radians(32)))
    assert fov.native_solid_angle_sr(MID360) == pytest.approx(native)
    assert fov.swept_solid_angle_sr(MID360) == pytest.approx(full)
    for beta in (0.0, 12.0, 25.0, -25.0, 60.0):
        li = LidarModel(tilt_deg=beta)
        # a rotation preserves solid angle: a fixed tilted mount sees the native amount
        assert fov.solid_angle_after_sweep_sr(li, 0.0) == pytest.approx(native, rel=1e-5)
        assert fov.solid_angle_after_sweep_sr(li, 2 * math.pi) == pytest.approx(
            fov.swept_solid_angle_sr(li), rel=1e-9)
    # against adaptive quadrature of the same integrand at intermediate sweeps
    for psi in (0.3, 1.7, 4.0):
        ref = quad(lambda s, p=psi: float(fov.covered_azimuth_rad(MID360, np.arcsin(s), p)),
                   -1, 1, limit=400, points=list(fov._break_sines(MID360, psi)[1:-1]))[0]
        assert fov.solid_angle_after_sweep_sr(MID360, psi) == pytest.approx(ref, rel=1e-5)
    psis = np.linspace(0, 2 * math.pi, 40)
    vals = [fov.solid_angle_after_sweep_sr(MID360, p) for p in psis]
    assert np.all(np.diff(vals) >= -1e-9)


def test_direction_grid_agrees_with_closed_form_for_spinning_hover():
    rate = 8.2
    for turn in (0.0, 0.25, 0.5, 1.0):
        traj = hover_spin(1.2, rate, turn * 2 * math.pi / rate)
        cov = fov.swept_coverage(traj, MID360, GRID)
        exact = fov.solid_angle_after_sweep_sr(MID360, turn * 2 * math.pi)
        assert cov.solid_angle_sr == pytest.approx(exact, rel=6e-3), turn
    lo, hi = cov.envelope_deg()   # band centres: within one band (in sin e) of the bounds
    band = 2.0 / GRID.n_el
    assert abs(math.sin(math.radians(lo)) - math.sin(math.radians(-32.0))) <= band
    assert abs(math.sin(math.radians(hi)) - math.sin(math.radians(77.0))) <= band
    # fixed horizontal mount: spinning changes nothing
    spun = fov.swept_coverage(hover_spin(1.2, rate, 1.0), HORIZONTAL, GRID)
    still = fov.swept_coverage(hover_spin(1.2, 0.0, 0.0), HORIZONTAL, GRID)
    assert spun.solid_angle_sr == pytest.approx(still.solid_angle_sr, rel=1e-3)


def test_time_to_fraction_matches_grid_accumulation():
    rate = 11.03
    traj = hover_spin(1.0, rate, 2 * math.pi / rate)
    cov = fov.swept_coverage(traj, MID360, GRID)
    for f in (0.5, 0.6, 0.7, 0.74):
        t_exact = fov.time_to_fraction_s(MID360, rate, f)
        assert cov.time_to_fraction_s(f) == pytest.approx(t_exact, abs=0.012), f
    assert fov.time_to_fraction_s(MID360, rate, 0.40) == 0.0          # within the native FoV
    assert fov.time_to_fraction_s(MID360, rate, 0.80) == math.inf     # beyond S_FoV = 0.752
    assert fov.time_to_fraction_s(MID360, 0.0, 0.6) == math.inf


def test_tilted_body_with_horizontal_sensor_equals_tilted_mount():
    """Frame composition: R_WS = R_WB R_BS. A level body with the sensor pitched down by
    25 deg sees exactly what a body pitched nose-down by 25 deg sees with a flat sensor."""
    t = np.linspace(0.0, 0.4, 120)
    yaw = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), 6.0 * t)
    pitch = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.full(t.size, math.radians(25)))
    p = np.zeros((t.size, 3))
    level = fov.swept_coverage(Trajectory(t, p, yaw), MID360, GRID)
    pitched = fov.swept_coverage(Trajectory(t, p, quat_multiply(yaw, pitch)), HORIZONTAL, GRID)
    assert np.array_equal(level.seen, pitched.seen)


def test_densified_trajectory_keeps_samples_and_bounds_steps():
    traj = hover_spin(1.0, 10.0, 1.0, max_yaw_step_rad=0.5)
    dense = traj.densified(math.radians(2.0))
    assert np.all(np.isin(traj.t_s, dense.t_s))
    steps = np.abs(np.diff(dense.yaw_swept_rad()))
    assert steps.max() <= math.radians(2.0) + 1e-9
    assert dense.yaw_swept_rad()[-1] == pytest.approx(10.0)
    p, q = traj.interpolate(np.array([0.5]))
    assert np.allclose(q, dense.interpolate(np.array([0.5]))[1], atol=1e-9)


def test_perception_metrics_face():
    af = load_airframe("II")
    m = perception_metrics(af, 8.20)
    assert m["swept_vfov_deg"] == pytest.approx(109.0)
    s_fov = (math.sin(math.radians(77)) + math.sin(math.radians(32))) / 2
    assert m["s_fov"] == pytest.approx(s_fov)
    assert m["refresh_period_s"] == pytest.approx(2 * math.pi / 8.20)
    assert m["coverage_rate_sr_per_s"] == pytest.approx(4 * math.pi * s_fov * 8.20 / (2 * math.pi))
    assert 0.0 < m["t90_s"] < m["refresh_period_s"]
    assert perception_metrics(af, -8.20) == m          # direction of spin does not matter
    still = perception_metrics(af, 0.0)
    assert still["swept_vfov_deg"] == pytest.approx(59.0)
    assert still["refresh_period_s"] == math.inf and still["coverage_rate_sr_per_s"] == 0.0
    # faster spin -> proportionally faster refresh, same envelope
    fast = perception_metrics(af, 16.4)
    assert fast["refresh_period_s"] == pytest.approx(m["refresh_period_s"] / 2)
    assert fast["s_fov"] == pytest.approx(m["s_fov"])
