"""CSV logs: NeuroBEM layout (auto-detected), generic CSV through a column map."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_logs_synth import Flight, G, write_neurobem_csv

from spinid.errors import LogError
from spinid.logs import read_log, schema
from spinid.model.rotations import rotate_body_to_world


@pytest.fixture(scope="module")
def flight():
    return Flight(n_rotors=4)


def test_neurobem_layout_round_trip(tmp_path, flight):
    path = write_neurobem_csv(tmp_path / "merged_synthetic.csv", flight)
    df = read_log(path)
    meta = df.attrs["spinid"]
    assert meta["profile"] == "neurobem" and meta["rate_hz"] == 400.0
    assert meta["start_time_ns"] == round(9.66e9)
    t = df[schema.TIME].to_numpy()
    # body-frame `vel` columns come out as world velocity
    np.testing.assert_allclose(df[schema.VELOCITY], flight.velocity(t), atol=1e-9)
    np.testing.assert_allclose(df[schema.POSITION], flight.position(t), atol=1e-9)
    np.testing.assert_allclose(df[schema.QUATERNION], flight.quaternion(t), atol=1e-9)
    np.testing.assert_allclose(df[schema.SPECIFIC_FORCE], flight.specific_force_b(t), atol=1e-9)
    np.testing.assert_allclose(df[schema.ANGULAR_ACCELERATION_LOGGED], flight.omega_dot_b(t),
                               atol=1e-6)
    np.testing.assert_allclose(df[schema.rotor_speed(4)], flight.rotor_speeds(t), atol=1e-9)
    np.testing.assert_allclose(df[schema.BATTERY], (160.0 - 0.5 * t) / 10, atol=1e-9)
    assert "mot 1 back right" in meta["rotor_order"]


def test_generic_csv_through_a_column_map(tmp_path, flight):
    t = flight.times(200.0)
    q = flight.quaternion(t)
    w = flight.rotor_speeds(t) * 60 / (2 * np.pi)
    frame = pd.DataFrame({"time_ms": t * 1000, "qw": q[:, 0], "qx": q[:, 1], "qy": q[:, 2],
                          "qz": q[:, 3], "gx_deg": np.degrees(flight.omega_b(t)[:, 0]),
                          "gy_deg": np.degrees(flight.omega_b(t)[:, 1]),
                          "gz_deg": np.degrees(flight.omega_b(t)[:, 2]),
                          **{f"rpm{i}": w[:, i - 1] for i in (1, 2, 3, 4)}})
    frame.to_csv(tmp_path / "log.csv", index=False)
    (tmp_path / "map.toml").write_text('''
[defaults]
time = "time_ms"
time_unit = "ms"
[signals.quaternion]
fields = ["qw", "qx", "qy", "qz"]
[signals.angular_rate]
fields = ["gx_deg", "gy_deg", "gz_deg"]
unit = "deg/s"
[signals.rotor_speed]
fields = ["rpm4", "rpm3", "rpm2", "rpm1"]
unit = "rpm"
order = [4, 3, 2, 1]
''')
    df = read_log(tmp_path / "log.csv", topic_map=tmp_path / "map.toml")
    tt = df[schema.TIME].to_numpy()
    assert df.attrs["spinid"]["rate_hz"] == 200.0
    np.testing.assert_allclose(df[schema.ANGULAR_RATE], flight.omega_b(tt), atol=1e-9)
    np.testing.assert_allclose(df[schema.rotor_speed(4)], flight.rotor_speeds(tt), atol=1e-9)
    assert schema.POSITION[0] not in df.columns


def test_csv_without_map_names_the_missing_columns(tmp_path):
    pd.DataFrame({"t": [0.0, 0.1], "x": [1.0, 2.0]}).to_csv(tmp_path / "a.csv", index=False)
    with pytest.raises(LogError, match=r"a\.csv: no topic profile matches.*neurobem.*"
                                       r"no column 'pos x'"):
        read_log(tmp_path / "a.csv")


def test_non_numeric_cell_is_named(tmp_path, flight):
    path = write_neurobem_csv(tmp_path / "m.csv", flight)
    lines = path.read_text().splitlines()
    cells = lines[5].split(",")
    cells[1] = "oops"
    lines[5] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match=r"column 'ang acc x': non-numeric value 'oops' on line 6"):
        read_log(path)


NEUROBEM = ["merged_20210223172724seg2.csv", "merged_20210218171908seg2.csv",
            "merged_20210223104803seg2.csv"]


@pytest.mark.parametrize("name", NEUROBEM)
def test_real_neurobem_files_ingest_with_frames_checked(shared_data, name):
    df = read_log(shared_data / "neurobem" / name)
    meta = df.attrs["spinid"]
    assert meta["profile"] == "neurobem" and meta["rate_hz"] == 400.0
    assert df[schema.SEGMENT].nunique() == 1 and len(df) > 9000
    f_b = df[schema.SPECIFIC_FORCE].to_numpy()
    assert f_b[:, 2].mean() > 8.0                          # thrust along +z body (FLU)
    q = df[schema.QUATERNION].to_numpy()
    acc = df[schema.ACCELERATION].to_numpy()
    gravity = (acc - rotate_body_to_world(q, f_b)).mean(axis=0)
    np.testing.assert_allclose(gravity, [0.0, 0.0, -G], atol=0.1)   # gravity is -z world
    # our zero-lag derivative agrees with the dataset's own filtered angular acceleration
    ours = df[schema.ANGULAR_ACCELERATION].to_numpy()
    theirs = df[schema.ANGULAR_ACCELERATION_LOGGED].to_numpy()
    for j in range(3):
        assert np.corrcoef(ours[:, j], theirs[:, j])[0, 1] > 0.99
    assert 12.0 < df[schema.BATTERY].mean() < 17.5        # 4S pack, volts
