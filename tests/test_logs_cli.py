"""``spinid inspect`` and ``spinid ingest`` end to end."""

from __future__ import annotations

import json
import sys

import pytest
from test_logs_synth import Flight, sim_bag, write_neurobem_csv

from spinid.cli import main
from spinid.logs import read_table, schema
from spinid.logs.sources import base


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return sim_bag(tmp_path_factory.mktemp("cli"), Flight(duration_s=3.0), "mcap")


def test_inspect_reports_topics_profile_signals(capsys, bag):
    assert main(["inspect", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "ros2-dir-mcap" in out and "duration 3.000 s" in out
    line = next(x for x in out.splitlines() if x.startswith("/spinid/imu "))
    assert line.split()[1:5] == ["sensor_msgs/msg/Imu", "1501", "500.0", "yes"]
    assert "profile: spinid-sim" in out and "not rotors: position: topic" in out
    assert "+ rotor_speed           /spinid/rotor_speeds: angular_velocities" in out
    assert "rotor_accel_3_radps2" in out and "problems: none found" in out


def test_inspect_json(capsys, bag):
    assert main(["inspect", str(bag), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["profile"] == "spinid-sim" and report["duration_s"] == pytest.approx(3.0)
    imu = next(t for t in report["topics"] if t["name"] == "/spinid/imu")
    assert imu["count"] == 1501 and imu["rate_hz"] == pytest.approx(500.0)
    avail = {s["signal"]: s["available"] for s in report["signals"]}
    assert all(avail.values()) and len(avail) == 12


def test_inspect_unmatched_log_lists_problem(capsys, tmp_path):
    import pandas as pd
    pd.DataFrame({"t": [0.0, 0.1, 0.2], "a": [1, 2, 3]}).to_csv(tmp_path / "x.csv",
                                                                index=False)
    assert main(["inspect", str(tmp_path / "x.csv")]) == 0
    out = capsys.readouterr().out
    assert "profile: none matches" in out and "ingest needs --profile or --topics" in out


def test_ingest_several_logs_into_one_table(capsys, bag, tmp_path):
    other = sim_bag(tmp_path, Flight(duration_s=2.0), "ros1", "second")
    out = tmp_path / "t.parquet"
    assert main(["ingest", str(bag), str(other), "-o", str(out), "--rate", "250"]) == 0
    msg = capsys.readouterr().out
    assert msg.startswith(f"wrote {out}: 1252 rows, 2 segment(s)") and "250 Hz" in msg
    df = read_table(out)
    assert sorted(df[schema.SEGMENT].unique()) == [0, 1]
    logs = df.attrs["spinid"]["logs"]
    assert [m["table_segments"] for m in logs] == [[0], [1]]
    assert logs[1]["sources"][0]["format"] == "ros1-bag"


def test_ingest_with_profile_and_progress_bar(capsys, tmp_path, monkeypatch):
    csv = write_neurobem_csv(tmp_path / "nb.csv", Flight(n_rotors=4))
    assert main(["ingest", str(csv), "-o", str(tmp_path / "nb.parquet"),
                 "--profile", "neurobem"]) == 0
    assert read_table(tmp_path / "nb.parquet").attrs["spinid"]["profile"] == "neurobem"
    capsys.readouterr()
    monkeypatch.setattr(base, "PROGRESS_MIN_BYTES", 0)
    bag = sim_bag(tmp_path, Flight(duration_s=1.0), "mcap", "small")
    assert main(["ingest", str(bag), "-o", str(tmp_path / "s.parquet")]) == 0
    assert capsys.readouterr().err == ""                    # stderr is no terminal: no bar
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main(["ingest", str(bag), "-o", str(tmp_path / "s.parquet")]) == 0
    assert "msg" in capsys.readouterr().err                 # tqdm bar on a terminal
