"""``spinid metrics``: Table II quantities of simulated logs equal the simulator's own."""

import json

import numpy as np
import pandas as pd
import pytest

from spinid.cli import main
from spinid.design.compare import PAPER_TABLE
from spinid.identify.spin import estimate_spin_rate
from spinid.model.airframe import load_airframe
from spinid.sim.logwriter import write_log
from spinid.sim.models import truth_airframe
from spinid.sim.runner import ScenarioSpec, run_scenario
from spinid.validate.flight_metrics import measured_table, merge_into


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """Prototype I: a hover and lemniscates (ramp + one lap) at 2 and 4 m/s, as MCAP logs."""
    d = tmp_path_factory.mktemp("metrics")
    truth = truth_airframe(load_airframe("I"))
    runs = {}
    for name, traj, v, dur in (("hover", "hover", 0.0, 14.0), ("lem2", "lemniscate", 2.0, None),
                               ("lem4", "lemniscate", 4.0, None)):
        res = run_scenario(ScenarioSpec(truth, trajectory=traj, speed_mps=v, duration_s=dur,
                                        seed=7))
        write_log(res, d / f"{name}.mcap")
        runs[name] = res
    return d, runs


def test_metrics_of_simulated_logs_equal_the_simulators(flown, capsys):
    d, runs = flown
    out = d / "measured.csv"
    rc = main(["metrics", str(d / "hover.mcap"), str(d / "lem2.mcap"), str(d / "lem4.mcap"),
               "--airframe", "I", "-o", str(out), "--report", str(d / "m.html"), "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    row = doc["row"]
    # The logs hold what the simulator's metrics read (odometry, reference, commands, rotor
    # speeds) on the same time base; the only difference is the window start: the simulator
    # knows its ramp ends at max(2, v) s, the log's reference is seen to move after
    # ~0.03 s, so a few hundredths of a second shift the window (< 1 % of it).
    for v in (2, 4):
        sim = runs[f"lem{v}"].metrics
        assert row[f"e_rmse_{v}_m"] == pytest.approx(sim["e_rmse_m"], rel=0.02)
    sim4 = runs["lem4"].metrics
    assert row["df_rms_4_n"] == pytest.approx(sim4["df_rms_n"], rel=0.01)
    assert row["u95_4"] == pytest.approx(sim4["u95"], rel=0.005)
    spin = estimate_spin_rate(runs["hover"].table)      # what the sweep reports for a hover
    assert row["omega_z_mean_radps"] == pytest.approx(spin.omega_z_mean_radps, abs=0.02)
    assert row["omega_z_std_radps"] == pytest.approx(spin.omega_z_std_radps, abs=0.01)
    assert row["T_s_s"] == pytest.approx(spin.T_s_s, rel=0.005)
    assert row["prototype"] == "I" and row["alpha"] == 0.5
    table = pd.read_csv(out)
    paper = pd.read_csv(PAPER_TABLE, comment="#")
    # the paper file's layout, with its criterion speed (5) replaced by the highest flown (4)
    layout = [c.replace("_5", "_4") for c in paper.columns if c not in ("e_rmse_3_m",
                                                                        "e_rmse_4_m")]
    assert list(table.columns) == layout
    assert (d / "m.html").read_text().count("Measured table") >= 1


def test_reference_file_replaces_a_logged_reference(flown, tmp_path, capsys):
    d, runs = flown
    truth = runs["lem2"].truth
    ref = tmp_path / "ref.csv"
    pd.DataFrame({"t_s": truth["t_s"], "x": truth["ref_pos_w_x_m"], "y": truth["ref_pos_w_y_m"],
                  "z": truth["ref_pos_w_z_m"] + 0.1}).to_csv(ref, index=False)
    assert main(["metrics", str(d / "lem2.mcap"), "--airframe", "I", "--reference", str(ref),
                 "--json"]) == 0
    row = json.loads(capsys.readouterr().out)["row"]
    # a reference 10 cm higher: the error is the 10 cm offset and the tracking error combined
    e_logged = runs["lem2"].metrics["e_rmse_m"]
    assert row["e_rmse_2_m"] > 0.1 - e_logged and row["e_rmse_2_m"] < 0.1 + 2 * e_logged


def test_bad_reference_file_is_one_line(flown, tmp_path, capsys):
    d, _ = flown
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,a\n0,1\n1,2\n")
    assert main(["metrics", str(d / "lem2.mcap"), "--reference", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.csv" in err and "ref_pos_w_x_m" in err


def test_append_replaces_the_same_prototype_row():
    old = pd.read_csv(PAPER_TABLE, comment="#")
    new = measured_table([{**old.iloc[0].to_dict(), "e_rmse_5_m": 0.5}])
    merged = merge_into(old, new)
    assert len(merged) == len(old)
    row = merged[(merged["task"] == "lemniscate") & (merged["prototype"] == "I")]
    assert float(row["e_rmse_5_m"].iloc[0]) == 0.5
    assert np.isclose(merged[merged["prototype"] == "III"]["e_rmse_5_m"].iloc[0], 0.159)
