"""PX4 ULog: the real logs ingest with NED/FRD converted (hover specific force +z body,
gravity -z world), and a ULog re-written by pyulog with a known flight round-trips."""

from __future__ import annotations

import numpy as np
import pytest
from pyulog import ULog
from test_logs_synth import Flight, G

from spinid.logs import read_log, schema
from spinid.logs.signals import Q_ENU_NED, Q_FRD_FLU
from spinid.model.rotations import quat_multiply, rotate_body_to_world

FRD = np.array([1.0, -1.0, -1.0])


def ned(v):
    return np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])


def test_real_esc_status_log(shared_data):
    df = read_log(shared_data / "px4" / "esc_status_log.ulg")
    meta = df.attrs["spinid"]
    assert meta["profile"] == "px4-ulog" and meta["rotors"] == 4
    assert meta["signals"]["angular_rate"]["topic"] == "vehicle_attitude"   # 2018 firmware
    f_b = df[schema.SPECIFIC_FORCE].to_numpy()
    assert f_b[:, 2].mean() > 8.0                           # +z body in flight
    q = df[schema.QUATERNION].to_numpy()
    gravity = (df[schema.ACCELERATION].to_numpy() - rotate_body_to_world(q, f_b)).mean(axis=0)
    assert gravity[2] == pytest.approx(-G, abs=1.0) and np.hypot(*gravity[:2]) < 1.0
    assert df[schema.POSITION[2]].max() > 5.0               # flew 6-17 m up (z up)
    w = df[schema.rotor_speed(4)].to_numpy()
    assert 100 < w.mean() < 1500                            # rpm converted to rad/s


def test_real_quadrotor_local(shared_data):
    df = read_log(shared_data / "px4" / "quadrotor_local.ulg")
    meta = df.attrs["spinid"]
    assert meta["rate_hz"] == pytest.approx(222.0, abs=3)   # sensor_combined
    assert schema.POSITION[0] not in df.columns             # xy flagged invalid all flight
    assert any("flagged invalid" in w for w in meta["warnings"])
    f_b = df[schema.SPECIFIC_FORCE].to_numpy()
    assert f_b[:, 2].mean() == pytest.approx(G, abs=0.5)
    up = rotate_body_to_world(df[schema.QUATERNION].to_numpy(), f_b).mean(axis=0)
    np.testing.assert_allclose(up, [0.0, 0.0, G], atol=0.5)  # gravity is -z world
    assert [c for c in df.columns if c.startswith("motor_cmd")] == schema.motor_command(4)
    ours = df[schema.ANGULAR_ACCELERATION].to_numpy()
    theirs = df[schema.ANGULAR_ACCELERATION_LOGGED].to_numpy()
    assert np.corrcoef(ours[:, 0], theirs[:, 0])[0, 1] > 0.8


def test_pyulog_written_flight_round_trips(shared_data, tmp_path):
    """Put a known flight (in NED/FRD) into a real log's messages, write it with pyulog's
    ULog.write_ulog, and recover it in ENU/FLU."""
    ulog = ULog(str(shared_data / "px4" / "quadrotor_local.ulg"))
    flight = Flight(duration_s=100.0, yaw_rate=2.0, n_rotors=4)
    t0 = ulog.start_timestamp
    data = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}

    def at(name):
        return (data[name]["timestamp"].astype(np.int64) - t0) * 1e-6

    def put(name, fields, values):
        for f, col in zip(fields, values.T, strict=True):
            data[name][f] = col.astype(data[name][f].dtype)

    t = at("vehicle_attitude")
    q_ned_frd = quat_multiply(quat_multiply(Q_ENU_NED, flight.quaternion(t)), Q_FRD_FLU)
    put("vehicle_attitude", [f"q[{i}]" for i in range(4)], q_ned_frd)
    t = at("vehicle_angular_velocity")
    put("vehicle_angular_velocity", [f"xyz[{i}]" for i in range(3)], flight.omega_b(t) * FRD)
    put("vehicle_angular_velocity", [f"xyz_derivative[{i}]" for i in range(3)],
        flight.omega_dot_b(t) * FRD)
    t = at("sensor_combined")
    put("sensor_combined", [f"accelerometer_m_s2[{i}]" for i in range(3)],
        flight.specific_force_b(t) * FRD)
    t = at("vehicle_local_position")
    put("vehicle_local_position", ["x", "y", "z"], ned(flight.position(t)))
    put("vehicle_local_position", ["vx", "vy", "vz"], ned(flight.velocity(t)))
    for flag in ("xy_valid", "z_valid", "v_xy_valid", "v_z_valid"):
        data["vehicle_local_position"][flag][:] = 1
    out = tmp_path / "synthetic.ulg"
    ulog.write_ulog(str(out))

    df = read_log(out)
    ts = df[schema.TIME].to_numpy() + (df.attrs["spinid"]["start_time_ns"] - t0 * 1000) * 1e-9
    assert df.attrs["spinid"]["warnings"] == []
    np.testing.assert_allclose(df[schema.QUATERNION], flight.quaternion(ts), atol=2e-3)
    np.testing.assert_allclose(df[schema.ANGULAR_RATE], flight.omega_b(ts), atol=2e-3)
    np.testing.assert_allclose(df[schema.SPECIFIC_FORCE], flight.specific_force_b(ts),
                               atol=2e-3)
    np.testing.assert_allclose(df[schema.POSITION], flight.position(ts), atol=1e-2)
    np.testing.assert_allclose(df[schema.VELOCITY], flight.velocity(ts), atol=1e-2)
    np.testing.assert_allclose(df[schema.ANGULAR_ACCELERATION_LOGGED], flight.omega_dot_b(ts),
                               atol=2e-3)
