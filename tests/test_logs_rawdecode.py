"""The vectorised decoder reads exactly what rosbags' deserializer reads (CDR both
endiannesses and ROS 1), for fixed layouts and for batches whose layouts vary."""

from __future__ import annotations

import re

import numpy as np
import pytest
from test_logs_synth import header, make

from spinid.logs.fieldpath import PathError, parse_path
from spinid.logs.rawdecode import (
    Walker,
    decode_block,
    decode_objects,
    decode_vectorised,
    resolve_path,
)
from spinid.logs.typestore import make_typestore

RNG = np.random.default_rng(7)


def random_messages(store, n):
    """Per type: n messages with random numbers and varying string/sequence lengths."""
    def h(i):
        return header(int(RNG.integers(0, 2**31)) * 1_000_000_000 + i,
                      "f" * int(RNG.integers(0, 9)))

    def v():
        return {"x": RNG.normal(), "y": RNG.normal(), "z": RNG.normal()}

    return {
        "sensor_msgs/msg/Imu": [make(store, "sensor_msgs/msg/Imu", {
            "header": h(i), "orientation": {"w": RNG.normal(), "x": RNG.normal()},
            "angular_velocity": v(), "linear_acceleration": v(),
            "angular_velocity_covariance": RNG.normal(size=9)}) for i in range(n)],
        "nav_msgs/msg/Odometry": [make(store, "nav_msgs/msg/Odometry", {
            "header": h(i), "child_frame_id": "b" * int(RNG.integers(0, 5)),
            "pose": {"pose": {"position": v()}, "covariance": RNG.normal(size=36)},
            "twist": {"twist": {"linear": v(), "angular": v()}}}) for i in range(n)],
        "mav_msgs/msg/Actuators": [make(store, "mav_msgs/msg/Actuators", {
            "header": h(i), "angles": RNG.normal(size=int(RNG.integers(0, 3))),
            "angular_velocities": RNG.normal(size=int(RNG.integers(3, 7)))})
            for i in range(n)],
        "mavros_msgs/msg/ESCStatus": [make(store, "mavros_msgs/msg/ESCStatus", {
            "header": h(i), "esc_status": [
                {"header": h(j), "rpm": int(RNG.integers(-20000, 20000)),
                 "voltage": RNG.normal()} for j in range(int(RNG.integers(0, 6)))]})
            for i in range(n)],
        "px4_msgs/msg/EscStatus": [make(store, "px4_msgs/msg/EscStatus", {
            "timestamp": int(RNG.integers(0, 2**62)), "esc_count": 4,
            "esc": [{"esc_rpm": int(RNG.integers(-9999, 9999)), "esc_voltage": RNG.normal(),
                     "esc_power": int(RNG.integers(-100, 100))} for _ in range(8)]})
            for _ in range(n)],
        "sensor_msgs/msg/BatteryState": [make(store, "sensor_msgs/msg/BatteryState", {
            "header": h(i), "voltage": RNG.normal(), "present": bool(i % 2),
            "cell_voltage": RNG.normal(size=int(RNG.integers(0, 8))).astype(np.float32),
            "location": "x" * int(RNG.integers(0, 4)), "serial_number": "sn"})
            for i in range(n)],
    }


PATHS = {
    "sensor_msgs/msg/Imu": ["header.stamp.sec", "header.stamp.nanosec", "orientation.w",
                            "angular_velocity.z", "linear_acceleration.x",
                            "angular_velocity_covariance", "angular_velocity_covariance[4]"],
    "nav_msgs/msg/Odometry": ["pose.pose.position.x", "pose.covariance",
                              "twist.twist.angular.z", "header.stamp.nanosec"],
    "mav_msgs/msg/Actuators": ["angular_velocities", "header.stamp.sec"],
    "mavros_msgs/msg/ESCStatus": ["esc_status[*].rpm", "esc_status[*].voltage",
                                  "esc_status[*].header.stamp.nanosec"],
    "px4_msgs/msg/EscStatus": ["timestamp", "esc_count", "esc[*].esc_rpm", "esc[2].esc_voltage",
                               "esc[*].esc_power"],
    "sensor_msgs/msg/BatteryState": ["voltage", "present", "cell_voltage", "header.stamp.sec"],
}


@pytest.mark.parametrize("wire", ["cdr-le", "cdr-be", "ros1"])
def test_vectorised_equals_rosbags_deserialize(wire):
    ros1 = wire == "ros1"
    store = make_typestore(ros1=ros1)
    walker = Walker(store.fielddefs, ros1=ros1)
    for typename, msgs in random_messages(store, 300).items():
        if ros1:
            raws = [store.serialize_ros1(m, typename) for m in msgs]
            deser = store.deserialize_ros1
        else:
            raws = [store.serialize_cdr(m, typename, little_endian=wire == "cdr-le")
                    for m in msgs]
            deser = store.deserialize_cdr
        requests = {p: parse_path(p) for p in PATHS[typename]}
        fast = decode_vectorised(raws, walker, typename, requests)
        slow = decode_objects(raws, lambda r, t=typename, d=deser: d(r, t), requests)
        for path in requests:
            np.testing.assert_array_equal(fast[path], slow[path], err_msg=f"{typename}.{path}")
        if typename == "mavros_msgs/msg/ESCStatus":            # ragged: NaN-padded
            assert np.isnan(fast["esc_status[*].rpm"]).any()
        # the same messages lying at scattered offsets of one buffer (an MCAP chunk)
        gaps = RNG.integers(0, 40, len(raws))
        offsets = np.cumsum(gaps) + np.concatenate([[0], np.cumsum([len(r) for r in raws])[:-1]])
        buf = b"".join(bytes(g) + bytes(r) for g, r in zip(gaps, raws, strict=True))
        lengths = np.array([len(r) for r in raws])
        block = decode_block(buf, offsets, lengths, walker, typename, requests)
        for path in requests:
            np.testing.assert_array_equal(block[path], slow[path], err_msg=f"{typename}.{path}")


def test_resolve_path_counts_and_errors():
    defs = make_typestore().fielddefs
    assert resolve_path(defs, "sensor_msgs/msg/Imu", parse_path("angular_velocity.x")) == 1
    assert resolve_path(defs, "px4_msgs/msg/EscStatus", parse_path("esc[*].esc_rpm")) == 8
    assert resolve_path(defs, "mav_msgs/msg/Actuators",
                        parse_path("angular_velocities")) is None
    bad = [("sensor_msgs/msg/Imu", "angular_velocity", "is a geometry_msgs/msg/Vector3 message"),
           ("sensor_msgs/msg/Imu", "header.frame_id", "is a string, not a number"),
           ("sensor_msgs/msg/Imu", "orientation_covariance[9]", "index 9 is out of range"),
           ("mavros_msgs/msg/ESCStatus", "esc_status.rpm", "write esc_status[*]"),
           ("sensor_msgs/msg/Imu", "angular_velocity.w", "Vector3 has no field 'w'"),
           ("acme/msg/X", "a", "no definition of message type acme/msg/X")]
    for typename, path, what in bad:
        with pytest.raises(PathError, match=re.escape(what)):
            resolve_path(defs, typename, parse_path(path))
    with pytest.raises(PathError, match="malformed segment"):
        parse_path("a..b")
