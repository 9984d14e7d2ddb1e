"""Every ROS container round-trips the same flight: files written by the real writers
(rosbags for ROS 2 mcap/db3 and ROS 1 bags, mcap-ros1-support for ROS 1 MCAP) give the same
table, and the vectorised decoder gives exactly the library decoders' numbers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_logs_synth import Flight, make_typestore, sim_bag, sim_messages, write_ros1_mcap

from spinid.logs import read_log, schema
from spinid.logs.ingest import build_table
from spinid.logs.resolve import choose_plan
from spinid.logs.sources import open_source


@pytest.fixture(scope="module")
def flight():
    return Flight(duration_s=4.0)


@pytest.fixture(scope="module")
def logs(tmp_path_factory, flight):
    d = tmp_path_factory.mktemp("formats")
    ros1_store = make_typestore(ros1=True)
    out = {"ros2-dir-mcap": sim_bag(d, flight, "mcap", "m"),
           "ros2-dir-db3": sim_bag(d, flight, "sqlite3", "s"),
           "ros1-bag": sim_bag(d, flight, "ros1", "r1"),
           "ros1-mcap": write_ros1_mcap(d / "r1.mcap", sim_messages(flight, ros1_store),
                                        ros1_store)}
    out["ros2-mcap"] = out["ros2-dir-mcap"] / "m.mcap"
    out["ros2-db3"] = out["ros2-dir-db3"] / "s.db3"
    return out


@pytest.fixture(scope="module")
def reference(logs):
    return read_log(logs["ros2-dir-mcap"])


@pytest.mark.parametrize("fmt", ["ros2-mcap", "ros2-dir-db3", "ros2-db3", "ros1-bag",
                                 "ros1-mcap"])
def test_every_container_gives_the_same_table(logs, reference, fmt):
    df = read_log(logs[fmt])
    meta = df.attrs["spinid"]
    assert meta["profile"] == "spinid-sim" and meta["warnings"] == []
    assert meta["sources"][0]["format"] == fmt
    assert list(df.columns) == list(reference.columns)
    pd.testing.assert_frame_equal(df, reference, check_exact=False, rtol=0, atol=1e-12)


@pytest.mark.parametrize("fmt", ["ros2-dir-mcap", "ros2-db3", "ros1-bag", "ros1-mcap"])
def test_vectorised_decode_equals_library_decode(logs, fmt):
    src = open_source(logs[fmt])
    try:
        plan = choose_plan(src)
        fast = build_table(src, plan)
        slow = build_table(src, plan, vectorised=False)
    finally:
        src.close()
    pd.testing.assert_frame_equal(fast, slow, check_exact=True)


def test_ros1_types_map_onto_the_ros2_profile(logs):
    src = open_source(logs["ros1-mcap"])
    try:
        assert src.format == "ros1-mcap"
        assert src.topics["/spinid/odometry"].type == "nav_msgs/msg/Odometry"
        assert src.topics["/spinid/imu"].count == 2001
    finally:
        src.close()


def test_truth_survives_ros1_mcap(logs, flight):
    df = read_log(logs["ros1-mcap"])
    t = df[schema.TIME].to_numpy()
    np.testing.assert_allclose(df[schema.ANGULAR_RATE], flight.omega_b(t), atol=1e-12)
    np.testing.assert_allclose(df[schema.VELOCITY], flight.velocity(t), atol=2e-4)
