"""Topic profiles (FAST-LIVO2+MAVROS, RotorS, PX4 ROS 2), auto-detection, user topic maps,
``--msg-dir`` and bag-embedded definitions."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from test_logs_synth import (
    NS,
    Flight,
    header,
    make,
    make_typestore,
    quat,
    sim_messages,
    vec,
    write_rosbag,
)

from spinid.errors import LogError
from spinid.logs import read_log, schema
from spinid.logs.signals import Q_ENU_NED, Q_FRD_FLU
from spinid.model.rotations import quat_multiply, rotate_world_to_body

RPM = 60.0 / (2.0 * np.pi)


@pytest.fixture(scope="module")
def flight():
    return Flight(duration_s=4.0, n_rotors=4)


def stamped(flight, rate):
    t = flight.times(rate)
    return t, np.round(t * NS).astype(np.int64)


def mavros_messages(flight, store, esc_order=(0, 1, 2, 3)):
    out = {}
    t, ns = stamped(flight, 50.0)
    p, q = flight.position(t), flight.quaternion(t)
    out["/aft_mapped_to_init"] = ("nav_msgs/msg/Odometry", [
        (n, make(store, "nav_msgs/msg/Odometry", {
            "header": header(n, "camera_init"),
            "pose": {"pose": {"position": vec(p[i]), "orientation": quat(q[i])}}}))
        for i, n in enumerate(ns)])
    v = flight.velocity(t)
    out["/mavros/local_position/velocity_local"] = ("geometry_msgs/msg/TwistStamped", [
        (n, make(store, "geometry_msgs/msg/TwistStamped", {
            "header": header(n, "map"), "twist": {"linear": vec(v[i])}}))
        for i, n in enumerate(ns)])
    vb = rotate_world_to_body(q, v)
    out["/mavros/local_position/odom"] = ("nav_msgs/msg/Odometry", [
        (n, make(store, "nav_msgs/msg/Odometry", {
            "header": header(n, "map"), "child_frame_id": "base_link",
            "twist": {"twist": {"linear": vec(vb[i])}}}))
        for i, n in enumerate(ns)])
    t, ns = stamped(flight, 250.0)
    w, f = flight.omega_b(t), flight.specific_force_b(t)
    out["/mavros/imu/data"] = ("sensor_msgs/msg/Imu", [
        (n, make(store, "sensor_msgs/msg/Imu", {"header": header(n, "base_link"),
                                                "angular_velocity": vec(w[i]),
                                                "linear_acceleration": vec(f[i])}))
        for i, n in enumerate(ns)])
    t, ns = stamped(flight, 100.0)
    rpm = np.round(flight.rotor_speeds(t) * RPM).astype(int)
    out["/mavros/esc_status"] = ("mavros_msgs/msg/ESCStatus", [
        (n, make(store, "mavros_msgs/msg/ESCStatus", {
            "header": header(n, "base_link"),
            "esc_status": [{"header": header(n, ""), "rpm": int(rpm[i, j])} for j in esc_order]}))
        for i, n in enumerate(ns)])
    return out


def rotors_messages(flight, store, ns_name="firefly"):
    out = {}
    t, ns = stamped(flight, 100.0)
    p, q, v = flight.position(t), flight.quaternion(t), flight.velocity(t)
    vb = rotate_world_to_body(q, v)
    out[f"/{ns_name}/odometry_sensor1/odometry"] = ("nav_msgs/msg/Odometry", [
        (n, make(store, "nav_msgs/msg/Odometry", {
            "header": header(n, "world"),
            "pose": {"pose": {"position": vec(p[i]), "orientation": quat(q[i])}},
            "twist": {"twist": {"linear": vec(vb[i])}}}))
        for i, n in enumerate(ns)])
    t, ns = stamped(flight, 500.0)
    w, f = flight.omega_b(t), flight.specific_force_b(t)
    out[f"/{ns_name}/imu"] = ("sensor_msgs/msg/Imu", [
        (n, make(store, "sensor_msgs/msg/Imu", {"header": header(n, "base_link"),
                                                "angular_velocity": vec(w[i]),
                                                "linear_acceleration": vec(f[i])}))
        for i, n in enumerate(ns)])
    t, ns = stamped(flight, 100.0)
    r = flight.rotor_speeds(t)
    out[f"/{ns_name}/motor_speed"] = ("mav_msgs/msg/Actuators", [
        (n, make(store, "mav_msgs/msg/Actuators", {"header": header(n, ""),
                                                   "angular_velocities": r[i]}))
        for i, n in enumerate(ns)])
    return out


def px4_messages(flight, store):
    """PX4 uXRCE-DDS topics: NED/FRD float32, `timestamp` in us since boot."""
    boot_us = 35_000_000
    frd = np.array([1.0, -1.0, -1.0])

    def ned(v):
        return np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])

    out = {}
    t, _ = stamped(flight, 100.0)
    q = quat_multiply(quat_multiply(Q_ENU_NED, flight.quaternion(t)), Q_FRD_FLU)
    pos, vel, w = ned(flight.position(t)), ned(flight.velocity(t)), flight.omega_b(t) * frd
    us = boot_us + np.round(t * 1e6).astype(np.int64)
    out["/fmu/out/vehicle_odometry"] = ("px4_msgs/msg/VehicleOdometry", [
        (int(u) * 1000, make(store, "px4_msgs/msg/VehicleOdometry", {
            "timestamp": int(u), "timestamp_sample": int(u), "pose_frame": 1,
            "position": pos[i], "q": q[i], "velocity_frame": 1, "velocity": vel[i],
            "angular_velocity": w[i]}))
        for i, u in enumerate(us)])
    t, _ = stamped(flight, 200.0)
    us = boot_us + np.round(t * 1e6).astype(np.int64)
    w, wd, f = flight.omega_b(t) * frd, flight.omega_dot_b(t) * frd, \
        flight.specific_force_b(t) * frd
    out["/fmu/out/vehicle_angular_velocity"] = ("px4_msgs/msg/VehicleAngularVelocity", [
        (int(u) * 1000, make(store, "px4_msgs/msg/VehicleAngularVelocity", {
            "timestamp": int(u), "xyz": w[i], "xyz_derivative": wd[i]}))
        for i, u in enumerate(us)])
    out["/fmu/out/sensor_combined"] = ("px4_msgs/msg/SensorCombined", [
        (int(u) * 1000, make(store, "px4_msgs/msg/SensorCombined", {
            "timestamp": int(u), "gyro_rad": w[i], "accelerometer_m_s2": f[i]}))
        for i, u in enumerate(us)])
    t, _ = stamped(flight, 50.0)
    us = boot_us + np.round(t * 1e6).astype(np.int64)
    rpm = np.round(flight.rotor_speeds(t) * RPM).astype(int)
    out["/fmu/out/esc_status"] = ("px4_msgs/msg/EscStatus", [
        (int(u) * 1000, make(store, "px4_msgs/msg/EscStatus", {
            "timestamp": int(u), "esc_count": 4,
            "esc": [{"esc_rpm": int(rpm[i, j])} for j in range(4)] + [{}] * 4}))
        for i, u in enumerate(us)])
    ctrl = np.full((t.size, 12), np.nan, dtype=np.float32)
    ctrl[:, :4] = 0.5 + 0.1 * np.sin(t)[:, None]
    out["/fmu/out/actuator_motors"] = ("px4_msgs/msg/ActuatorMotors", [
        (int(u) * 1000, make(store, "px4_msgs/msg/ActuatorMotors", {"timestamp": int(u),
                                                                    "control": ctrl[i]}))
        for i, u in enumerate(us)])
    return out


def test_fast_livo2_mavros_ros1_bag(tmp_path, flight):
    store = make_typestore(ros1=True)
    bag = write_rosbag(tmp_path / "livo.bag", mavros_messages(flight, store), store,
                       storage="ros1")
    df = read_log(bag)
    meta = df.attrs["spinid"]
    assert meta["profile"] == "fast-livo2-mavros"
    assert meta["signals"]["velocity"]["topic"] == "/mavros/local_position/velocity_local"
    t = df[schema.TIME].to_numpy()
    np.testing.assert_allclose(df[schema.rotor_speed(4)], flight.rotor_speeds(t), atol=0.2)
    np.testing.assert_allclose(df[schema.VELOCITY], flight.velocity(t), atol=1e-3)
    np.testing.assert_allclose(df[schema.SPECIFIC_FORCE], flight.specific_force_b(t),
                               atol=1e-3)
    assert "ESC index order" in meta["rotor_order"]
    assert any("rpm -> SI" in c for c in meta["signals"]["rotor_speed"]["conversions"])


def test_topic_map_overrides_topic_frame_unit_order(tmp_path, flight):
    store = make_typestore(ros1=True)
    bag = write_rosbag(tmp_path / "livo.bag", mavros_messages(flight, store, (2, 0, 3, 1)),
                       store, storage="ros1")
    tmap = tmp_path / "map.toml"
    tmap.write_text('''
[signals.velocity]            # this stack: MAVROS odometry, body-frame twist
topic = "/mavros/local_position/odom"
[signals.rotor_speed]
order = [2, 4, 1, 3]          # ESC 3, 1, 4, 2 -> airframe rotors 1..4
[signals.battery]
enabled = false
''')
    df = read_log(bag, topic_map=tmap)
    meta = df.attrs["spinid"]
    assert meta["profile"] == "fast-livo2-mavros + map.toml"
    assert meta["signals"]["velocity"]["topic"] == "/mavros/local_position/odom"
    assert meta["signals"]["velocity"]["frame"] == "body"
    t = df[schema.TIME].to_numpy()
    np.testing.assert_allclose(df[schema.VELOCITY], flight.velocity(t), atol=1e-3)
    np.testing.assert_allclose(df[schema.rotor_speed(4)], flight.rotor_speeds(t), atol=0.2)
    assert "battery" not in meta["signals"]
    tmap.write_text('[signals.rotor_speed]\nunit = "rad/s"\n')
    raw = read_log(bag, topic_map=tmap)[schema.rotor_speed(4)].to_numpy()
    np.testing.assert_allclose(raw, flight.rotor_speeds(t)[:, [2, 0, 3, 1]] * RPM, atol=1.5)


def test_rotors_profile_with_namespace_wildcard(tmp_path, flight):
    store = make_typestore(ros1=True)
    bag = write_rosbag(tmp_path / "rotors.bag", rotors_messages(flight, store), store,
                       storage="ros1")
    df = read_log(bag)
    assert df.attrs["spinid"]["profile"] == "rotors"
    assert df.attrs["spinid"]["signals"]["rotor_speed"]["topic"] == "/firefly/motor_speed"
    t = df[schema.TIME].to_numpy()
    np.testing.assert_allclose(df[schema.VELOCITY], flight.velocity(t), atol=2e-4)
    np.testing.assert_allclose(df[schema.rotor_speed(4)], flight.rotor_speeds(t), atol=5e-3)
    # the same twist read as world-frame (a stack that differs) is not rotated
    tmap = tmp_path / "map.toml"
    tmap.write_text('[signals.velocity]\nframe = "world"\n')
    df2 = read_log(bag, topic_map=tmap)
    q = df[schema.QUATERNION].to_numpy()
    body = rotate_world_to_body(q, flight.velocity(t))       # fast-spinning: 1e-2 interp
    np.testing.assert_allclose(df2[schema.VELOCITY], body, atol=1e-2)
    assert np.abs(df2[schema.VELOCITY].to_numpy() - flight.velocity(t)).max() > 1.0


def test_ambiguous_wildcard_is_reported(tmp_path, flight):
    store = make_typestore(ros1=True)
    msgs = {**rotors_messages(flight, store, "firefly"), **rotors_messages(flight, store, "hb")}
    bag = write_rosbag(tmp_path / "two.bag", msgs, store, storage="ros1")
    with pytest.raises(LogError, match=r"topic pattern /\*/motor_speed matches "
                                       r"/firefly/motor_speed, /hb/motor_speed"):
        read_log(bag, profile="rotors")


def test_px4_ros2_profile_converts_ned_frd_and_uses_timestamp_field(tmp_path, flight):
    store = make_typestore()
    msgs = px4_messages(flight, store)
    wall = 1_700_000_000 * NS                        # receive clock unrelated to boot time
    logt = {k: [ns + wall for ns, _ in items] for k, (_, items) in msgs.items()}
    bag = write_rosbag(tmp_path / "px4", msgs, store, log_times=logt)
    df = read_log(bag)
    meta = df.attrs["spinid"]
    assert meta["profile"] == "px4-ros2" and meta["start_time_ns"] == 35_000_000_000
    assert meta["signals"]["position"]["time"] == "timestamp [us]"
    t = df[schema.TIME].to_numpy()
    np.testing.assert_allclose(df[schema.POSITION], flight.position(t), atol=2e-4)
    np.testing.assert_allclose(df[schema.VELOCITY], flight.velocity(t), atol=2e-4)
    np.testing.assert_allclose(df[schema.QUATERNION], flight.quaternion(t), atol=5e-5)
    np.testing.assert_allclose(df[schema.ANGULAR_RATE], flight.omega_b(t), atol=1e-5)
    np.testing.assert_allclose(df[schema.SPECIFIC_FORCE], flight.specific_force_b(t),
                               atol=1e-5)
    np.testing.assert_allclose(df[schema.rotor_speed(4)], flight.rotor_speeds(t), atol=3.0)
    assert [c for c in df.columns if c.startswith("motor_cmd")] == schema.motor_command(4)
    assert meta["rotors"] == 4


def test_unknown_profile_and_bad_map_keys(tmp_path, flight):
    store = make_typestore(ros1=True)
    bag = write_rosbag(tmp_path / "r.bag", rotors_messages(flight, store), store,
                       storage="ros1")
    with pytest.raises(LogError, match="unknown profile 'nope' .*shipped: fast-livo2-mavros"):
        read_log(bag, profile="nope")
    with pytest.raises(LogError, match="profile neurobem reads csv logs, this is a ros1-bag"):
        read_log(bag, profile="neurobem")
    tmap = tmp_path / "bad.toml"
    tmap.write_text('[signals.velocity]\nframe = "bodyy"\n')
    with pytest.raises(LogError, match=r"bad.toml: signals.velocity.frame = 'bodyy' is not "
                                       r"one of world, enu, ned, body, flu, frd"):
        read_log(bag, topic_map=tmap)
    tmap.write_text('[signals.velocity]\ntopik = "/x"\n')
    with pytest.raises(LogError, match=r"bad.toml: signals.velocity has unknown key\(s\) topik"):
        read_log(bag, topic_map=tmap)
    tmap.write_text('[signals.speed]\ntopic = "/x"\nfields = ["a"]\n')
    with pytest.raises(LogError, match=r"signals.speed is not a canonical signal"):
        read_log(bag, topic_map=tmap)
    tmap.write_text('[signals.rotor_speed]\nfields = ["angular_velocity"]\n')
    with pytest.raises(LogError, match=r"mav_msgs/msg/Actuators has no field "
                                       r"'angular_velocity' \(fields: header, angles"):
        read_log(bag, topic_map=tmap)
    tmap.write_text("[signals\n")
    with pytest.raises(LogError, match="bad.toml: not valid TOML"):
        read_log(bag, topic_map=tmap)


RPM_MSG = "std_msgs/Header header\nfloat64[] rpm\n"


def test_msg_dir_supplies_a_definition_the_bag_lacks(tmp_path, flight):
    store = make_typestore()
    store.register(get_types_from_msg(RPM_MSG, "acme_msgs/msg/RotorRpm"))
    msgs = sim_messages(Flight(duration_s=4.0), store)
    t, ns = stamped(flight, 200.0)
    rpm = flight.rotor_speeds(t)[:, :3] * RPM
    msgs["/acme/rpm"] = ("acme_msgs/msg/RotorRpm", [
        (n, make(store, "acme_msgs/msg/RotorRpm", {"header": header(n, ""), "rpm": rpm[i]}))
        for i, n in enumerate(ns)])
    bag = write_rosbag(tmp_path / "acme", msgs, store, storage="sqlite3")
    db = next(bag.glob("*.db3"))
    with sqlite3.connect(db) as con:                  # an older recorder: no definitions
        con.execute("DELETE FROM message_definitions")
    tmap = tmp_path / "map.toml"
    tmap.write_text('profile = "spinid-sim"\n[signals.rotor_speed]\ntopic = "/acme/rpm"\n'
                    'type = "acme_msgs/msg/RotorRpm"\nfields = ["rpm"]\nunit = "rpm"\n')
    with pytest.raises(LogError, match=r"topic /acme/rpm: message type acme_msgs/msg/RotorRpm "
                                       r"has no definition .*--msg-dir"):
        read_log(bag, topic_map=tmap)
    pkg = tmp_path / "defs" / "acme_msgs" / "msg"
    pkg.mkdir(parents=True)
    (pkg / "RotorRpm.msg").write_text(RPM_MSG)
    df = read_log(bag, topic_map=tmap, msg_dirs=[tmp_path / "defs"])
    tt = df[schema.TIME].to_numpy()
    np.testing.assert_allclose(df[schema.rotor_speed(3)], flight.rotor_speeds(tt)[:, :3],
                               atol=2e-3)


def test_definitions_embedded_in_the_bag_win(tmp_path):
    """The bag's own RotorThrust has an extra field before `thrust`; decoding with the
    shipped definition would misread every value."""
    flight = Flight(duration_s=3.0)
    shipped = make_typestore()
    store = get_typestore(Stores.EMPTY)
    store.register({k: v for k, v in shipped.fielddefs.items()
                    if k != "spinid_msgs/msg/RotorThrust"})
    store.register(get_types_from_msg("std_msgs/Header header\nfloat64 gain\nfloat64[] thrust\n",
                                      "spinid_msgs/msg/RotorThrust"))
    msgs = sim_messages(flight, store)
    df = read_log(write_rosbag(tmp_path / "emb", msgs, store))
    t = df[schema.TIME].to_numpy()
    held = np.floor(t * 100 + 1e-9) / 100
    np.testing.assert_allclose(df[schema.thrust_command(3)], flight.thrust(held), rtol=1e-12)
