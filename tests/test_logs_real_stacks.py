"""Ingest of what real stacks log: position without velocity, jittery stamps, PWM outputs,
pyulog's own prints, the log's parameters."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_logs_synth import Flight, write_neurobem_csv

from spinid.cli import main
from spinid.errors import LogError
from spinid.logs import read_log, schema


@pytest.fixture(scope="module")
def flight():
    return Flight(n_rotors=4)


def test_velocity_from_position_when_none_is_logged(tmp_path, flight):
    path = write_neurobem_csv(tmp_path / "merged_novel.csv", flight)
    (tmp_path / "map.toml").write_text("[signals.velocity]\nenabled = false\n")
    df = read_log(path, topic_map=tmp_path / "map.toml")
    meta = df.attrs["spinid"]
    assert "velocity" not in meta["signals"]
    d = meta["derivatives"]["vel_w"]
    assert d["from"] == schema.POSITION and d["deriv"] == 1 and d["window_s"] > 0
    assert d["columns"] == schema.VELOCITY
    assert any("no velocity logged" in n and "Savitzky-Golay" in n for n in meta["notes"])
    t = df[schema.TIME].to_numpy()
    inner = (t > t[0] + 0.1) & (t < t[-1] - 0.1)
    # a smooth trajectory: the zero-lag differentiator recovers v within a few mm/s
    err = df[schema.VELOCITY].to_numpy()[inner] - flight.velocity(t)[inner]
    assert np.abs(err).max() < 5e-3
    # and the acceleration comes from the position directly (second derivative)
    assert meta["derivatives"]["acc_w"]["from"] == schema.POSITION


def _imu_csv(tmp_path, steps: np.ndarray) -> tuple:
    t = np.concatenate([[0.0], np.cumsum(steps)])
    n = t.size
    frame = pd.DataFrame({"time_s": t, "qw": np.ones(n), "qx": np.zeros(n), "qy": np.zeros(n),
                          "qz": np.zeros(n), "gx": np.zeros(n), "gy": np.zeros(n),
                          "gz": np.sin(t)})
    frame.to_csv(tmp_path / "imu.csv", index=False)
    (tmp_path / "map.toml").write_text('''
[defaults]
time = "time_s"
[signals.quaternion]
fields = ["qw", "qx", "qy", "qz"]
[signals.angular_rate]
fields = ["gx", "gy", "gz"]
''')
    return tmp_path / "imu.csv", tmp_path / "map.toml"


def test_jittery_stamps_give_the_true_rate_not_the_median_step(tmp_path):
    # a 100.8 Hz IMU whose stamps bunch: three 9 ms steps then one 12.7 ms (median 9 ms)
    period = 1 / 100.8
    steps = np.tile([0.009, 0.009, 0.009, 4 * period - 0.027], 500)
    csv, tmap = _imu_csv(tmp_path, steps)
    df = read_log(csv, topic_map=tmap)
    assert df.attrs["spinid"]["rate_hz"] == 101.0          # not 1 / 9 ms = 111 Hz
    assert df.attrs["spinid"]["signals"]["angular_rate"]["native_rate_hz"] == \
        pytest.approx(100.8, abs=0.01)


def test_pwm_mapped_as_a_normalised_motor_command_is_refused(tmp_path, flight):
    path = write_neurobem_csv(tmp_path / "merged_pwm.csv", flight)
    (tmp_path / "map.toml").write_text('''
[signals.motor_cmd]
fields = ["dmot 1", "dmot 2", "dmot 3", "dmot 4"]
time = "t"
''')
    frame = pd.read_csv(path)
    frame[["dmot 1", "dmot 2", "dmot 3", "dmot 4"]] = 1711.0
    frame.to_csv(path, index=False)
    with pytest.raises(LogError, match=r"columns \(motor_cmd\): motor_cmd values reach 1711, "
                       r"outside the normalised range \[-1, 1\] \(pulse widths"):
        read_log(path, topic_map=tmp_path / "map.toml")


def test_pyulog_prints_do_not_precede_spinids_error(shared_data, tmp_path, capsys):
    src = shared_data / "px4" / "esc_status_log.ulg"
    if not src.is_file():
        pytest.skip(f"{src} absent")
    blob = bytearray(src.read_bytes())
    blob[2000:2600] = bytes(600)          # wipe part of the definitions section
    bad = tmp_path / "damaged.ulg"
    bad.write_bytes(bytes(blob))
    main(["inspect", str(bad)])
    out = capsys.readouterr()
    assert "File corruption detected" not in out.out + out.err
    assert "damaged.ulg" in out.out + out.err


def test_ulog_parameters_kept_in_the_table(shared_data):
    src = shared_data / "px4" / "battery_brownout.ulg"
    if not src.is_file():
        pytest.skip(f"{src} absent")
    df = read_log(src)
    params = df.attrs["spinid"]["parameters"]
    assert params["PWM_MAIN_MIN1"] == 1100 and params["PWM_MAIN_FUNC1"] == 101
    assert params["CA_ROTOR0_PX"] == pytest.approx(0.33) and "THR_MDL_FAC" in params
    assert not any(k.startswith("MC_") for k in params)      # only what a fit can use
    pwm = df[schema.motor_pwm(4)].to_numpy()
    airborne = df[schema.motor_command(1)[0]].to_numpy() > 0.3
    assert 1100 < np.median(pwm[airborne]) < 1900


# ------------------------------------------------------------- MAVROS ROS 1 / ROS 2 names


@pytest.mark.parametrize("storage", ["mcap", "sqlite3", "ros1"])
def test_fast_livo2_mavros_esc_topic_of_ros1_and_ros2(tmp_path, storage):
    from test_logs_profiles import mavros_messages
    from test_logs_synth import make_typestore, write_rosbag

    fl = Flight(duration_s=4.0, n_rotors=4)
    store = make_typestore(ros1=storage == "ros1")
    msgs = mavros_messages(fl, store)
    if storage != "ros1":        # ROS 2 MAVROS: ESC telemetry under .../status
        msgs["/mavros/esc_status/status"] = msgs.pop("/mavros/esc_status")
    bag = write_rosbag(tmp_path / ("livo.bag" if storage == "ros1" else "livo"), msgs, store,
                       storage=storage)
    df = read_log(bag)
    meta = df.attrs["spinid"]
    assert meta["profile"] == "fast-livo2-mavros"
    want = "/mavros/esc_status" if storage == "ros1" else "/mavros/esc_status/status"
    assert meta["signals"]["rotor_speed"]["topic"] == want
    t = df[schema.TIME].to_numpy()
    np.testing.assert_allclose(df[schema.rotor_speed(4)], fl.rotor_speeds(t), atol=0.2)


def test_fast_livo2_without_mavros_velocity_differentiates_the_pose(tmp_path):
    from test_logs_profiles import mavros_messages
    from test_logs_synth import make_typestore, write_rosbag

    fl = Flight(duration_s=4.0, n_rotors=4)
    store = make_typestore(ros1=True)
    msgs = mavros_messages(fl, store)
    del msgs["/mavros/local_position/velocity_local"], msgs["/mavros/local_position/odom"]
    df = read_log(write_rosbag(tmp_path / "livo.bag", msgs, store, storage="ros1"))
    meta = df.attrs["spinid"]
    assert meta["profile"] == "fast-livo2-mavros" and "velocity" not in meta["signals"]
    assert any("/aft_mapped_to_init" in n for n in meta["notes"])
    t = df[schema.TIME].to_numpy()
    inner = (t > t[0] + 0.2) & (t < t[-1] - 0.2)
    np.testing.assert_allclose(df[schema.VELOCITY].to_numpy()[inner], fl.velocity(t)[inner],
                               atol=0.02)


# ------------------------------------------------------------- inspect: profile, map, parquet


def test_inspect_checks_a_profile_or_map_reads_parquet_and_says_what_can_run(
        tmp_path, flight, capsys):
    import json

    path = write_neurobem_csv(tmp_path / "merged_x.csv", flight)
    (tmp_path / "map.toml").write_text("[signals.velocity]\nenabled = false\n")
    assert main(["inspect", str(path), "--topics", str(tmp_path / "map.toml"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["profile"] == "neurobem + map.toml"
    assert rep["commands"]["fit logs"].startswith("yes: input rotor speeds")
    assert "velocity differentiated from the position" in rep["commands"]["fit logs"]
    assert rep["commands"]["fit motor"].startswith("no: lacks thrust_cmd_<i>_n")
    assert rep["commands"]["validate held-out"].startswith("yes")
    # a profile of another format: said as a problem, nothing half-built
    assert main(["inspect", str(path), "--profile", "rotors"]) == 0
    out = capsys.readouterr().out
    assert "profile rotors reads ros logs, this is a csv log" in out
    assert "commands on this log" not in out
    # the canonical table written by ingest
    table = tmp_path / "t.parquet"
    assert main(["ingest", str(path), "-o", str(table)]) == 0
    capsys.readouterr()
    assert main(["inspect", str(table)]) == 0
    out = capsys.readouterr().out
    assert "parquet (canonical table)" in out and "profile: neurobem" in out
    assert "fit logs           yes: input rotor speeds" in out
