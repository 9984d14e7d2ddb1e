"""The simulator's emulator: closed form = scikit-learn, the design and its cache, and the
emulator against real closed-loop runs on held-out design points."""

import math

import numpy as np
import pandas as pd
import pytest

from spinid.design.emulator import (
    ALPHA,
    HOVER_OUTPUTS,
    YAW_SCALE,
    DesignSpec,
    Emulator,
    Input,
    design_runs,
    fit_emulator,
    mechanism_inputs,
)
from spinid.design.executor import ExecutorConfig


def _synthetic(n: int, seed: int, split: str) -> pd.DataFrame:
    """A design whose 'runs' are a known smooth function of two inputs plus 2 % noise."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.4, 0.9, n)
    s = rng.uniform(0.6, 1.4, n)
    df = pd.DataFrame({"split": split, ALPHA: a, YAW_SCALE: s, "diverged": False})
    for k, q in enumerate(QUANTITIES):
        df[q] = np.exp(-1.0 + 0.5 * k * a + np.sin(3 * a) * s + 0.02 * rng.standard_normal(n))
    return df


INPUTS = (Input(ALPHA, 0.4, 0.9), Input(YAW_SCALE, 0.6, 1.4))
QUANTITIES = ("e_rmse_5_m", "u95_5", *HOVER_OUTPUTS)


def test_closed_form_prediction_is_scikit_learns():
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    runs = _synthetic(40, 0, "train")
    emu = fit_emulator(runs, INPUTS)
    gp = emu.gps["e_rmse_5_m"]
    kernel = (ConstantKernel(gp.amplitude, "fixed") * Matern(gp.length, "fixed", nu=2.5)
              + WhiteKernel(gp.noise, "fixed"))
    ref = GaussianProcessRegressor(kernel, optimizer=None).fit(
        gp.x, (gp.y - gp.y_mean) / gp.y_sd)
    u = np.random.default_rng(1).uniform(size=(25, 2))
    mean, sd = gp.predict(u)
    m_ref, s_ref = ref.predict(u, return_std=True)
    np.testing.assert_allclose(mean, gp.y_mean + gp.y_sd * m_ref, rtol=0, atol=1e-8)
    # sklearn's std includes the white noise; ours is the latent one (noise_sd apart)
    np.testing.assert_allclose(np.sqrt(sd ** 2 + gp.noise_sd ** 2), gp.y_sd * s_ref,
                               rtol=1e-6)


def test_fit_recovers_a_known_function_within_its_stated_error_and_round_trips():
    runs = pd.concat([_synthetic(60, 0, "train"), _synthetic(30, 5, "test")],
                     ignore_index=True)
    emu = fit_emulator(runs, INPUTS)
    for q, err in emu.held_out.items():
        assert err["rms_log_error"] < 0.05, (q, err)         # noise is 0.02 in log units
        assert err["coverage_90"] >= 0.8, (q, err)
        assert err["seed_sd_log"] == pytest.approx(0.02, abs=0.012), q
    again = Emulator.from_dict(emu.to_dict())
    x = runs[[ALPHA, YAW_SCALE]].to_numpy()
    for q in QUANTITIES:
        np.testing.assert_array_equal(again.predict(x)[0][q], emu.predict(x)[0][q])


def test_coarse_mechanisms_are_held_and_the_design_is_deterministic():
    from spinid.design.calibration import SEARCH

    mech, held = mechanism_inputs(SEARCH)
    assert {m.name for m in mech} | set(held) == {p.name for p in SEARCH}
    spec = DesignSpec(mech, held, n_train=16, n_test=4)
    a, b = spec.points(), spec.points()
    pd.testing.assert_frame_equal(a, b)
    assert (a["split"] == "train").sum() == 16 and (a["split"] == "test").sum() == 4
    for m in mech:                         # inside the bounds, on the mechanism's grid
        v = a[m.name].to_numpy()
        assert v.min() >= m.lower and v.max() <= m.upper
        np.testing.assert_allclose(v / m.quantum, np.round(v / m.quantum), atol=1e-6)
    assert spec.key() != DesignSpec(mech, held, n_train=16, n_test=4, seed=1).key()


@pytest.mark.slow
def test_emulator_matches_the_simulator_on_held_out_design_points(tmp_path, monkeypatch):
    """A small real design (alpha, yaw scale, drag ratio; 24 + 8 points of closed-loop
    runs): on the held-out points the emulator's 90 % interval of one run holds the
    simulated value for most points and its RMS log error is what it states."""
    monkeypatch.setenv("SPINID_CACHE_DIR", str(tmp_path))
    spec = DesignSpec((Input("drag_ratio", 0.5, 4.0, 0.05),), {"estimator_latency_s": 0.01},
                      n_train=24, n_test=8, hover_duration_s=14.0, speeds_mps=(5.0,))
    runs = design_runs(spec, ExecutorConfig(jobs=2, progress=False))
    assert len(runs) == 32
    again = design_runs(spec, ExecutorConfig(jobs=1, progress=False))   # from the cache
    pd.testing.assert_frame_equal(runs, again)
    emu = fit_emulator(runs, spec.inputs)
    for q in ("e_rmse_5_m", "u95_5", "omega_z_mean_radps"):
        err = emu.held_out[q]
        assert err["coverage_90"] >= 0.6, (q, err)
        assert err["rms_log_error"] < 0.15, (q, err)
    assert math.isfinite(emu.held_out["df_rms_5_n"]["rms_log_error"])
