"""Spectra of flights (spinid.validate.spectra): the lever-arm peak test, the false-alarm
threshold on noise, markers, frames and the peak table's outputs (issue 23)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from spinid.logs import schema as S
from spinid.model.rotations import quat_from_axis_angle
from spinid.validate.spectra import (
    flight_spectra,
    local_floor,
    peak_threshold,
    ratio_to_floor,
    spin_frequency,
)


def _spinning(rate_radps=7.3, fs=200.0, duration_s=60.0, bias_b=(0.05, 0.0, 0.0), seed=0):
    """A level hover spinning at ``rate_radps`` whose accelerometer carries a body-fixed bias."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / fs)
    q = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), rate_radps * t)
    acc = np.array(bias_b) + [0.0, 0.0, 9.81] + 0.05 * rng.standard_normal((t.size, 3))
    gyro = np.array([0.0, 0.0, rate_radps]) + 0.01 * rng.standard_normal((t.size, 3))
    return pd.DataFrame({S.TIME: t, **dict(zip(S.QUATERNION, q.T, strict=True)),
                         **dict(zip(S.ANGULAR_RATE, gyro.T, strict=True)),
                         **dict(zip(S.SPECIFIC_FORCE, acc.T, strict=True))})


def test_body_fixed_bias_is_a_world_frame_line_at_the_spin_frequency():
    tab = _spinning()
    s = flight_spectra(tab, "synthetic", segment_s=10.0)
    spin = 7.3 / (2 * np.pi)
    assert spin_frequency(tab, np.arange(len(tab))) == pytest.approx(spin, rel=1e-9)
    assert [m.label for m in s.markers] == ["spin", "2x spin", "3x spin"]
    world = [p for p in s.peaks if p.signal == "accelerometer" and p.frame == "world"]
    assert {p.axis for p in world} == {"x", "y"}                # the bias rotates in x-y
    for p in world:
        assert abs(p.f_hz - spin) <= s.resolution_hz and p.marker == "spin"
        assert p.ratio_to_floor > 100
    # in the body frame the same bias is a constant: no line at the spin frequency
    body = s.spectrum("accelerometer", "body")
    assert np.all(ratio_to_floor(body, spin)[:2] < 3.0)


