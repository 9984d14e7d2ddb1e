"""Synthetic flights with exact truth, written by the real libraries' writers.

A self-rotating flight: a lemniscate-like path with a climbing/descending component, yaw
spinning at ~1.4 rev/s and small roll/pitch oscillations. Every state and derivative is a
closed-form function of time (angular rates by central differences of the closed-form
attitude), so a round trip through any log format can be checked against the truth.
Other ``tests/test_logs_*.py`` import these helpers; the tests here check the truth itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from rosbags.interfaces import Nodetype

from spinid.logs.typestore import make_typestore
from spinid.model.rotations import (
    quat_conjugate,
    quat_from_axis_angle,
    quat_multiply,
    rotate_body_to_world,
    rotate_world_to_body,
)

G = 9.81
NS = 1_000_000_000


@dataclass(frozen=True)
class Flight:
    """Closed-form flight; all outputs are ``(n, k)`` arrays over a time vector [s]."""

    duration_s: float = 6.0
    yaw_rate: float = 9.0          # rad/s (passive self-rotation)
    n_rotors: int = 3

    def position(self, t):
        w = 0.8
        return np.column_stack([3.0 * np.sin(w * t), 1.5 * np.sin(2 * w * t),
                                1.5 + 0.3 * np.sin(0.5 * t)])

    def velocity(self, t):
        w = 0.8
        return np.column_stack([3.0 * w * np.cos(w * t), 3.0 * w * np.cos(2 * w * t),
                                0.15 * np.cos(0.5 * t)])

    def acceleration(self, t):
        w = 0.8
        return np.column_stack([-3.0 * w * w * np.sin(w * t), -6.0 * w * w * np.sin(2 * w * t),
                                -0.075 * np.sin(0.5 * t)])

    def quaternion(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        yaw = 0.3 + self.yaw_rate * t
        roll = 0.12 * np.sin(1.3 * t)
        pitch = 0.10 * np.cos(0.9 * t + 0.4)
        qz = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)
        qy = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), pitch)
        qx = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), roll)
        return quat_multiply(quat_multiply(qz, qy), qx)

    def omega_b(self, t, h=1e-5):
        q = self.quaternion(t)
        dq = (self.quaternion(t + h) - self.quaternion(t - h)) / (2 * h)
        return 2.0 * quat_multiply(quat_conjugate(q), dq)[:, 1:]

    def omega_dot_b(self, t, h=1e-4):
        return (self.omega_b(t + h) - self.omega_b(t - h)) / (2 * h)

    def specific_force_b(self, t):
        return rotate_world_to_body(self.quaternion(t),
                                    self.acceleration(t) + np.array([0.0, 0.0, G]))

    def rotor_speeds(self, t):
        k = np.arange(1, self.n_rotors + 1)
        return 900.0 + 60.0 * k + 80.0 * np.sin(2.0 * np.outer(t, np.ones(self.n_rotors)) + k)

    def rotor_accel(self, t):
        k = np.arange(1, self.n_rotors + 1)
        return 160.0 * np.cos(2.0 * np.outer(t, np.ones(self.n_rotors)) + k)

    def thrust(self, t):
        return 1.1e-6 * self.rotor_speeds(t) ** 2

    def times(self, rate_hz: float) -> np.ndarray:
        return np.arange(int(round(self.duration_s * rate_hz)) + 1) / rate_hz


# ----------------------------------------------------------------- message construction


def make(store, typename: str, values: dict | None = None):
    """A rosbags message of ``typename`` with ``values`` (nested dicts) and zeros elsewhere."""
    values = values or {}
    cls = store.types[typename]
    kwargs = {}
    for name, (node, detail) in store.fielddefs[typename][1]:
        given = values.get(name)
        if node == Nodetype.BASE:
            typ = detail[0]
            kwargs[name] = given if given is not None else ("" if typ == "string" else
                                                            False if typ == "bool" else 0)
        elif node == Nodetype.NAME:
            kwargs[name] = given if given is not None and not isinstance(given, dict) \
                else make(store, detail, given)
        else:
            (enode, edetail), length = detail
            if enode == Nodetype.BASE:
                dtype = {"float64": np.float64, "float32": np.float32, "uint8": np.uint8,
                         "int32": np.int32}.get(edetail[0], np.float64)
                default = np.zeros(length if node == Nodetype.ARRAY else 0, dtype=dtype)
                kwargs[name] = np.asarray(given, dtype=dtype) if given is not None else default
            else:
                items = given if given is not None else [{}] * (length if node == Nodetype.ARRAY
                                                               else 0)
                kwargs[name] = [i if not isinstance(i, dict) else make(store, edetail, i)
                                for i in items]
    return cls(**kwargs)


def header(t_ns: int, frame: str) -> dict:
    return {"stamp": {"sec": int(t_ns // NS), "nanosec": int(t_ns % NS)}, "frame_id": frame}


def vec(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def quat(q) -> dict:
    return {"w": float(q[0]), "x": float(q[1]), "y": float(q[2]), "z": float(q[3])}


SIM_RATES = {"/spinid/odometry": 100.0, "/spinid/imu": 500.0, "/spinid/rotor_speeds": 200.0,
             "/spinid/thrust_command": 100.0, "/spinid/nmpc_command": 50.0,
             "/spinid/reference": 50.0, "/spinid/angular_acceleration": 500.0,
             "/spinid/battery": 10.0}


def sim_messages(flight: Flight, store, rates: dict | None = None) -> dict:
    """spinid simulator profile messages: ``{topic: (type, [(log_ns, msg), ...])}``."""
    rates = {**SIM_RATES, **(rates or {})}
    out = {}

    def stamps(topic):
        t = flight.times(rates[topic])
        return t, np.round(t * NS).astype(np.int64)

    t, ns = stamps("/spinid/odometry")
    p, q, v = flight.position(t), flight.quaternion(t), flight.velocity(t)
    vb, wb = rotate_world_to_body(q, v), flight.omega_b(t)
    out["/spinid/odometry"] = ("nav_msgs/msg/Odometry", [
        (n, make(store, "nav_msgs/msg/Odometry", {
            "header": header(n, "world"), "child_frame_id": "base_link",
            "pose": {"pose": {"position": vec(p[i]), "orientation": quat(q[i])}},
            "twist": {"twist": {"linear": vec(vb[i]), "angular": vec(wb[i])}}}))
        for i, n in enumerate(ns)])
    t, ns = stamps("/spinid/imu")
    q, wb, fb = flight.quaternion(t), flight.omega_b(t), flight.specific_force_b(t)
    out["/spinid/imu"] = ("sensor_msgs/msg/Imu", [
        (n, make(store, "sensor_msgs/msg/Imu", {
            "header": header(n, "base_link"), "orientation": quat(q[i]),
            "angular_velocity": vec(wb[i]), "linear_acceleration": vec(fb[i])}))
        for i, n in enumerate(ns)])
    t, ns = stamps("/spinid/rotor_speeds")
    w = flight.rotor_speeds(t)
    out["/spinid/rotor_speeds"] = ("mav_msgs/msg/Actuators", [
        (n, make(store, "mav_msgs/msg/Actuators", {"header": header(n, "base_link"),
                                                   "angular_velocities": w[i]}))
        for i, n in enumerate(ns)])
    for topic in ("/spinid/thrust_command", "/spinid/nmpc_command"):
        t, ns = stamps(topic)
        f = flight.thrust(t)
        out[topic] = ("spinid_msgs/msg/RotorThrust", [
            (n, make(store, "spinid_msgs/msg/RotorThrust", {"header": header(n, "base_link"),
                                                            "thrust": f[i]}))
            for i, n in enumerate(ns)])
    t, ns = stamps("/spinid/reference")
    p, v, a = flight.position(t), flight.velocity(t), flight.acceleration(t)
    out["/spinid/reference"] = ("spinid_msgs/msg/TrajectoryReference", [
        (n, make(store, "spinid_msgs/msg/TrajectoryReference", {
            "header": header(n, "world"), "position": vec(p[i]), "velocity": vec(v[i]),
            "acceleration": vec(a[i])}))
        for i, n in enumerate(ns)])
    t, ns = stamps("/spinid/angular_acceleration")
    wd = flight.omega_dot_b(t)
    out["/spinid/angular_acceleration"] = ("geometry_msgs/msg/Vector3Stamped", [
        (n, make(store, "geometry_msgs/msg/Vector3Stamped", {"header": header(n, "base_link"),
                                                             "vector": vec(wd[i])}))
        for i, n in enumerate(ns)])
    t, ns = stamps("/spinid/battery")
    out["/spinid/battery"] = ("sensor_msgs/msg/BatteryState", [
        (n, make(store, "sensor_msgs/msg/BatteryState", {"header": header(n, "base_link"),
                                                         "voltage": 16.0 - 0.05 * float(ti)}))
        for ti, n in zip(t, ns, strict=True)])
    return out


# ------------------------------------------------------------------------------ writers


def write_rosbag(path: Path, messages: dict, store, *, storage: str = "mcap",
                 log_times: dict | None = None) -> Path:
    """Write ``messages`` with rosbags' writer: storage ``mcap``/``sqlite3`` (ROS 2 bag
    directory; returns it) or ``ros1`` (a .bag file). ``log_times`` overrides per topic."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    records = []
    if storage == "ros1":
        writer = Writer1(path)
        serialize = store.serialize_ros1
    else:
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
        serialize = store.serialize_cdr
    with writer:
        for rank, (topic, (typename, items)) in enumerate(messages.items()):
            conn = writer.add_connection(topic, typename, typestore=store)
            override = (log_times or {}).get(topic)
            for i, (ns, msg) in enumerate(items):
                stamp = int(override[i]) if override is not None else int(ns)
                records.append((stamp, rank, conn, serialize(msg, typename)))
        for stamp, _rank, conn, raw in sorted(records, key=lambda r: r[:2]):
            writer.write(conn, stamp, raw)
    return path


