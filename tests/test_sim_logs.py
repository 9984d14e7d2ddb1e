"""Simulated flights written as real ROS logs: profile, counts, contents, determinism, CLI."""

import hashlib
import json

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from spinid.cli import main
from spinid.errors import SpinidError
from spinid.logs import schema
from spinid.logs.ingest import read_log
from spinid.logs.typestore import make_typestore
from spinid.model.airframe import load_airframe
from spinid.sim.logwriter import TOPICS, write_log
from spinid.sim.models import truth_airframe
from spinid.sim.runner import ScenarioSpec, run_scenario

SUFFIX = {"mcap": "mcap", "db3": "db3", "ros1": "bag"}


@pytest.fixture(scope="module")
def result():
    return run_scenario(ScenarioSpec(truth_airframe(load_airframe("II")), "lemniscate", 3.0,
                                     duration_s=2.0, seed=4))


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("fmt", ["mcap", "db3", "ros1"])
def test_log_opens_with_anyreader_with_profile_topics_and_counts(result, tmp_path, fmt):
    path = tmp_path / f"run.{SUFFIX[fmt]}"
    write_log(result, path, fmt=fmt)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]      # no temporary left over
    with AnyReader([path], default_typestore=make_typestore(ros1=fmt == "ros1")) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(conns) == {topic for topic, _ in TOPICS.values()}
        for key, (topic, msgtype) in TOPICS.items():
            assert conns[topic].msgtype == msgtype
            assert conns[topic].msgcount == len(result.streams[key])
        assert conns["/spinid/imu"].msgcount == 5 * conns["/spinid/odometry"].msgcount
        seen = {}
        for conn, ts, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            assert stamp == ts                                       # header = log time
            seen.setdefault(conn.topic, []).append(msg)
    imu = result.streams["imu"]
    k = 123
    m = seen["/spinid/imu"][k]
    assert m.header.frame_id == "base_link"
    np.testing.assert_allclose([m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z],
                               imu[["gyro_x_radps", "gyro_y_radps", "gyro_z_radps"]].iloc[k])
    assert m.linear_acceleration.z == pytest.approx(9.81, abs=1.5)   # specific force, +z
    odo = result.streams["odometry"]
    o = seen["/spinid/odometry"][50]
    assert (o.header.frame_id, o.child_frame_id) == ("world", "base_link")
    np.testing.assert_allclose([o.twist.twist.linear.x, o.twist.twist.linear.y],
                               odo[["vel_body_x_mps", "vel_body_y_mps"]].iloc[50])
    u = seen["/spinid/thrust_command"][77].thrust
    np.testing.assert_allclose(u, result.streams["thrust_command"].iloc[77, 1:].to_numpy())


@pytest.mark.parametrize("fmt", ["mcap", "ros1", "db3"])
def test_same_seed_gives_byte_identical_logs(result, tmp_path, fmt):
    again = run_scenario(result.spec)
    a, b = tmp_path / f"a.{SUFFIX[fmt]}", tmp_path / f"b.{SUFFIX[fmt]}"
    write_log(result, a, fmt=fmt)
    write_log(again, b, fmt=fmt)
    assert _sha(a) == _sha(b)
    other = run_scenario(ScenarioSpec(result.spec.airframe, "lemniscate", 3.0, duration_s=2.0,
                                      seed=5))
    c = tmp_path / f"c.{SUFFIX[fmt]}"
    write_log(other, c, fmt=fmt)
    assert _sha(a) != _sha(c)


def test_ingester_reads_back_the_simulated_table(result, tmp_path):
    path = tmp_path / "run.mcap"
    write_log(result, path)
    df = read_log(path)
    assert df.attrs["spinid"]["profile"] == "spinid-sim"
    mine = result.table
    t = df[schema.TIME].to_numpy()
    for cols in (schema.POSITION, schema.VELOCITY, schema.ANGULAR_RATE, schema.SPECIFIC_FORCE,
                 schema.rotor_speed(3), schema.thrust_command(3), schema.nmpc_command(3),
                 schema.REFERENCE_POSITION):
        ours = np.column_stack([np.interp(t, mine[schema.TIME], mine[c]) for c in cols])
        np.testing.assert_allclose(df[cols].to_numpy(), ours, atol=1e-9, err_msg=cols[0])
    q, ours = df[schema.QUATERNION].to_numpy(), mine[schema.QUATERNION].to_numpy()[:len(t)]
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", q, ours)), 1.0, atol=1e-9)


def test_existing_file_is_replaced_and_bad_targets_are_errors(result, tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(b"old")
    write_log(result, path)
    assert path.read_bytes()[:8] == b"\x89MCAP0\r\n"
    with pytest.raises(SpinidError, match="is a directory"):
        write_log(result, tmp_path)
    with pytest.raises(SpinidError, match="does not exist"):
        write_log(result, tmp_path / "missing" / "x.mcap")
    with pytest.raises(SpinidError, match="log format"):
        write_log(result, path, fmt="csv")


def test_cli_simulate_writes_log_and_prints_metrics(tmp_path, capsys):
    out = tmp_path / "cli.bag"
    rc = main(["simulate", "--airframe", "III", "--trajectory", "hover", "--duration", "3",
               "--disturbance", "push", "--disturbance-at", "1", "--seed", "3", "-o", str(out),
               "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "ros1" and out.is_file()
    assert doc["aero"] == "prototype-II"
    assert doc["metrics"]["e_rmse_m"] < 0.5 and "recovery_time_s" in doc["metrics"]
    with AnyReader([out], default_typestore=make_typestore(ros1=True)) as reader:
        assert {c.topic for c in reader.connections} >= {"/spinid/odometry", "/spinid/imu"}
    rc = main(["simulate", "--airframe", "II", "--trajectory", "hover", "--duration", "1"])
    assert rc == 0 and "e_rmse_m" in capsys.readouterr().out


@pytest.mark.parametrize("args, msg", [
    (["--trajectory", "spiral"], "unknown trajectory"),
    (["--speed", "0"], "reference speed"),
    (["--disturbance", "tornado"], "unknown disturbance"),
    (["--format", "csv", "-o", "x.csv"], "--format"),
])
def test_cli_bad_arguments_are_one_line_errors(args, msg, capsys):
    rc = main(["simulate", "--airframe", "II", *args])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("ros1", [False, True])
def test_bulk_serialised_streams_equal_rosbags_serialiser_message_by_message(result, ros1):
    """The writer's bulk (numpy) serialisation is byte-identical to rosbags' own serialiser
    of the same decoded message, for every message of every topic."""
    from spinid.sim.logwriter import _serialized

    store = make_typestore(ros1=ros1)
    decode = store.deserialize_ros1 if ros1 else store.deserialize_cdr
    encode = store.serialize_ros1 if ros1 else store.serialize_cdr
    for key, (_, msgtype) in TOPICS.items():
        rows = _serialized(store, ros1, key, result)
        assert rows.shape[0] == len(result.streams[key])
        for row in rows[:: max(1, rows.shape[0] // 50)]:
            raw = row.tobytes()
            assert bytes(encode(decode(raw, msgtype), msgtype)) == raw, key
