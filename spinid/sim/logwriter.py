"""Write a simulated flight as a real ROS log in spinid's simulator topic profile.

Formats (all through rosbags' own writers, message classes and serialisers, with the
definitions of :func:`spinid.logs.typestore.make_typestore`):

* ``mcap``: a ROS 2 bag in MCAP storage (``rosbags.rosbag2.Writer``, storage plugin mcap);
  the single ``.mcap`` file carries its schemas and opens with ``AnyReader`` directly;
* ``db3``: the same bag in SQLite3 storage (the single ``.db3`` file);
* ``ros1``: a ROS 1 bag (``rosbags.rosbag1.Writer``), ROS 1 type names.

Topics (stamps = log times = simulation time from 0 s; frames ``world`` z up and
``base_link`` FLU):

=================================  ==================================  =====================
topic                              type                                content
=================================  ==================================  =====================
``/spinid/odometry``               nav_msgs/Odometry                   estimate; twist in B
``/spinid/imu``                    sensor_msgs/Imu                     gyro, specific force,
                                                                       attitude (+ noise)
``/spinid/rotor_speeds``           mav_msgs/Actuators                  measured [rad/s]
``/spinid/thrust_command``         spinid_msgs/RotorThrust             after INDI [N]
``/spinid/nmpc_command``           spinid_msgs/RotorThrust             NMPC, before INDI [N]
``/spinid/reference``              spinid_msgs/TrajectoryReference     p, v, a in W
``/spinid/angular_acceleration``   geometry_msgs/Vector3Stamped        filtered omega_dot, B
=================================  ==================================  =====================

Output is atomic: the bag is written in a temporary directory beside the target and moved
into place with :func:`os.replace`. Same result, same bytes. ``compress=True`` writes
zstd-compressed MCAP chunks (what ``ros2 bag record -s mcap`` does by default) or
bz2-compressed ROS 1 chunks (``rosbag record -j``); readers decompress transparently.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pandas as pd
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from spinid.errors import SpinidError
from spinid.logs.typestore import make_typestore
from spinid.sim.runner import SimResult

FORMATS = ("mcap", "db3", "ros1")
WORLD, BODY = "world", "base_link"
TOPICS = {
    "odometry": ("/spinid/odometry", "nav_msgs/msg/Odometry"),
    "imu": ("/spinid/imu", "sensor_msgs/msg/Imu"),
    "rotor_speeds": ("/spinid/rotor_speeds", "mav_msgs/msg/Actuators"),
    "thrust_command": ("/spinid/thrust_command", "spinid_msgs/msg/RotorThrust"),
    "nmpc_command": ("/spinid/nmpc_command", "spinid_msgs/msg/RotorThrust"),
    "reference": ("/spinid/reference", "spinid_msgs/msg/TrajectoryReference"),
    "angular_acceleration": ("/spinid/angular_acceleration", "geometry_msgs/msg/Vector3Stamped"),
}


class _Builder:
    """Message construction for one typestore (ROS 2 headers have no ``seq``)."""

    def __init__(self, store, ros1: bool, result: SimResult) -> None:
        self.T, self.ros1 = store.types, ros1
        sc = result.spec.sensors
        n = _n_rotors(result)
        self.rotor_cols = [f"rotor_{i}" for i in range(1, n + 1)]
        self.empty = np.zeros(0)
        self.cov_pose = np.diag([sc.odom_position_noise_m**2] * 3
                                + [sc.odom_attitude_noise_rad**2] * 3).ravel()
        self.cov_twist = np.diag([sc.odom_velocity_noise_mps**2] * 3
                                 + [sc.odom_rate_noise_radps**2] * 3).ravel()
        self.cov_att = np.diag([sc.odom_attitude_noise_rad**2] * 3).ravel()
        self.cov_gyro = np.diag([sc.gyro_noise_radps**2] * 3).ravel()
        self.cov_acc = np.diag([sc.accel_noise_mps2**2] * 3).ravel()

    def header(self, ns: int, seq: int, frame: str):
        stamp = self.T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000,
                                                      nanosec=ns % 1_000_000_000)
        H = self.T["std_msgs/msg/Header"]
        return H(seq=seq, stamp=stamp, frame_id=frame) if self.ros1 else H(stamp=stamp,
                                                                           frame_id=frame)

    def vec(self, x, y, z, kind="Vector3"):
        return self.T[f"geometry_msgs/msg/{kind}"](x=float(x), y=float(y), z=float(z))

    def quat(self, w, x, y, z):
        return self.T["geometry_msgs/msg/Quaternion"](x=float(x), y=float(y), z=float(z),
                                                      w=float(w))

    def messages(self, key: str, df: pd.DataFrame) -> Iterator[object]:
        """Messages of one stream, in row order."""
        make: Callable = getattr(self, f"_{key}")
        rows = df.to_numpy()
        ns = np.round(df["t_s"].to_numpy() * 1e9).astype(np.int64)
        cols = {c: i for i, c in enumerate(df.columns)}
        for seq, (t, row) in enumerate(zip(ns, rows, strict=True)):
            yield make(self.header(int(t), seq, BODY if key in _BODY_STAMPED else WORLD),
                       row, cols)

    def _odometry(self, h, r, c):
        T = self.T
        pose = T["geometry_msgs/msg/Pose"](
            position=self.vec(r[c["pos_x_m"]], r[c["pos_y_m"]], r[c["pos_z_m"]], "Point"),
            orientation=self.quat(r[c["qw"]], r[c["qx"]], r[c["qy"]], r[c["qz"]]))
        twist = T["geometry_msgs/msg/Twist"](
            linear=self.vec(r[c["vel_body_x_mps"]], r[c["vel_body_y_mps"]],
                            r[c["vel_body_z_mps"]]),
            angular=self.vec(r[c["omega_body_x_radps"]], r[c["omega_body_y_radps"]],
                             r[c["omega_body_z_radps"]]))
        return T["nav_msgs/msg/Odometry"](
            header=h, child_frame_id=BODY,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=self.cov_pose),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist,
                                                             covariance=self.cov_twist))

    def _imu(self, h, r, c):
        return self.T["sensor_msgs/msg/Imu"](
            header=h, orientation=self.quat(r[c["qw"]], r[c["qx"]], r[c["qy"]], r[c["qz"]]),
            orientation_covariance=self.cov_att,
            angular_velocity=self.vec(r[c["gyro_x_radps"]], r[c["gyro_y_radps"]],
                                      r[c["gyro_z_radps"]]),
            angular_velocity_covariance=self.cov_gyro,
            linear_acceleration=self.vec(r[c["accel_x_mps2"]], r[c["accel_y_mps2"]],
                                         r[c["accel_z_mps2"]]),
            linear_acceleration_covariance=self.cov_acc)

    def _rotors(self, r, c):
        return np.array([r[c[k]] for k in self.rotor_cols], dtype=float)

    def _rotor_speeds(self, h, r, c):
        return self.T["mav_msgs/msg/Actuators"](header=h, angles=self.empty,
                                                angular_velocities=self._rotors(r, c),
                                                normalized=self.empty)

    def _thrust_command(self, h, r, c):
        return self.T["spinid_msgs/msg/RotorThrust"](header=h, thrust=self._rotors(r, c))

    _nmpc_command = _thrust_command

    def _reference(self, h, r, c):
        return self.T["spinid_msgs/msg/TrajectoryReference"](
            header=h, position=self.vec(r[c["pos_x_m"]], r[c["pos_y_m"]], r[c["pos_z_m"]],
                                        "Point"),
            velocity=self.vec(r[c["vel_x_mps"]], r[c["vel_y_mps"]], r[c["vel_z_mps"]]),
            acceleration=self.vec(r[c["acc_x_mps2"]], r[c["acc_y_mps2"]], r[c["acc_z_mps2"]]))

    def _angular_acceleration(self, h, r, c):
        return self.T["geometry_msgs/msg/Vector3Stamped"](
            header=h, vector=self.vec(r[c["omega_dot_x_radps2"]], r[c["omega_dot_y_radps2"]],
                                      r[c["omega_dot_z_radps2"]]))


#: streams whose header frame is the body (the rest are stamped in the world frame)
_BODY_STAMPED = frozenset({"imu", "rotor_speeds", "thrust_command", "nmpc_command",
                           "angular_acceleration"})


def _n_rotors(result: SimResult) -> int:
    """Rotor count of a result's streams."""
    return sum(1 for c in result.streams["rotor_speeds"].columns if c.startswith("rotor_"))