def write_ros1_mcap(path: Path, messages: dict, store) -> Path:
    """Write ROS 1 messages with mcap-ros1-support's writer (genpy message classes)."""
    from mcap_ros1._vendor.genpy import dynamic
    from mcap_ros1.writer import Writer

    from spinid.logs.sources.base import ros_type

    records = []
    for topic, (typename, items) in messages.items():
        text, _md5 = store.generate_msgdef(typename)
        ros1_name = ros_type(typename).replace("/msg/", "/")
        cls = dynamic.generate_dynamic(ros1_name, text)[ros1_name]
        for ns, msg in items:
            records.append((int(ns), topic, cls().deserialize(bytes(store.serialize_ros1(msg,
                                                                                  typename)))))
    records.sort(key=lambda r: (r[0], r[1]))
    with path.open("wb") as fh:
        writer = Writer(fh)
        for ns, topic, msg in records:
            writer.write_message(topic, msg, log_time=ns, publish_time=ns)
        writer.finish()
    return path


def write_neurobem_csv(path: Path, flight: Flight, rate_hz: float = 400.0,
                       t_start: float = 9.66) -> Path:
    """A CSV in NeuroBEM's processed layout (body-frame velocity, quat x/y/z/w)."""
    t = flight.times(rate_hz)
    q, v = flight.quaternion(t), flight.velocity(t)
    vb = rotate_world_to_body(q, v)
    cols = {"t": t + t_start}
    for ax, j in zip("xyz", range(3), strict=True):
        cols[f"ang acc {ax}"] = flight.omega_dot_b(t)[:, j]
    for ax, j in zip("xyz", range(3), strict=True):
        cols[f"ang vel {ax}"] = flight.omega_b(t)[:, j]
    for ax, j in zip("xyzw", (1, 2, 3, 0), strict=True):
        cols[f"quat {ax}"] = q[:, j]
    for ax, j in zip("xyz", range(3), strict=True):
        cols[f"acc {ax}"] = flight.specific_force_b(t)[:, j]
    for ax, j in zip("xyz", range(3), strict=True):
        cols[f"vel {ax}"] = vb[:, j]
    for ax, j in zip("xyz", range(3), strict=True):
        cols[f"pos {ax}"] = flight.position(t)[:, j]
    w = flight.rotor_speeds(t)
    for i in range(w.shape[1]):
        cols[f"mot {i + 1}"] = w[:, i]
    for i in range(w.shape[1]):
        cols[f"dmot {i + 1}"] = flight.rotor_accel(t)[:, i]
    cols["vbat"] = 160.0 - 0.5 * t
    pd.DataFrame(cols).to_csv(path, index=False)
    return path


