"""Write a simulated flight as a real ROS log in spinid's simulator topic profile.

Formats (messages serialised in bulk by :func:`spinid.sim.bulkcdr.encode`, byte-identical to
rosbags' serialisers, with the definitions of :func:`spinid.logs.typestore.make_typestore`):

* ``mcap``: a ROS 2 MCAP file written a chunk at a time by :func:`spinid.sim.mcapbulk.
  write_mcap` (the ``mcap`` library's records); the single ``.mcap`` file carries its
  schemas and opens with rosbags' ``AnyReader`` directly;
* ``db3``: a ROS 2 bag in SQLite3 storage (``rosbags.rosbag2.Writer``, the single ``.db3``);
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
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from spinid.atomic import output_mode
from spinid.errors import SpinidError
from spinid.logs.schema import column_block
from spinid.logs.typestore import make_typestore
from spinid.sim.bulkcdr import encode
from spinid.sim.mcapbulk import BulkStream, time_order, write_mcap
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


def _xyz(df: Mapping, field: str, columns: tuple[str, str, str]) -> dict:
    return {f"{field}.{axis}": df[col] for axis, col in zip("xyz", columns, strict=True)}


def _quat(df: Mapping, field: str) -> dict:
    return {f"{field}.{k}": df[f"q{k}"] for k in "wxyz"}


def _fields(key: str, df: Mapping, result: SimResult) -> dict[str, object]:
    """Message field values of one stream by dotted path (:func:`spinid.sim.bulkcdr.encode`)."""
    sc = result.spec.sensors
    if key == "odometry":
        return {"child_frame_id": BODY,
                **_xyz(df, "pose.pose.position", ("pos_x_m", "pos_y_m", "pos_z_m")),
                **_quat(df, "pose.pose.orientation"),
                "pose.covariance": np.diag([sc.odom_position_noise_m**2] * 3
                                           + [sc.odom_attitude_noise_rad**2] * 3).ravel(),
                **_xyz(df, "twist.twist.linear",
                       ("vel_body_x_mps", "vel_body_y_mps", "vel_body_z_mps")),
                **_xyz(df, "twist.twist.angular",
                       ("omega_body_x_radps", "omega_body_y_radps", "omega_body_z_radps")),
                "twist.covariance": np.diag([sc.odom_velocity_noise_mps**2] * 3
                                            + [sc.odom_rate_noise_radps**2] * 3).ravel()}
    if key == "imu":
        return {**_quat(df, "orientation"),
                "orientation_covariance": np.diag([sc.odom_attitude_noise_rad**2] * 3).ravel(),
                **_xyz(df, "angular_velocity", ("gyro_x_radps", "gyro_y_radps", "gyro_z_radps")),
                "angular_velocity_covariance": np.diag([sc.gyro_noise_radps**2] * 3).ravel(),
                **_xyz(df, "linear_acceleration",
                       ("accel_x_mps2", "accel_y_mps2", "accel_z_mps2")),
                "linear_acceleration_covariance": np.diag([sc.accel_noise_mps2**2] * 3).ravel()}
    if key in ("rotor_speeds", "thrust_command", "nmpc_command"):
        rotors = column_block(df, [f"rotor_{i}" for i in range(1, _n_rotors(result) + 1)])
        return {"angular_velocities" if key == "rotor_speeds" else "thrust": rotors}
    if key == "reference":
        return {**_xyz(df, "position", ("pos_x_m", "pos_y_m", "pos_z_m")),
                **_xyz(df, "velocity", ("vel_x_mps", "vel_y_mps", "vel_z_mps")),
                **_xyz(df, "acceleration", ("acc_x_mps2", "acc_y_mps2", "acc_z_mps2"))}
    return _xyz(df, "vector", ("omega_dot_x_radps2", "omega_dot_y_radps2",
                               "omega_dot_z_radps2"))


def _stamps_ns(df: Mapping) -> np.ndarray:
    return np.round(np.asarray(df["t_s"]) * 1e9).astype(np.int64)


def _serialized(store, ros1: bool, key: str, result: SimResult) -> np.ndarray:
    """Every message of one stream serialised, ``(n, size)`` bytes, in row order."""
    df = result.stream_columns[key]
    ns = _stamps_ns(df)
    header = {"header.stamp.sec": ns // 1_000_000_000, "header.stamp.nanosec": ns % 1_000_000_000,
              "header.frame_id": BODY if key in _BODY_STAMPED else WORLD}
    if ros1:
        header["header.seq"] = np.arange(ns.size)
    return encode(store, TOPICS[key][1], {**header, **_fields(key, df, result)}, ns.size,
                  ros1=ros1)


#: streams whose header frame is the body (the rest are stamped in the world frame)
_BODY_STAMPED = frozenset({"imu", "rotor_speeds", "thrust_command", "nmpc_command",
                           "angular_acceleration"})


def _n_rotors(result: SimResult) -> int:
    """Rotor count of a result's streams."""
    return sum(1 for c in result.stream_columns["rotor_speeds"] if c.startswith("rotor_"))


def bulk_streams(result: SimResult, store, *, ros1: bool = False) -> list[BulkStream]:
    """Every topic of ``result`` serialised (ROS 2 CDR, or ROS 1 with ``ros1``), in
    :data:`TOPICS` order."""
    return [BulkStream(topic, msgtype, store.generate_msgdef(msgtype, ros_version=2)[0],
                       _stamps_ns(result.stream_columns[key]),
                       _serialized(store, ros1, key, result))
            for key, (topic, msgtype) in TOPICS.items()]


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
    streams = bulk_streams(result, store, ros1=ros1)
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".spinid-log-") as tmp:
        if fmt == "mcap":
            out = Path(tmp) / "log.mcap"
            with out.open("xb") as fh:
                write_mcap(fh, streams, compress=compress)
        else:
            out = _write_with_rosbags(Path(tmp), streams, store, ros1=ros1, compress=compress)
        os.chmod(out, output_mode(target))
        os.replace(out, target)


def _write_with_rosbags(tmp: Path, streams: list[BulkStream], store, *, ros1: bool,
                        compress: bool) -> Path:
    """Write a ROS 1 bag or a ROS 2 SQLite3 bag in ``tmp`` with rosbags' writers, one message
    at a time in log-time order; the path of the single file written."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    if ros1:
        out = tmp / "log.bag"
        writer = Writer1(out)
        if compress:
            writer.set_compression(Writer1.CompressionFormat.BZ2)
    else:
        writer = Writer2(tmp / "log", version=9, storage_plugin=StoragePlugin.SQLITE3)
        out = tmp / "log" / "log.db3"
    with writer:
        conns = [writer.add_connection(s.topic, s.msgtype, typestore=store) for s in streams]
        write = writer.write
        for stream, row, ns in zip(*(a.tolist() for a in time_order(streams)), strict=True):
            write(conns[stream], ns, streams[stream].data[row].tobytes())
    return out
