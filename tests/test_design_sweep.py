"""End-to-end alpha sweeps on the closed-loop simulator (short runs; full sweep is slow)."""

import json

import numpy as np
import pandas as pd
import pytest

from spinid.cli import main
from spinid.design.executor import ExecutorConfig
from spinid.design.plan import SweepPlan
from spinid.design.sweep import run_sweep
from spinid.model.airframe import load_airframe

PROTOTYPE_ALPHAS = (0.5, 0.65, 0.75)


def short_plan(alphas=PROTOTYPE_ALPHAS, speeds=(5.0,)):
    """Hovers of 13 s (12 s window) and 8 s flights (5 s speed ramp + 3 s at speed)."""
    return SweepPlan(load_airframe("II"), alphas, speeds, hover_duration_s=13.0,
                     flight_duration_s=8.0)


@pytest.fixture(scope="module")
def serial():
    return run_sweep(short_plan(), executor=ExecutorConfig(jobs=1))


def test_table_physics_and_selection(serial):
    lem = serial.table[serial.table["task"] == "lemniscate"].set_index("alpha")
    a = lem.index.to_numpy()
    np.testing.assert_allclose(lem["tau_n"], (1 - a) / (1 + a), rtol=0, atol=1e-14)
    # spin rate measured by the estimator on the simulated hovers: decreasing in alpha,
    # and close to the truth law's steady rate of eq. (3)
    assert np.all(np.diff(lem["omega_z_mean_radps"]) < 0)
    np.testing.assert_allclose(lem["omega_z_mean_radps"], lem["omega_z_model_radps"], rtol=0.08)
    np.testing.assert_allclose(lem["T_s_s"], 2 * np.pi / lem["omega_z_mean_radps"])
    # the front rotor carries alpha m g / (1 + alpha): utilisation rises with alpha
    assert np.all(np.diff(lem["u95_5"]) > 0)
    assert np.all(lem["refresh_period_s"] == lem["T_s_s"])
    assert np.all(lem["swept_vfov_deg"] == 109.0)
    sel = serial.selection
    assert sel.alpha in PROTOTYPE_ALPHAS and f"Selected alpha = {sel.alpha:g}" in sel.reason
    gates = serial.table[serial.table["task"] == "gates"]
    assert list(gates["alpha"]) == [sel.alpha]
    comp = serial.comparison
    assert set(comp["prototype"]) == {"I", "II", "III"}
    basis = comp.set_index(["task", "prototype", "quantity"])["basis"]
    assert basis[("lemniscate", "II", "omega_z_mean_radps")] == "calibrated"
    assert basis[("lemniscate", "I", "omega_z_mean_radps")] == "calibrated"
    assert basis[("lemniscate", "III", "e_rmse_5_m")] == "out-of-sample"
    # the truth law is fitted to all three measured hover rates (one parameter, linear): each
    # hover settles within the law's own least-squares miss of its measured rate (II: 7.52
    # against 8.20 rad/s) plus 5 %
    law = serial.truth_spin_model.law
    for alpha, measured in ((0.5, 11.03), (0.65, 8.20), (0.75, 4.69)):
        own = abs(np.log(serial.truth_spin_model.predict(alpha) / measured))
        assert abs(np.log(lem.loc[alpha, "omega_z_mean_radps"] / measured)) < own + 0.05, law


def test_identical_results_for_1_and_2_workers(serial):
    parallel = run_sweep(short_plan(), executor=ExecutorConfig(jobs=2))
    pd.testing.assert_frame_equal(serial.table, parallel.table, check_exact=True)
    assert serial.selection == parallel.selection
    assert list(serial.outcomes) == list(parallel.outcomes)
    assert [o.seed for o in serial.outcomes.values()] == \
        [o.seed for o in parallel.outcomes.values()]


def test_cli_json_csv_and_report(tmp_path, capsys):
    out, rep = tmp_path / "sweep.csv", tmp_path / "sweep.html"
    rc = main(["sweep-alpha", "--alpha", "0.5,0.75", "--speeds", "4,5", "--duration", "8",
               "--hover-duration", "13", "--jobs", "2", "--no-gates", "-o", str(out),
               "--report", str(rep), "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert [r["alpha"] for r in doc["rows"]] == [0.5, 0.75] and doc["gates"] == []
    row = doc["rows"][0]
    for key in ("tau_n", "omega_z_mean", "omega_z_std", "T_s", "df_rms_5", "u95_5"):
        assert np.isfinite(row[key])
    assert set(row["e_rmse"]) == {"4", "5"}
    assert doc["selected_alpha"] in (0.5, 0.75) and "Selected alpha" in doc["reason"]
    table = pd.read_csv(out)
    assert list(table["alpha"]) == [0.5, 0.75]
    assert table["e_rmse_5_m"].tolist() == pytest.approx([r["e_rmse"]["5"] for r in doc["rows"]])
    html = rep.read_text()
    for section in ("Sweep table", "Selection", "Spin rate", "Comparison with the paper"):
        assert section in html


@pytest.mark.slow
def test_default_sweep_on_a_local_dask_cluster_matches_processes(tmp_path):
    distributed = pytest.importorskip("distributed")
    plan = SweepPlan(load_airframe("II"), PROTOTYPE_ALPHAS, (2.0, 3.0, 4.0, 5.0))
    local = run_sweep(plan, executor=ExecutorConfig(jobs=2))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        dask = run_sweep(plan, executor=ExecutorConfig(kind="dask",
                                                       scheduler=cluster.scheduler_address))
    pd.testing.assert_frame_equal(local.table, dask.table, check_exact=True)
    lem = local.table[local.table["task"] == "lemniscate"]
    assert np.all(np.diff(lem["omega_z_mean_radps"]) < 0)
    assert np.all(np.diff(lem["u95_5"]) > 0)
    assert len(local.outcomes) == 3 + 12 + 4


def test_one_yaw_damping_truth_for_simulate_sweep_and_datasets():
    """Issue 11 item 6: without a profile the sweep's truth law is the one ``spinid simulate``
    and the datasets fly (fitted to every measured hover rate); the shipped default profile
    carries the same rates' law re-fitted with its mechanisms present, and the sweep uses it."""
    from spinid.design.spin_model import paper_prototypes
    from spinid.design.sweep import resolve_uncertainty, truth_yaw_model
    from spinid.model.yaw_damping import calibrated_yaw_law
    from spinid.sim.runner import ScenarioSpec
    from spinid.sim.uncertainty import DEFAULT

    base = load_airframe("II")
    bare = truth_yaw_model(base, DEFAULT, "auto", paper_prototypes()).law
    assert bare == calibrated_yaw_law().law == ScenarioSpec(base).resolved_yaw_law()
    profile = resolve_uncertainty("calibrated")
    assert tuple(profile.provenance["prototypes"]) == paper_prototypes()
    assert truth_yaw_model(base, profile, "auto", paper_prototypes()).law == profile.yaw_law
    assert profile.yaw_law.kind == "by_alpha"                     # one coefficient per alpha
    assert all(profile.yaw_law.at(a).kind == bare.kind for a in (0.5, 0.65, 0.75))