def _time_order(result: SimResult) -> list[tuple[str, int]]:
    """``(stream, row)`` pairs of every message in log-time order (ties: topic order)."""
    keys, rows, times, ranks = [], [], [], []
    for rank, key in enumerate(TOPICS):
        t = result.streams[key]["t_s"].to_numpy()
        keys.extend([key] * t.size)
        rows.append(np.arange(t.size))
        times.append(np.round(t * 1e9).astype(np.int64))
        ranks.append(np.full(t.size, rank))
    order = np.lexsort((np.concatenate(ranks), np.concatenate(times)))
    row = np.concatenate(rows)
    return [(keys[i], int(row[i])) for i in order]


def write_log(result: SimResult, path: str | Path, *, fmt: str = "mcap",
              compress: bool = False) -> None:
    """Write ``result`` as a ROS log at ``path`` (a single ``.mcap``, ``.db3`` or ``.bag``);
    ``compress`` compresses mcap (zstd) and ROS 1 (bz2) chunks."""
    if fmt not in FORMATS:
        raise SpinidError(f"log format must be one of {', '.join(FORMATS)} (got {fmt!r})")
    if compress and fmt == "db3":
        raise SpinidError("compression is available for mcap and bag logs, not db3")
    target = Path(path)
    if target.is_dir():
        raise SpinidError(f"{target}: is a directory; give the log file to write")
    if not target.parent.is_dir():
        raise SpinidError(f"{target.parent}: output directory does not exist")
    ros1 = fmt == "ros1"
    store = make_typestore(ros1=ros1)
    builder = _Builder(store, ros1, result)
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".spinid-log-") as tmp:
        if ros1:
            out = Path(tmp) / "log.bag"
            writer = Writer1(out)
            if compress:
                writer.set_compression(Writer1.CompressionFormat.BZ2)
        else:
            plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
            writer = Writer2(Path(tmp) / "log", version=9, storage_plugin=plugin)
            out = Path(tmp) / "log" / f"log.{'mcap' if fmt == 'mcap' else 'db3'}"
            if compress:
                writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with writer:
            conns = {key: writer.add_connection(topic, msgtype, typestore=store)
                     for key, (topic, msgtype) in TOPICS.items()}
            serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
            streams = {key: builder.messages(key, result.streams[key]) for key in TOPICS}
            for key, _ in _time_order(result):
                msg = next(streams[key])
                ns = _stamp_ns(msg.header)
                writer.write(conns[key], ns, serialize(msg, TOPICS[key][1]))
        os.replace(out, target)


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