def test_noise_alone_rarely_gives_a_peak():
    """The threshold keeps the false-alarm rate of white noise near FALSE_ALARM per axis."""
    from scipy.signal import find_peaks, welch

    rng = np.random.default_rng(5)
    n, nper, trials = 6000, 3000, 300       # K = 3 Welch segments, as a 12 s hover at 500 Hz
    x = rng.standard_normal((n, trials))
    f, p = welch(x, fs=500.0, nperseg=nper, noverlap=nper // 2, detrend="linear", axis=0)
    thr = peak_threshold(3, nper // 2 + 1)
    hits = 0
    for j in range(trials):
        ks = find_peaks(p[:, j])[0]
        ks = ks[ks >= 2]
        hits += bool(np.any(p[ks, j] / local_floor(p[:, j], ks, f[1])[:, 0] >= thr))
    assert hits / trials <= 0.05, hits


def test_rotor_markers_alias_above_nyquist_and_outputs_agree():
    tab = _spinning(fs=200.0, duration_s=30.0)
    tab["rotor_speed_1_radps"] = 2 * np.pi * 130.0       # above the 100 Hz Nyquist frequency
    tab["rotor_speed_2_radps"] = 2 * np.pi * 40.0
    s = flight_spectra(tab, "synthetic")
    rot = {m.label: m for m in s.markers if m.label.startswith("rotor")}
    assert rot["rotor 1"].f_hz == pytest.approx(70.0) and "aliased" in rot["rotor 1"].note
    assert rot["rotor 2"].f_hz == pytest.approx(40.0) and rot["rotor 2"].note == ""
    d = s.as_dict()
    assert len(d["peaks"]) == len(s.peaks) == len(s.peak_frame())
    assert "position_error: no position or no logged reference" in s.notes
    assert "accelerometer (world)" in s.text()


def test_window_and_short_input_are_checked():
    from spinid.errors import LogError

    tab = _spinning(duration_s=10.0)
    with pytest.raises(LogError, match="too few for a spectrum"):
        flight_spectra(tab, "short.mcap", window_s=(3.0, 3.1))
    s = flight_spectra(tab, "x", window_s=(2.0, 8.0))
    assert s.window_s[0] >= 2.0 and s.window_s[1] <= 8.0


def _clean_hover(lever: bool, seed: int = 3):
    """A simulated 60 s hover of prototype II whose only body-fixed imperfection is (or is
    not) a 2 cm IMU lever arm the estimator does not compensate: the truth has no roll/pitch
    residual (c, A_v, B_omega rows x, y zero) and the IMU no biases, both of which are
    body-fixed too and would put their own line at the spin frequency."""
    from spinid.model.airframe import load_airframe
    from spinid.sim.models import truth_airframe
    from spinid.sim.runner import ScenarioSpec, run_scenario
    from spinid.sim.sensors import SensorConfig

    af = truth_airframe(load_airframe("II"))
    a = af.aero
    rows = {k: np.array(getattr(a, k), dtype=float) for k in
            ("residual_bias", "residual_velocity", "residual_rate")}
    for v in rows.values():
        v[:2] = 0.0
    af = af.with_aero(dataclasses.replace(a, **rows))
    sensors = SensorConfig(gyro_bias_radps=0.0, gyro_bias_walk_radps_sqrt_s=0.0,
                           accel_bias_mps2=0.0, accel_bias_walk_mps2_sqrt_s=0.0)
    spec = ScenarioSpec(af, trajectory="hover", duration_s=60.0, seed=seed, sensors=sensors,
                        imu_lever_arm_m=(0.02, 0.0, 0.0) if lever else (0.0, 0.0, 0.0),
                        lever_arm_compensated=not lever)
    return run_scenario(spec)


@pytest.fixture(scope="module")
def hovers(tmp_path_factory):
    from spinid.logs import read_log
    from spinid.sim.logwriter import write_log

    out = {}
    for lever in (True, False):
        path = tmp_path_factory.mktemp("hover") / f"lever_{lever}.mcap"
        write_log(_clean_hover(lever), path)
        out[lever] = read_log(path)            # the written log, as a user reads it
    return out


@pytest.mark.parametrize("signal", ["acceleration", "position_error"])
def test_uncompensated_lever_arm_peaks_at_the_heading_rate(hovers, signal):
    """Issue 23's peak test: the largest peak of the world-frame spectrum (x and y) lies
    within one bin of the heading rotation rate with the 2 cm lever arm; without it the PSD
    there is below 3 x its local floor."""
    spectra = {k: flight_spectra(t, f"lever {k}", window_s=(10.0, 60.0), segment_s=10.0)
               for k, t in hovers.items()}
    with_arm, without = spectra[True], spectra[False]
    heading = next(m.f_hz for m in with_arm.markers if m.label == "spin")
    for axis in ("x", "y"):
        peaks = [p for p in with_arm.peaks if (p.signal, p.frame, p.axis) ==
                 (signal, "world", axis)]
        top = max(peaks, key=lambda p: p.psd)
        assert abs(top.f_hz - heading) <= with_arm.resolution_hz, (top, heading)
        assert top.ratio_to_floor > 100
    heading0 = next(m.f_hz for m in without.markers if m.label == "spin")
    ratio = ratio_to_floor(without.spectrum(signal, "world"), heading0)
    assert np.all(ratio[:2] < 3.0), ratio
    assert not [p for p in without.peaks if p.signal == signal and p.frame == "world"
                and abs(p.f_hz - heading0) <= without.resolution_hz]
