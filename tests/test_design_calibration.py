"""One uncertainty profile fitted to several measured rows; leave-one-out; the sweep's labels.

The synthetic rows are simulated with a KNOWN profile (an uncompensated IMU lever arm of
4 cm beside fixed latency/drag/rotor-noise settings) and base seed 1; calibration flies
base seed 0, so sensor noise and turbulence-free seed differences separate the two and the
recovery is not a replay of the same runs.
"""

import json
import math

import numpy as np
import pandas as pd
import pytest

from spinid.cli import main
from spinid.design.calibration import (
    FIXED,
    LAW_TOLERANCE,
    LOG_SD,
    Evaluator,
    MeasuredRow,
    Parameter,
    RunSettings,
    SearchSpace,
    calibrate,
    data_loss,
    measured_law,
    measured_rows,
    mechanism_torque,
    predict_row,
    refit_law,
)
from spinid.design.executor import ExecutorConfig
from spinid.design.plan import SweepPlan
from spinid.design.sweep import run_sweep
from spinid.errors import DesignError
from spinid.model.airframe import load_airframe
from spinid.model.allocation import residual_yaw_torque
from spinid.model.yaw_damping import YawDampingLaw
from spinid.sim.uncertainty import load_profile, save_profile

SHORT = {"hover_duration_s": 14.0, "flight_duration_s": 6.0}
KNOWN = {**FIXED, "estimator_latency_s": 0.01, "drag_ratio": 2.5, "rotor_thrust_noise": 0.1}
LEVER = Parameter("imu_lever_arm_x_m", -0.08, 0.08, 0.0, 1.0, 0.04, 0.01,
                  "test: flat prior, so the data alone decide")
JOBS = ExecutorConfig(jobs=2, progress=False)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """Rows of I, II, III at 5 m/s simulated with the known 4 cm lever arm (base seed 1),
    written as a measured table in the paper's layout."""
    truth = SearchSpace((), KNOWN).profile({"imu_lever_arm_x_m": 0.04})
    rows = []
    for p in ("I", "II", "III"):
        shell = MeasuredRow(p, load_airframe(p), {"e_rmse_5_m": 1.0, "omega_z_mean_radps": 1.0})
        sim = predict_row(truth, shell, RunSettings(base_seed=1, **SHORT), JOBS)
        rows.append({"task": "lemniscate", "prototype": p, "alpha": shell.alpha,
                     "tau_n": (1 - shell.alpha) / (1 + shell.alpha), **sim})
    path = tmp_path_factory.mktemp("cal") / "measured.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


@pytest.mark.slow
def test_calibration_recovers_a_known_lever_arm_from_simulated_rows(synthetic):
    rows = measured_rows(["I", "II"], synthetic)
    res = calibrate(rows, SearchSpace((LEVER,), KNOWN), RunSettings(**SHORT), JOBS,
                    max_evaluations=6, max_passes=2)
    # the search grid's final step is 2 cm: recovery within one step of the truth (4 cm)
    assert res.profile.imu_lever_arm_x_m == pytest.approx(0.04, abs=0.02)
    assert res.profile.lever_arm_compensated is False
    at_zero = next(e for e in res.history if e.point["imu_lever_arm_x_m"] == 0.0)
    assert res.best.data_loss < at_zero.data_loss
    # the law iterated to its fixed point holds the measured (synthetic) hover rates although
    # the lever arm's yaw torque grows with the spin: within the iteration's tolerance plus
    # the seed-to-seed spread of a 12 s hover mean
    for r in rows:
        sim = res.best.simulated[r.prototype]["omega_z_mean_radps"]
        assert sim == pytest.approx(r.values["omega_z_mean_radps"], rel=0.05)
    prov = res.profile.provenance
    assert prov["prototypes"] == ["I", "II"] and "in-sample" in prov["calibrated_against"]
    assert set(prov["targets"]) == {"I", "II"}
    assert "calibrated on prototypes I, II" in res.text()


@pytest.mark.slow
def test_leave_one_out_json_layout_and_held_out_predictions(synthetic, tmp_path, capsys):
    out = tmp_path / "profile.toml"
    rc = main(["calibrate-uncertainty", "--measured", str(synthetic), "--prototype",
               "I,II,III", "--search", "imu_lever_arm_x_m", "--fix", "estimator_latency_s=0.01",
               "--fix", "drag_ratio=2.5", "--fix", "rotor_thrust_noise=0.1",
               "--max-evaluations", "2", "--passes", "1", "--hover-duration", "14",
               "--duration", "6", "--jobs", "2", "--no-progress", "--leave-one-out",
               "-o", str(out), "--report", str(tmp_path / "c.html"), "--json"])
    assert rc == 0, capsys.readouterr().err
    doc = json.loads(capsys.readouterr().out)
    loo = doc["leave_one_out"]
    assert [r["held_out"] for r in loo] == ["I", "II", "III"]
    measured = pd.read_csv(synthetic).set_index("prototype")
    for r in loo:
        assert set(r) >= {"held_out", "predicted", "measured", "log_ratio"}
        assert set(r["predicted"]) == {"e_rmse_5_m", "df_rms_5_n", "u95_5",
                                       "omega_z_mean_radps", "omega_z_std_radps", "T_s_s"}
        assert r["measured"]["e_rmse_5_m"] == measured.loc[r["held_out"], "e_rmse_5_m"]
        for q, lr in r["log_ratio"].items():
            assert lr == pytest.approx(math.log(r["predicted"][q] / r["measured"][q]))
        # the synthetic table comes from the model family itself: held-out e_RMSE_5 is
        # predicted within the x1.3 (seed noise and a 2-row yaw law remain)
        assert abs(r["log_ratio"]["e_rmse_5_m"]) < math.log(1.3)
    prof = load_profile(out)
    assert prof.provenance["prototypes"] == ["I", "II", "III"]
    assert len(prof.provenance["leave_one_out"]) == 3 and prof.yaw_law is not None
    assert "Leave-one-out" in (tmp_path / "c.html").read_text()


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


