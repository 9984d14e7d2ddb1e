"""One posterior fitted to several measured rows; leave-one-out with intervals; the sweep's
labels; bad requests.

The synthetic rows are simulated with a KNOWN profile (an uncompensated IMU lever arm of
4 cm beside fixed latency/drag/rotor-noise settings) by real closed-loop runs at base seed 1;
the calibration's design flies base seed 0, so the recovery is not a replay of the same runs.
"""

import contextlib
import io
import json
import math

import pandas as pd
import pytest

from spinid.cli import main
from spinid.design.calibration import (
    FIXED,
    MeasuredRow,
    RunSettings,
    SearchSpace,
    fly_rows,
    measured_rows,
)
from spinid.design.executor import ExecutorConfig, TaskRunner
from spinid.design.plan import SweepPlan
from spinid.design.sweep import run_sweep
from spinid.errors import DesignError
from spinid.model.airframe import load_airframe
from spinid.model.yaw_damping import PrototypeYawLaw, YawDampingLaw
from spinid.sim.uncertainty import load_profile, save_profile

KNOWN = {**FIXED, "estimator_latency_s": 0.01, "drag_ratio": 2.5, "rotor_thrust_noise": 0.1,
         "command_delay_s": 0.0, "inertia_xz_kg_m2": 0.0}
JOBS = ExecutorConfig(jobs=2, progress=False)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """Rows of I, II, III at 5 m/s simulated with the known 4 cm lever arm (base seed 1),
    written as a measured table in the paper's layout."""
    truth = SearchSpace((), KNOWN).profile({"imu_lever_arm_x_m": 0.04})
    shells = [MeasuredRow(p, load_airframe(p), {"e_rmse_5_m": 1.0, "omega_z_mean_radps": 1.0})
              for p in ("I", "II", "III")]
    with TaskRunner(JOBS) as runner:
        sims = fly_rows(truth, shells, RunSettings(base_seed=1, hover_duration_s=14.0), runner)
    rows = [{"task": "lemniscate", "prototype": r.prototype, "alpha": r.alpha,
             "tau_n": (1 - r.alpha) / (1 + r.alpha),
             **{q: sims[r.prototype][q] for q in ("omega_z_mean_radps", "omega_z_std_radps",
                                                   "df_rms_5_n", "u95_5", "e_rmse_5_m")}}
            for r in shells]
    path = tmp_path_factory.mktemp("cal") / "measured.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


@pytest.fixture(scope="module")
def calibrated(synthetic, tmp_path_factory):
    """``calibrate-uncertainty --leave-one-out --json`` on the synthetic rows, searching the
    lever arm only (a small design: 3 inputs, 16 + 6 points of hover + 5 m/s runs, cached
    by recipe like any design)."""
    out = tmp_path_factory.mktemp("cal-out")
    fixed = [a for k, v in KNOWN.items() if k not in FIXED
             for a in ("--fix", f"{k}={v}")]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
            rc = main(["calibrate-uncertainty", "--measured", str(synthetic), "--prototype",
                   "I,II,III", "--search", "imu_lever_arm_x_m", *fixed, "--hover-duration",
                   "14", "--design-points", "16", "--design-test", "6", "--mcmc-steps", "600",
                   "--jobs", "2", "--no-progress", "--leave-one-out", "-o",
                   str(out / "p.toml"), "--report", str(out / "c.html"), "--history-csv",
                   str(out / "s.csv"), "--json"])
    return rc, out, buf.getvalue()


@pytest.mark.slow
def test_posterior_recovers_the_lever_arm_and_leave_one_out_has_intervals(
        synthetic, calibrated):
    rc, out, stdout = calibrated
    assert rc == 0
    doc = json.loads(stdout)
    lever = doc["posterior"]["imu_lever_arm_x_m"]
    assert lever["ci90"][0] <= 0.04 <= lever["ci90"][1], lever     # the truth is inside
    assert lever["ci90"][1] - lever["ci90"][0] < 0.08                # narrower than the prior
    loo = doc["leave_one_out"]
    assert [r["held_out"] for r in loo] == ["I", "II", "III"]
    measured = pd.read_csv(synthetic).set_index("prototype")
    for r in loo:
        assert set(r) >= {"held_out", "predicted", "measured", "log_ratio", "interval_90",
                          "inside", "posterior"}
        assert set(r["predicted"]) == {"e_rmse_5_m", "df_rms_5_n", "u95_5",
                                       "omega_z_mean_radps", "omega_z_std_radps", "T_s_s"}
        assert r["measured"]["e_rmse_5_m"] == measured.loc[r["held_out"], "e_rmse_5_m"]
        for q, (lo, hi) in r["interval_90"].items():
            assert lo <= r["predicted"][q] <= hi
            assert r["inside"][q] == (lo <= r["measured"][q] <= hi)
            assert r["log_ratio"][q] == pytest.approx(math.log(r["predicted"][q]
                                                               / r["measured"][q]))
    # rows from the model family itself: the held-out e_RMSE_5 lies inside its interval
    assert sum(r["inside"]["e_rmse_5_m"] for r in loo) >= 2
    prof = load_profile(out / "p.toml")
    assert prof.provenance["prototypes"] == ["I", "II", "III"]
    assert len(prof.provenance["leave_one_out"]) == 3
    assert isinstance(prof.yaw_law, PrototypeYawLaw) and len(prof.yaw_law.alphas) == 3
    assert prof.posterior["samples"]["parameters"][0] == "imu_lever_arm_x_m"
    html = (out / "c.html").read_text()
    assert "Leave-one-out" in html and "What explains each quantity" in html
    # the lever arm is the only searched mechanism: it carries the mechanisms' whole share
    explained = pd.DataFrame(doc["explained"])
    assert {"imu_lever_arm_x_m", "interaction", "discrepancy", "residual"} <= set(explained)
    assert (explained["interaction"].abs() < 1e-9).all()
    assert len(pd.read_csv(out / "s.csv")) > 100
    # the point estimate was confirmed with real runs of every row
    fit = pd.DataFrame(doc["fit"])
    assert fit["simulated_at_point"].notna().all()


