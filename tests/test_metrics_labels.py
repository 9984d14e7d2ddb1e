"""``spinid metrics`` on a user's logs (issue 24, item 3): tracking runs labelled by their
nominal reference speed (snapped to the table's speeds), canonical Parquet tables, an explicit
hover window, repair warnings printed as ``ingest`` prints them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spinid.cli import main
from spinid.design.compare import PAPER_TABLE
from spinid.sim.trajectories import make_trajectory, nominal_path_speed
from spinid.validate.flight_metrics import speed_label, table_speeds_of

ROOT = Path(__file__).resolve().parents[1]
FIT = ROOT / "datasets" / "fit" / "II"
LEMNISCATES = [FIT / f"lemniscate_{v}mps.mcap" for v in (2, 3, 4, 5)]


def _metrics(capsys, *args) -> dict:
    assert main(["metrics", *map(str, args), "--airframe", "II", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_bundled_lemniscates_fill_the_paper_speed_columns(tmp_path, capsys):
    """The 2 and 3 m/s logs (ramp + 4 s, peaking at 1.84 and 2.30 m/s) are labelled 2 and 3:
    the columns are e_rmse_2_m .. e_rmse_5_m, the paper table's, and the 3 m/s e_RMSE is the
    simulator's own (metric window after its 3 s ramp) for the same scenario."""
    from spinid.model.airframe import load_airframe
    from spinid.sim.models import truth_airframe
    from spinid.sim.runner import ScenarioSpec, run_scenario

    out = tmp_path / "measured.csv"
    doc = _metrics(capsys, FIT / "hover.mcap", *LEMNISCATES, "-o", out)
    table = pd.read_csv(out, comment="#")
    paper = pd.read_csv(PAPER_TABLE, comment="#")
    assert list(table.columns) == list(paper.columns)
    assert [r["speed_mps"] for r in doc["logs"][1:]] == [2.0, 3.0, 4.0, 5.0]
    assert all("phase rate of the logged lemniscate" in r["speed_source"]
               for r in doc["logs"][1:])
    # datasets/datasets.mk: --airframe II --speed 3 --duration 7 --seed 230
    sim = run_scenario(ScenarioSpec(truth_airframe(load_airframe("II")), speed_mps=3.0,
                                    duration_s=7.0, seed=230)).metrics
    assert table["e_rmse_3_m"].iloc[0] == pytest.approx(sim["e_rmse_m"], rel=0.02)


def test_nominal_speed_of_a_path_that_never_reaches_its_peak():
    """Short logs of the lemniscate and the gate course: the phase rate gives the nominal
    speed to 1e-4 although the logged peak is up to 23 % lower."""
    for name in ("lemniscate", "gates"):
        for v in (2.0, 3.0, 4.5):
            traj = make_trajectory(name, v, max(2.0, v) + 3.0)
            t = np.arange(traj.metric_start_s, traj.duration_s, 0.01)
            ref = traj.sample(t)
            found = nominal_path_speed(ref.position, np.linalg.norm(ref.velocity, axis=1))
            assert found is not None and found[0] == name
            assert found[1] == pytest.approx(v, rel=1e-4)
    circle = np.column_stack([np.cos(np.arange(100) * 0.1), np.sin(np.arange(100) * 0.1),
                              np.ones(100)])
    assert nominal_path_speed(circle, np.ones(100)) is None


def test_snapping_tolerance_and_the_paper_speeds():
    assert table_speeds_of() == (2.0, 3.0, 4.0, 5.0)
    assert speed_label(2.85, "peak", (2.0, 3.0))[0] == 3.0                 # 5 % off: snapped
    v, _, note = speed_label(3.5, "peak", (2.0, 3.0))                  # 17 % off
    assert v == 3.5 and "not within 10%" in note and "--speed" in note


def test_speed_option_and_an_unrecognised_reference(tmp_path, capsys):
    """A reference off the shipped paths is labelled by its peak speed, snapped (2.9 -> 3);
    --speed LOG=V sets it (by file name); a speed for a hover or an unknown log is refused."""
    log = LEMNISCATES[0]
    t = np.arange(0.0, 6.01, 0.01)
    w = 2.9 / 3.0                                    # a 3 m circle at 2.9 m/s
    ref = pd.DataFrame({"t_s": t, "x": 3 * np.cos(w * t), "y": 3 * np.sin(w * t),
                        "z": np.ones_like(t)})
    ref.to_csv(tmp_path / "circle.csv", index=False)
    doc = _metrics(capsys, log, "--reference", tmp_path / "circle.csv")
    assert doc["logs"][0]["speed_mps"] == 3.0
    assert doc["logs"][0]["speed_source"].startswith("peak speed of the logged reference")
    doc = _metrics(capsys, log, "--speed", f"{log.name}=4")
    assert doc["logs"][0]["speed_mps"] == 4.0 and "e_rmse_4_m" in doc["row"]
    for bad in (f"{log.name}=x", "nosuch.mcap=3"):
        assert main(["metrics", str(log), "--speed", bad]) == 2
        assert "--speed" in capsys.readouterr().err
    assert main(["metrics", str(FIT / "hover.mcap"), "--speed", "hover.mcap=3"]) == 2
    assert "is a hover" in capsys.readouterr().err


def test_parquet_table_and_hover_window(tmp_path, capsys):
    """A canonical table written by ingest gives the same row as its log; --window t0:t1 is
    the hover's spin window."""
    hover = FIT / "hover.mcap"
    parquet = tmp_path / "hover.parquet"
    assert main(["ingest", str(hover), "-o", str(parquet)]) == 0
    capsys.readouterr()
    from_log = _metrics(capsys, hover)["row"]
    from_table = _metrics(capsys, parquet)["row"]
    assert from_table["omega_z_mean_radps"] == pytest.approx(from_log["omega_z_mean_radps"],
                                                             rel=1e-12)
    doc = _metrics(capsys, parquet, "--window", "5:10")
    assert doc["logs"][0]["metric_window_s"][0] >= 5.0
    assert doc["logs"][0]["metric_window_s"][1] <= 10.0
    assert main(["metrics", str(hover), "--window", "5-10"]) == 2
    assert "--window" in capsys.readouterr().err


def test_truncated_log_is_warned_as_ingest_warns(tmp_path, capsys):
    cut = tmp_path / "cut.mcap"
    data = LEMNISCATES[3].read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.8)])
    assert main(["ingest", str(cut), "-o", str(tmp_path / "cut.parquet")]) == 0
    ingest_warnings = [w for w in capsys.readouterr().err.splitlines()
                       if w.startswith("spinid: warning:")]
    assert ingest_warnings and any("truncat" in w for w in ingest_warnings)
    assert main(["metrics", str(cut), "--airframe", "II"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert [w for w in err if w.startswith("spinid: warning:")] == ingest_warnings
