"""Ingest throughput and peak memory against a bare rosbags decode loop, in the same run.

Generates a FAST-LIVO2 + MAVROS style ROS 2 bag (rosbags' Writer; MCAP storage by default)
with 200k IMU, 50k odometry and 50k ESC-status messages, then times

* baseline: ``rosbags.highlevel.AnyReader`` iterating the same three topics and calling
  ``reader.deserialize`` on every message (nothing kept), and
* spinid: ``spinid.logs.read_log`` producing the full canonical table (decode, clean,
  align, derivatives, metadata incl. sha256 of the file), with the vectorised decoder and,
  for reference, with rosbags' deserializer as the decoder.

Times are the best of ``--repeat`` runs; peak memory is a separate run under tracemalloc
(Python and numpy allocations). Usage: ``python benchmarks/bench_ingest.py [--storage db3]``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from spinid.logs import read_log
from spinid.logs.ingest import build_table
from spinid.logs.resolve import choose_plan
from spinid.logs.sources import open_source
from spinid.logs.typestore import make_typestore

TOPICS = ("/aft_mapped_to_init", "/mavros/imu/data", "/mavros/esc_status")


def generate(path: Path, n_imu: int, n_odom: int, n_esc: int, storage: str) -> Path:
    """Write the benchmark bag: a spinning flight, IMU at 500 Hz, the rest evenly spread."""
    store = make_typestore()
    T = store.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    duration = n_imu / 500.0
    rng = np.random.default_rng(0)

    def header(ns: int, frame: str):
        return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                      frame_id=frame)

    def stream(n):
        return np.round(np.linspace(0.0, duration, n) * 1e9).astype(np.int64)

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    zeros9, zeros36 = np.zeros(9), np.zeros(36)
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {t: w.add_connection(t, m, typestore=store) for t, m in zip(
            TOPICS, ("nav_msgs/msg/Odometry", "sensor_msgs/msg/Imu",
                     "mavros_msgs/msg/ESCStatus"), strict=True)}
        events = sorted([(int(ns), 1) for ns in stream(n_imu)]
                        + [(int(ns), 0) for ns in stream(n_odom)]
                        + [(int(ns), 2) for ns in stream(n_esc)])
        for ns, kind in events:
            t = ns * 1e-9
            yaw = 9.0 * t
            q = Q(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
            if kind == 1:
                msg = T["sensor_msgs/msg/Imu"](
                    header=header(ns, "base_link"), orientation=q, orientation_covariance=zeros9,
                    angular_velocity=V3(x=0.05 * rng.normal(), y=0.05 * rng.normal(), z=9.0),
                    angular_velocity_covariance=zeros9,
                    linear_acceleration=V3(x=rng.normal(), y=rng.normal(), z=9.81),
                    linear_acceleration_covariance=zeros9)
                typ = "sensor_msgs/msg/Imu"
            elif kind == 0:
                pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](
                    x=3 * math.sin(0.5 * t), y=math.sin(t), z=1.5), orientation=q)
                twist = T["geometry_msgs/msg/Twist"](
                    linear=V3(x=1.5 * math.cos(0.5 * t), y=math.cos(t), z=0.0),
                    angular=V3(x=0.0, y=0.0, z=9.0))
                msg = T["nav_msgs/msg/Odometry"](
                    header=header(ns, "camera_init"), child_frame_id="aft_mapped",
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose,
                                                                   covariance=zeros36),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist,
                                                                     covariance=zeros36))
                typ = "nav_msgs/msg/Odometry"
            else:
                items = [T["mavros_msgs/msg/ESCStatusItem"](
                    header=header(ns, ""), rpm=int(9000 + 500 * math.sin(t + i)),
                    voltage=15.8, current=6.0) for i in range(4)]
                msg = T["mavros_msgs/msg/ESCStatus"](header=header(ns, "base_link"),
                                                     esc_status=items)
                typ = "mavros_msgs/msg/ESCStatus"
            w.write(conns[TOPICS[kind]], ns, store.serialize_cdr(msg, typ))
    return path


def bare_loop(path: Path) -> int:
    """The baseline: rosbags' own iteration and deserialization of the same messages."""
    n = 0
    with AnyReader([path], default_typestore=make_typestore()) as reader:
        conns = [c for c in reader.connections if c.topic in TOPICS]
        for conn, _stamp, raw in reader.messages(connections=conns):
            reader.deserialize(raw, conn.msgtype)
            n += 1
    return n


def spinid_library_decode(path: Path):
    src = open_source(path)
    try:
        return build_table(src, choose_plan(src), vectorised=False)
    finally:
        src.close()


def best_time(fn, path: Path, repeat: int):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(path)
        best = min(best, time.perf_counter() - t0)
    return best, out


def peak_mib(fn, path: Path) -> float:
    tracemalloc.start()
    try:
        fn(path)
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--imu", type=int, default=200_000)
    ap.add_argument("--odom", type=int, default=50_000)
    ap.add_argument("--esc", type=int, default=50_000)
    ap.add_argument("--storage", choices=("mcap", "db3"), default="mcap")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="spinid-bench-") as tmp:
        t0 = time.perf_counter()
        bag = generate(Path(tmp) / "bench", args.imu, args.odom, args.esc, args.storage)
        size = sum(p.stat().st_size for p in bag.iterdir()) / 2**20
        n_msgs = args.imu + args.odom + args.esc
        print(f"bag: ROS 2 {args.storage}, {size:.1f} MiB, {args.imu} IMU + {args.odom} "
              f"odometry + {args.esc} ESC = {n_msgs} messages (written in "
              f"{time.perf_counter() - t0:.1f} s)")
        bare_loop(bag)                                   # warm the page cache
        t_bare, n = best_time(bare_loop, bag, args.repeat)
        assert n == n_msgs, (n, n_msgs)
        t_ours, df = best_time(read_log, bag, args.repeat)
        t_lib, df_lib = best_time(spinid_library_decode, bag, 1)
        assert df.attrs["spinid"]["profile"] == "fast-livo2-mavros"
        assert df.equals(df_lib), "vectorised and library decode disagree"
        table_mib = df.memory_usage(deep=True).sum() / 2**20
        m_bare, m_ours = peak_mib(bare_loop, bag), peak_mib(read_log, bag)
        print(f"table: {len(df)} rows x {len(df.columns)} columns, {table_mib:.1f} MiB, "
              f"{df.attrs['spinid']['rate_hz']:g} Hz")
        rows = [("bare rosbags AnyReader + deserialize", t_bare, m_bare),
                ("spinid read_log (vectorised decode)", t_ours, m_ours),
                ("spinid read_log (rosbags decode)", t_lib, None)]
        for name, t, m in rows:
            mem = f"peak {m:7.1f} MiB" if m is not None else ""
            print(f"{name:<38} {t:7.2f} s  {n_msgs / t:>10,.0f} msg/s  {mem}")
        print(f"throughput ratio spinid/bare: {t_bare / t_ours:.2f}x "
              f"(target >= 1.0x, stretch 3x); with rosbags decode: {t_bare / t_lib:.2f}x")
        print(f"peak memory / output table: {m_ours / table_mib:.2f}x (target <= 3x)")


if __name__ == "__main__":
    main()