def test_loss_and_law_refit():
    row = MeasuredRow("II", load_airframe("II"), {"e_rmse_5_m": 0.151, "u95_5": 0.834,
                                                  "omega_z_mean_radps": 8.2})
    hit = {"e_rmse_5_m": 0.151, "u95_5": 0.834, "omega_z_mean_radps": 8.2}
    assert data_loss({"II": hit}, [row]) == 0.0
    doubled = data_loss({"II": {**hit, "e_rmse_5_m": 0.302}}, [row])
    assert doubled == pytest.approx((math.log(2) / LOG_SD) ** 2)
    # the hover rate is in the loss: a hover settling at half the measured rate costs as much
    halved = data_loss({"II": {**hit, "omega_z_mean_radps": 4.1}}, [row])
    assert halved == pytest.approx(doubled)
    assert data_loss({"II": {**hit, "e_rmse_5_m": float("nan")}}, [row]) == math.inf
    law = YawDampingLaw("linear", b_n_m_s=4e-3)
    # a hover that settled 20 % fast under `law` carries an extra yaw torque D(1.2 W) - tau_res;
    # the re-fitted law balances eq. (3) plus that torque at the measured rate W
    tau = residual_yaw_torque(row.airframe)
    new = refit_law("linear", [row], [[(1.2 * 8.2, law.torque(1.2 * 8.2) - tau)]])
    assert new.kind == "linear"
    assert new.torque(8.2) == pytest.approx(law.torque(1.2 * 8.2), rel=1e-9)
    # two samples: the secant through them (exact for a torque linear in the rate)
    samples = [(6.0, 1e-3 + 2e-4 * 6.0), (12.0, 1e-3 + 2e-4 * 12.0)]
    assert mechanism_torque(samples, 8.2) == pytest.approx(1e-3 + 2e-4 * 8.2, rel=1e-12)
    assert mechanism_torque(samples[:1], 8.2) == samples[0][1]


def test_yaw_law_fixed_point_holds_the_rates_where_one_step_misses():
    """An analytic plant whose mechanism torque grows with the square of the spin
    (``D(W) = tau_res + c W^2`` at equilibrium): the iterated re-fit settles every row within
    the tolerance, the first re-fit (the former one-step law) does not."""
    rows = measured_rows(["I", "II", "III"])
    tau = np.array([residual_yaw_torque(r.airframe) for r in rows])
    measured = np.array([r.values["omega_z_mean_radps"] for r in rows])
    c = 6e-5                                                # N m s^2

    def settle(law):
        # b W = tau + c W^2, the stable (smaller) root; none: the spin runs away (30 rad/s)
        b, disc = law.b_n_m_s, law.b_n_m_s ** 2 - 4 * c * tau
        return np.where(disc > 0, (b - np.sqrt(np.maximum(disc, 0.0))) / (2 * c), 30.0)

    ev = Evaluator(rows, SearchSpace((), KNOWN), RunSettings(), runner=None)
    flown = []

    def hover_rates(points, laws):
        flown.extend(laws.values())
        return {i: settle(law) for i, law in laws.items()}

    ev._hover_rates = hover_rates
    law = ev.refit([{}])[0]
    assert law == flown[-1] and 2 < len(flown) <= 5
    # the fixed point of a one-parameter law over three rows is its least-squares compromise:
    # the miss left is the law's own (the bare law's, with no mechanism), not the iteration's
    bare = measured_law(rows)
    bare_miss = np.abs(np.log(bare.steady_rate(tau) / measured))
    assert np.all(np.abs(np.log(settle(law) / measured)) < bare_miss + 2 * LAW_TOLERANCE)
    one_step = np.abs(np.log(settle(flown[1]) / measured))
    assert np.max(one_step) > np.max(bare_miss) + 0.1


def test_bad_calibration_requests_are_one_line_errors(tmp_path, capsys):
    with pytest.raises(DesignError, match="no lemniscate row"):
        measured_rows(["IV"])
    for args, what in ((["--prototype", "IV"], "IV"), (["--search", "nope"], "--search"),
                       (["--fix", "drag_ratio"], "--fix"),
                       (["--fix", "command_delay_s=x"], "--fix")):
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