def test_a_per_prototype_yaw_law_round_trips_and_interpolates(tmp_path):
    law = PrototypeYawLaw(3.979e-3, (0.5, 0.65, 0.75), (-0.1, 0.05, 0.0))
    prof = SearchSpace((), KNOWN).profile({}, law, name="t")
    back = load_profile(save_profile(prof, tmp_path / "p.toml"))
    assert back.yaw_law == law
    for a, v in zip(law.alphas, law.log_scales, strict=True):     # through every anchor
        assert law.at(a).b_n_m_s == pytest.approx(3.979e-3 * math.exp(v), rel=1e-6)
    far = law.scale(0.4 - 1.0)                                     # far away: the reference
    assert far == pytest.approx(1.0, abs=1e-6)
    assert min(law.scale(a) for a in law.alphas) <= law.scale(0.58) \
        <= max(law.scale(a) for a in law.alphas)


def test_sweep_labels_every_calibration_row_in_sample(tmp_path):
    law = YawDampingLaw("linear", b_n_m_s=3.6e-3)
    profile = SearchSpace((), KNOWN).profile({}, law, name="calibrated on prototypes I, II")
    profile = type(profile)(**{**profile.values}, yaw_law=law, name=profile.name,
                            provenance={"prototypes": ["I", "II"], "method": "test",
                                        "targets": {"I": {"e_rmse_5_m": 0.241},
                                                    "II": {"e_rmse_5_m": 0.151}}})
    profile = load_profile(save_profile(profile, tmp_path / "p.toml"))
    plan = SweepPlan(load_airframe("II"), (0.5, 0.75), (5.0,), **{"hover_duration_s": 14.0,
                                                                  "flight_duration_s": 6.0})
    res = run_sweep(plan, executor=ExecutorConfig(jobs=1, progress=False), gates=False,
                    uncertainty=profile)
    cmp = res.comparison.set_index(["prototype", "quantity"])["basis"]
    assert cmp[("I", "e_rmse_5_m")] == "calibrated"
    assert cmp[("III", "e_rmse_5_m")] == "out-of-sample"
    assert cmp[("I", "omega_z_mean_radps")] == "calibrated"
    assert res.truth_spin_model.law == law
    assert "in-sample" in res.calibration_statement()
    assert res.to_json()["selection_intervals"]
    assert res.study is None and "no posterior" in res.study_note


def test_bad_calibration_requests_are_one_line_errors(tmp_path, capsys):
    with pytest.raises(DesignError, match="no lemniscate row"):
        measured_rows(["IV"])
    for args, what in ((["--prototype", "IV"], "IV"), (["--search", "nope"], "--search"),
                       (["--fix", "drag_ratio"], "--fix"),
                       (["--fix", "command_delay_s=x"], "--fix"),
                       (["--design-points", "3"], "--design-points"),
                       (["--mcmc-steps", "10"], "--mcmc-steps")):
        rc = main(["calibrate-uncertainty", *args, "-o", str(tmp_path / "p.toml")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and what in err and "\n" not in err, (args, err)
    assert not (tmp_path / "p.toml").exists()


def test_a_hover_that_never_settles_is_reported_with_flagged_gyro_statistics():
    """Prototype I (11 rad/s) with 30 ms estimator latency: the yaw-lag rotates its tilt
    plan by ~0.35 rad and the hover keeps oscillating, so the spin-rate estimator finds no
    steady window; the run still reports finite, flagged spin figures."""
    from spinid.design.plan import HOVER, RunKey, RunTask
    from spinid.design.runs import run_task
    from spinid.sim.uncertainty import UncertaintyProfile

    task = RunTask(RunKey(HOVER, 0.5, 0.0, 0), load_airframe("I"), 12.5, 7, 12.0)
    steady = run_task(task)
    assert "steady" not in steady.spin
    shaky = run_task(task, UncertaintyProfile(estimator_latency_s=0.03))
    assert shaky.spin["steady"] is False
    assert shaky.spin["omega_z_std_radps"] > 10 * steady.spin["omega_z_std_radps"]
    assert math.isclose(shaky.spin["T_s_s"], 2 * math.pi / abs(shaky.spin["omega_z_mean_radps"]))
