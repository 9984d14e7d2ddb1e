"""Uncertainty calibration against one measured row, and the sweep's labelling of it."""

import json
import math

import pytest

from spinid.cli import main
from spinid.design.calibration import (
    TARGETS,
    CalibrationGrid,
    calibrate_uncertainty,
    calibration_loss,
    target_row,
)
from spinid.design.executor import ExecutorConfig
from spinid.design.plan import SweepPlan
from spinid.design.sweep import run_sweep
from spinid.errors import DesignError, SpinidError
from spinid.model.airframe import load_airframe
from spinid.sim.uncertainty import load_profile, save_profile


def test_loss_is_zero_at_the_target_and_symmetric_in_log_space():
    target = target_row("II")
    assert target.pop("alpha") == 0.65
    assert set(target) == set(TARGETS)
    assert calibration_loss(target, target) == 0.0
    up = {q: 2 * v for q, v in target.items()}
    down = {q: v / 2 for q, v in target.items()}
    assert calibration_loss(up, target) == pytest.approx(math.log(2) ** 2)
    assert calibration_loss(up, target) == pytest.approx(calibration_loss(down, target))
    assert calibration_loss({**target, "u95_5": float("nan")}, target) == math.inf
    assert calibration_loss({}, target) == math.inf


def test_bad_targets_and_grids_are_errors():
    with pytest.raises(DesignError, match="no lemniscate row"):
        target_row("IV")
    with pytest.raises(DesignError, match="no value for turbulence_mps"):
        CalibrationGrid(turbulence_mps=())
    with pytest.raises(SpinidError, match="multiple of the inner-loop period"):
        CalibrationGrid(estimator_latency_s=(0.003,))


@pytest.fixture(scope="module")
def tiny():
    """Two grid points, short runs: drag as identified vs three times it."""
    grid = CalibrationGrid((0.004,), (0.0,), (1.0, 3.0))
    return calibrate_uncertainty("II", grid, flight_duration_s=7.0, hover_duration_s=12.5,
                                 executor=ExecutorConfig(jobs=1, progress=False))


def test_tiny_calibration_picks_the_point_nearer_the_measured_row(tiny):
    g = tiny.grid.set_index("drag_ratio")
    assert list(g.index) == [1.0, 3.0]
    # identified drag leaves centimetre-level errors far below the measured 5-15 cm
    assert g.loc[3.0, "e_rmse_5_m"] > 2 * g.loc[1.0, "e_rmse_5_m"]
    assert g.loc[3.0, "loss"] < g.loc[1.0, "loss"]
    assert tiny.profile.drag_ratio == 3.0
    prov = tiny.profile.provenance
    assert prov["prototype"] == "II" and "ONLY" in prov["calibrated_against"]
    assert prov["loss"] == pytest.approx(g.loc[3.0, "loss"])
    assert prov["targets"]["e_rmse_5_m"] == 0.151
    assert "calibrated on prototype II" in tiny.text()


def test_sweep_labels_the_calibrated_row_in_sample_and_the_others_out(tiny, tmp_path):
    path = save_profile(tiny.profile, tmp_path / "p.toml")
    profile = load_profile(path)
    plan = SweepPlan(load_airframe("II"), (0.5, 0.65), (5.0,), hover_duration_s=12.5,
                     flight_duration_s=7.0)
    res = run_sweep(plan, executor=ExecutorConfig(jobs=1, progress=False), gates=False,
                    uncertainty=profile)
    cmp = res.comparison.set_index(["prototype", "quantity"])["basis"]
    for q in ("e_rmse_5_m", "u95_5", "df_rms_5_n", "omega_z_std_radps"):
        assert cmp[("II", q)] == "calibrated"
        assert cmp[("I", q)] == "out-of-sample"
    assert "out-of-sample predictions" in res.calibration_statement()
    assert "Uncertainty profile: calibrated on prototype II" in res.text()
    doc = res.to_json()
    assert doc["uncertainty"]["drag_ratio"] == 3.0
    assert doc["uncertainty"]["provenance"]["prototype"] == "II"


def test_cli_bad_uncertainty_arguments_are_one_line_errors(tmp_path, capsys):
    rc = main(["sweep-alpha", "--uncertainty", str(tmp_path / "none.toml"),
               "-o", str(tmp_path / "s.csv")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--uncertainty" in err and "not found" in err and "\n" not in err
    rc = main(["calibrate-uncertainty", "--drag-ratio", "1,x", "-o", str(tmp_path / "p.toml")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--drag-ratio" in err and "\n" not in err
    rc = main(["calibrate-uncertainty", "--latency-ms", "3", "-o", str(tmp_path / "p.toml")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "inner-loop period" in err and "\n" not in err
    assert not (tmp_path / "p.toml").exists()


def test_cli_writes_profile_and_grid_csv(tmp_path, capsys):
    out, csv = tmp_path / "p.toml", tmp_path / "grid.csv"
    rc = main(["calibrate-uncertainty", "--latency-ms", "4", "--turbulence", "0",
               "--drag-ratio", "2", "--duration", "6", "--hover-duration", "12.5",
               "--jobs", "1", "--no-progress", "-o", str(out), "--grid-csv", str(csv)])
    assert rc == 0, capsys.readouterr().err
    prof = load_profile(out)
    assert prof.values == {"estimator_latency_s": 0.004, "turbulence_mps": 0.0,
                           "drag_ratio": 2.0}
    assert prof.provenance["n_grid_points"] == 1
    assert csv.read_text().startswith("estimator_latency_s,turbulence_mps,drag_ratio,")
    assert "wrote" in capsys.readouterr().out
    json.dumps(prof.provenance)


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


def test_grid_spans_the_optional_axes_only_when_asked():
    plain = CalibrationGrid((0.004, 0.03), (0.0,), (1.0,))
    assert set(plain.as_dict()) == {"estimator_latency_s", "turbulence_mps", "drag_ratio"}
    assert all(p.attitude_latency_s is None and p.rotor_thrust_noise == 0.0
               for p in plain.profiles())
    grid = CalibrationGrid((0.03,), (0.0,), (2.5,), (0.004,), (0.05, 0.1))
    points = grid.profiles()
    assert [(p.attitude_latency_s, p.rotor_thrust_noise) for p in points] == [(0.004, 0.05),
                                                                             (0.004, 0.1)]
    assert grid.as_dict()["rotor_thrust_noise"] == [0.05, 0.1]
    with pytest.raises(SpinidError, match="multiple of the inner-loop period"):
        CalibrationGrid(attitude_latency_s=(0.005,))
    with pytest.raises(DesignError, match="no value for rotor_thrust_noise"):
        CalibrationGrid(rotor_thrust_noise=())