def sim_bag(tmp_path: Path, flight: Flight | None = None, storage: str = "mcap",
            name: str = "sim") -> Path:
    """A spinid-simulator log of ``flight`` (ROS 2 directory, or ROS 1 .bag)."""
    flight = flight or Flight()
    ros1 = storage == "ros1"
    store = make_typestore(ros1=ros1)
    path = tmp_path / (f"{name}.bag" if ros1 else name)
    return write_rosbag(path, sim_messages(flight, store), store, storage=storage)


# -------------------------------------------------------------- tests of the truth itself


def test_truth_is_self_consistent():
    f = Flight()
    t = np.linspace(0.5, 5.5, 200)
    h = 1e-5
    np.testing.assert_allclose((f.position(t + h) - f.position(t - h)) / (2 * h),
                               f.velocity(t), atol=1e-7)
    np.testing.assert_allclose((f.velocity(t + h) - f.velocity(t - h)) / (2 * h),
                               f.acceleration(t), atol=1e-6)
    assert abs(f.omega_b(t)[:, 2].mean() - f.yaw_rate) < 0.2       # spinning about body z
    # specific force rotated back to world is acceleration minus gravity (gravity -z)
    np.testing.assert_allclose(rotate_body_to_world(f.quaternion(t), f.specific_force_b(t))
                               - f.acceleration(t), np.tile([0.0, 0.0, G], (t.size, 1)),
                               atol=1e-9)


def test_message_builder_fills_defaults_and_values():
    store = make_typestore()
    m = make(store, "nav_msgs/msg/Odometry", {"header": header(1_500_000_000, "world"),
                                              "pose": {"pose": {"position": vec([1, 2, 3])}}})
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1, 500_000_000)
    assert m.pose.pose.position.z == 3.0 and m.pose.covariance.shape == (36,)
    assert m.child_frame_id == ""
