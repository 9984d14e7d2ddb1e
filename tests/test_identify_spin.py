"""Steady spin rate Omega_z +- sigma and T_s = 2 pi / Omega_z over a steady-hover window."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
from test_identify_synth import PAPER_II, Noise, random_aero, simulate

from spinid.errors import IdentificationError
from spinid.identify import SpinRateEstimator, estimate_spin_rate
from spinid.logs import schema as S

AF = PAPER_II.with_aero(random_aero(np.random.default_rng(3), PAPER_II, spin_radps=6.0))
NO_GYRO_NOISE = dataclasses.replace(Noise(), gyro_radps=0.0)


@pytest.fixture(scope="module")
def spin_up_then_hover():
    """Hover from standstill in yaw: the spin-up must be excluded from the window. The same
    flight without gyro noise gives the true yaw rate."""
    kw = dict(seeds=[31], duration_s=28.0, hover=True, spin0_radps=0.0)
    (noisy,) = simulate(AF, **kw)
    (clean,) = simulate(AF, noise=NO_GYRO_NOISE, **kw)
    return noisy, clean


def _true_mean(clean: pd.DataFrame, window) -> float:
    t = clean[S.TIME].to_numpy()
    rows = (t >= window[0]) & (t <= window[1])
    return float(clean[S.ANGULAR_RATE[2]].to_numpy()[rows].mean())


def test_steady_spin_within_0_05_rad_s_and_spin_up_excluded(spin_up_then_hover):
    noisy, clean = spin_up_then_hover
    res = estimate_spin_rate(noisy)
    assert res.window[1] - res.window[0] == pytest.approx(12.0, abs=0.02)
    assert abs(res.omega_z_mean_radps - _true_mean(clean, res.window)) < 0.05
    t, wz = clean[S.TIME].to_numpy(), clean[S.ANGULAR_RATE[2]].to_numpy()
    settled = wz[t >= 8.0].mean()                     # long after the spin-up
    assert abs(res.omega_z_mean_radps - settled) < 0.05          # the settled rate, not the ramp
    assert res.window[0] >= t[np.argmax(wz > 0.95 * settled)]
    assert res.T_s_s == pytest.approx(2 * math.pi / res.omega_z_mean_radps)
    assert 0.0 < res.omega_z_std_radps < 0.5


def test_explicit_window_override(spin_up_then_hover):
    noisy, clean = spin_up_then_hover
    res = estimate_spin_rate(noisy, window=(20.0, 26.0))
    assert res.window[0] >= 20.0 and res.window[1] <= 26.0
    assert abs(res.omega_z_mean_radps - _true_mean(clean, res.window)) < 0.05
    with pytest.raises(IdentificationError, match="window 40:50 s holds 0 samples"):
        estimate_spin_rate(noisy, window=(40.0, 50.0))


def test_hover_window_found_after_a_lemniscate_segment(spin_up_then_hover):
    noisy, _ = spin_up_then_hover
    (fast,) = simulate(AF, seeds=[32], duration_s=15.0, speed_mps=4.0)
    hover = noisy.copy()
    hover[S.TIME] += fast[S.TIME].iloc[-1] + 0.01
    hover[S.SEGMENT] = 1
    both = pd.concat([fast, hover], ignore_index=True)
    both.attrs = noisy.attrs
    res = estimate_spin_rate(both)
    assert res.window[0] > fast[S.TIME].iloc[-1]
    with pytest.raises(IdentificationError, match="no 12 s steady-hover window .*--window"):
        estimate_spin_rate(fast)


def test_too_short_log_is_a_one_line_error(spin_up_then_hover):
    noisy, _ = spin_up_then_hover
    short = noisy[noisy[S.TIME] < 8.0]
    with pytest.raises(IdentificationError) as exc:
        estimate_spin_rate(short)
    msg = str(exc.value)
    assert "shorter than the 12 s steady-hover window" in msg and "\n" not in msg
    with pytest.raises(IdentificationError, match="missing column.*omega_b_z_radps"):
        estimate_spin_rate(noisy.drop(columns=[S.ANGULAR_RATE[2]]))


def test_estimator_face(spin_up_then_hover):
    noisy, _ = spin_up_then_hover
    est = SpinRateEstimator().fit(noisy)
    assert np.all(est.predict(noisy) == est.result_.omega_z_mean_radps)
    assert est.score(noisy) == 0.0
    assert est.result_.as_dict().keys() == {"omega_z_mean", "omega_z_std", "T_s", "window"}
