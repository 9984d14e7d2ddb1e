"""Bad input: each case gives one clear line naming the file and topic/column, through the
library (LogError) and the CLI (exit code 2 for errors; 0 with a warning when salvaged).
Inputs are never modified."""

from __future__ import annotations

import hashlib
import os
import re
import sqlite3
import stat

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from rosbags.typesys import get_types_from_msg
from test_logs_synth import (
    NS,
    Flight,
    header,
    make,
    make_typestore,
    sim_bag,
    sim_messages,
    write_neurobem_csv,
    write_rosbag,
)

from spinid.cli import main
from spinid.errors import LogError
from spinid.logs import read_log, schema


@pytest.fixture(scope="module")
def flight():
    return Flight(duration_s=4.0)


@pytest.fixture(scope="module")
def good(tmp_path_factory, flight):
    return sim_bag(tmp_path_factory.mktemp("good"), flight, "mcap", "sim")


def cli(capsys, *args):
    rc = main(["ingest", *map(str, args)])
    out = capsys.readouterr()
    return rc, out.out, out.err


def expect_error(capsys, path, pattern, tmp_path, *extra):
    with pytest.raises(LogError, match=pattern):
        read_log(path, **_kwargs(extra))
    rc, _out, err = cli(capsys, path, "-o", tmp_path / "out.parquet", *extra)
    assert rc == 2
    assert err.startswith("spinid: error: ") and err.count("\n") == 1
    assert "Traceback" not in err
    assert re.search(pattern, err), err
    assert not (tmp_path / "out.parquet").exists()


def expect_warning(capsys, path, needle, tmp_path):
    """The CLI ingests (exit 0) and prints the repair as a one-line warning."""
    rc, out, err = cli(capsys, path, "-o", tmp_path / "repaired.parquet")
    assert rc == 0 and out.startswith("wrote ")
    lines = [x for x in err.splitlines() if needle in x]
    assert lines and all(x.startswith("spinid: warning: ") for x in lines), err


def _kwargs(extra):
    kw = {}
    for flag, value in zip(extra[::2], extra[1::2], strict=True):
        kw[{"--profile": "profile", "--topics": "topic_map", "--msg-dir": "msg_dirs"}[flag]] = \
            [value] if flag == "--msg-dir" else value
    return kw


def with_imu(flight, edit):
    store = make_typestore()
    msgs = sim_messages(flight, store)
    typ, items = msgs["/spinid/imu"]
    msgs["/spinid/imu"] = (typ, edit(items))
    return msgs, store


# ------------------------------------------------------------- truncated / corrupted files

def test_truncated_mcap_is_salvaged_with_a_warning(capsys, good, tmp_path):
    data = (good / "sim.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.85)])     # rosbags closes chunks at 1 MiB
    df = read_log(cut)
    (warning,) = df.attrs["spinid"]["warnings"]
    assert "cut.mcap: MCAP file is truncated" in warning and "salvaged" in warning
    assert 0.5 < df[schema.TIME].iloc[-1] < 3.5
    rc, out, err = cli(capsys, cut, "-o", tmp_path / "cut.parquet")
    assert rc == 0 and "wrote" in out
    assert err.startswith("spinid: warning: ") and "salvaged" in err


def test_mcap_truncated_before_any_message(capsys, good, tmp_path):
    cut = tmp_path / "stub.mcap"
    cut.write_bytes((good / "sim.mcap").read_bytes()[:2000])
    expect_error(capsys, cut, r"stub\.mcap: MCAP file is truncated .*no complete message "
                              "could be recovered", tmp_path)


def test_truncated_ros1_bag_suggests_reindex(capsys, flight, tmp_path):
    bag = sim_bag(tmp_path, flight, "ros1", "r")
    data = bag.read_bytes()
    bag.write_bytes(data[: int(len(data) * 0.6)])
    expect_error(capsys, bag, r"r\.bag: ROS 1 bag index is damaged .*rosbag reindex", tmp_path)


def test_unindexed_ros1_bag(capsys, flight, tmp_path):
    """What an interrupted `rosbag record` leaves: chunks but index_pos = 0, no index."""
    bag = sim_bag(tmp_path, flight, "ros1", "live")
    data = bytearray(bag.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    index_pos = int.from_bytes(data[at:at + 8], "little")
    data[at:at + 8] = bytes(8)
    bag.write_bytes(bytes(data[:index_pos]))
    expect_error(capsys, bag, r"live\.bag: ROS 1 bag is not indexed .*rosbag reindex", tmp_path)


@pytest.mark.parametrize("suffix, kind", [(".bag", "ROS 1 bag"), (".mcap", "MCAP file"),
                                          (".ulg", "PX4 ULog"), (".db3", "SQLite bag")])
def test_garbage_files_are_named_as_corrupted(capsys, tmp_path, suffix, kind):
    path = tmp_path / f"junk{suffix}"
    path.write_bytes(np.random.default_rng(3).bytes(4096))
    expect_error(capsys, path, rf"junk\{suffix}: not a valid {kind} .*corrupted", tmp_path)


def test_corrupted_mcap_middle_keeps_the_readable_prefix(good, tmp_path):
    src = good / "sim.mcap"
    with src.open("rb") as fh:
        chunks = sorted(make_reader(fh).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    data = bytearray(src.read_bytes())
    second = chunks[1]
    first_record = second.chunk_start_offset + 9 + 28 + 4 + len(second.compression) + 8
    assert data[first_record] == 0x05                  # a message record: break its length
    data[first_record + 1:first_record + 9] = (2**40).to_bytes(8, "little")
    path = tmp_path / "mid.mcap"
    path.write_bytes(bytes(data))
    df = read_log(path)
    (warning,) = df.attrs["spinid"]["warnings"]
    assert "mid.mcap: bag data unreadable after" in warning and "salvaged" in warning
    assert df[schema.TIME].iloc[-1] < 3.9


def test_truncated_ulog_warns(capsys, shared_data, tmp_path):
    data = (shared_data / "px4" / "quadrotor_local.ulg").read_bytes()
    path = tmp_path / "cut.ulg"
    path.write_bytes(data[: len(data) // 2])
    df = read_log(path)
    assert any("cut.ulg: ULog is truncated (its last message is cut off at byte" in w
               for w in df.attrs["spinid"]["warnings"])
    expect_warning(capsys, path, "ULog is truncated", tmp_path)


def test_truncated_csv_drops_the_partial_row(capsys, tmp_path, flight):
    path = write_neurobem_csv(tmp_path / "m.csv", Flight(n_rotors=4))
    text = path.read_text()
    path.write_text(text[: len(text) - 200])
    df = read_log(path)
    assert any(w.startswith(f"{path}: columns (") and "1 NaN/Inf or invalid sample(s)" in w
               for w in df.attrs["spinid"]["warnings"])
    expect_warning(capsys, path, "1 NaN/Inf or invalid sample(s)", tmp_path)


# ------------------------------------------------------------------ empty / not a bag

def test_empty_bag(capsys, tmp_path):
    store = make_typestore()
    msgs = {k: (v[0], []) for k, v in sim_messages(Flight(duration_s=1.0), store).items()}
    bag = write_rosbag(tmp_path / "empty", msgs, store)
    expect_error(capsys, bag, r"empty: bag contains no messages \(8 topic\(s\) declared\)",
                 tmp_path)


def test_zero_byte_file(capsys, tmp_path):
    path = tmp_path / "zero.mcap"
    path.write_bytes(b"")
    expect_error(capsys, path, r"zero\.mcap: file is empty", tmp_path)


def test_directory_that_is_not_a_bag(capsys, tmp_path):
    d = tmp_path / "photos"
    d.mkdir()
    (d / "a.jpg").write_bytes(b"\xff\xd8")
    expect_error(capsys, d, r"photos: directory is not a ROS 2 bag \(no metadata.yaml; "
                            r"contains a.jpg\)", tmp_path)


def test_missing_path_and_unknown_format(capsys, tmp_path):
    expect_error(capsys, tmp_path / "nope.bag", r"nope\.bag: no such file or directory",
                 tmp_path)
    path = tmp_path / "notes.txt"
    path.write_text("hello")
    expect_error(capsys, path, r"notes\.txt: unknown log format", tmp_path)


# ---------------------------------------------------------------- topics and definitions

def test_missing_required_topic_names_topic_and_profile(capsys, flight, tmp_path):
    store = make_typestore()
    msgs = sim_messages(flight, store)
    del msgs["/spinid/imu"]
    bag = write_rosbag(tmp_path / "noimu", msgs, store)
    expect_error(capsys, bag, r"noimu: profile spinid-sim needs signal\(s\) this log lacks: "
                              r"angular_rate: topic /spinid/imu is not in the log; "
                              r"specific_force: topic /spinid/imu is not in the log",
                 tmp_path, "--profile", "spinid-sim")
    expect_error(capsys, bag, r"noimu: no topic profile matches this log .*spinid-sim: "
                              r"angular_rate: topic /spinid/imu is not in the log", tmp_path)


def test_undefined_message_type_suggests_msg_dir(capsys, flight, tmp_path):
    store = make_typestore()
    store.register(get_types_from_msg("std_msgs/Header header\nfloat64[] v\n",
                                      "acme_msgs/msg/Speeds"))
    msgs = sim_messages(flight, store)
    msgs["/acme/speeds"] = ("acme_msgs/msg/Speeds", [
        (n, make(store, "acme_msgs/msg/Speeds", {"header": header(n, ""), "v": [1.0, 2.0]}))
        for n, _ in msgs["/spinid/rotor_speeds"][1]])
    bag = write_rosbag(tmp_path / "acme", msgs, store, storage="sqlite3")
    with sqlite3.connect(next(bag.glob("*.db3"))) as con:      # recorder without definitions
        con.execute("DELETE FROM message_definitions")
    tmap = tmp_path / "map.toml"
    tmap.write_text('profile = "spinid-sim"\n[signals.rotor_speed]\ntopic = "/acme/speeds"\n'
                    'type = "acme_msgs/msg/Speeds"\nfields = ["v"]\n')
    expect_error(capsys, bag, r"rotor_speed: topic /acme/speeds: message type "
                              r"acme_msgs/msg/Speeds has no definition .*pass --msg-dir DIR "
                              r"holding acme_msgs/msg/Speeds\.msg", tmp_path, "--topics", tmap)
    rc = main(["inspect", str(bag)])
    out = capsys.readouterr().out
    assert rc == 0 and "acme_msgs/msg/Speeds has no definition (pass --msg-dir)" in out


# ------------------------------------------------------------------------ bad samples

def test_nan_run_becomes_a_gap_with_a_warning(capsys, flight, tmp_path):
    def poison(items):
        for ns, msg in items:
            if 1.5e9 <= ns < 1.7e9:
                msg.angular_velocity.y = float("nan")
            if ns == 3 * NS:
                msg.linear_acceleration.x = float("inf")
        return items
    bag = write_rosbag(tmp_path / "nan", *with_imu(flight, poison))
    df = read_log(bag)
    warns = df.attrs["spinid"]["warnings"]
    assert any("nan: topic /spinid/imu (angular_rate): 100 NaN/Inf or invalid sample(s) in "
               "1 run(s), longest 0.202 s from t=1.498 s" in w for w in warns), warns
    assert any("(specific_force): 1 NaN/Inf" in w for w in warns)
    assert df[schema.SEGMENT].nunique() == 2 and np.isfinite(df.to_numpy()).all()
    rc, _out, err = cli(capsys, bag, "-o", tmp_path / "nan.parquet")
    assert rc == 0 and "spinid: warning: " in err and "NaN/Inf" in err


def test_all_nan_required_signal_is_an_error(capsys, flight, tmp_path):
    def poison(items):
        for _ns, msg in items:
            msg.angular_velocity.x = float("nan")
        return items
    bag = write_rosbag(tmp_path / "allnan", *with_imu(flight, poison))
    expect_error(capsys, bag, r"allnan: topic /spinid/imu \(angular_rate\): every sample is "
                              r"NaN/Inf or flagged invalid", tmp_path)


def test_out_of_order_and_duplicated_stamps_are_repaired(capsys, flight, tmp_path):
    def shuffle(items):
        items = list(items)                                  # receive times stay in order
        items[100], items[101] = (items[100][0], items[101][1]), (items[101][0], items[100][1])
        items[500] = (items[500][0], items[499][1])           # header stamp duplicated
        return items
    bag = write_rosbag(tmp_path / "order", *with_imu(flight, shuffle))
    df = read_log(bag)
    warns = df.attrs["spinid"]["warnings"]
    assert any("topic /spinid/imu (angular_rate): 1 timestamp(s) out of order (largest step "
               "back 0.0020 s); samples sorted by time" in w for w in warns), warns
    assert any("(angular_rate): 1 duplicated timestamp(s); kept the first sample" in w
               for w in warns)
    t = df[schema.TIME].to_numpy()
    np.testing.assert_allclose(df[schema.ANGULAR_RATE], flight.omega_b(t), atol=2e-3)
    expect_warning(capsys, bag, "out of order", tmp_path)
    expect_warning(capsys, bag, "duplicated timestamp", tmp_path)


def test_clock_jump_falls_back_to_receive_time(capsys, flight, tmp_path):
    def jump(items):
        for ns, msg in items:
            if ns >= 2 * NS:                         # sensor clock re-synced mid-flight
                msg.header.stamp.sec += 3600
        return items
    bag = write_rosbag(tmp_path / "jump", *with_imu(flight, jump))
    df = read_log(bag)
    warns = df.attrs["spinid"]["warnings"]
    assert any("jump: topic /spinid/imu (angular_rate): clock jump, header.stamp jumps "
               "3600.000 s against the receive time at t=2.000 s" in w and
               "using the log's receive time" in w for w in warns), warns
    assert df.attrs["spinid"]["signals"]["angular_rate"]["time"] == "log time"
    t = df[schema.TIME].to_numpy()
    np.testing.assert_allclose(df[schema.ANGULAR_RATE], flight.omega_b(t), atol=1e-9)
    expect_warning(capsys, bag, "clock jump", tmp_path)


def test_clock_drift_is_not_a_jump(flight, tmp_path):
    """Sim-time stamps recorded on a wall clock running 25% faster drift apart steadily."""
    store = make_typestore()
    msgs = sim_messages(flight, store)
    wall = {k: [int(ns * 1.25) + 1_700_000_000 * NS for ns, _ in items]
            for k, (_, items) in msgs.items()}
    df = read_log(write_rosbag(tmp_path / "drift", msgs, store, log_times=wall))
    assert df.attrs["spinid"]["warnings"] == []
    assert df.attrs["spinid"]["signals"]["angular_rate"]["time"] == "header.stamp"
    assert df[schema.TIME].iloc[-1] == pytest.approx(4.0)


def test_backward_clock_jump_without_fallback_is_an_error(capsys, tmp_path):
    path = write_neurobem_csv(tmp_path / "jump.csv", Flight(n_rotors=4))
    frame = pd.read_csv(path)
    frame.loc[1000:, "t"] -= 50.0
    frame.to_csv(path, index=False)
    expect_error(capsys, path, r"jump\.csv: columns \(\w+\): clock jump, t \[s\] steps back "
                               r"49\.99\d s after t=2\.498 s \(sample 1000\); cannot order",
                 tmp_path)


# ----------------------------------------------------------------------- inputs untouched

def test_inputs_are_opened_read_only_and_unchanged(capsys, flight, tmp_path):
    bag = sim_bag(tmp_path, flight, "sqlite3", "ro")
    files = sorted(bag.iterdir())
    digest = {f: hashlib.sha256(f.read_bytes()).hexdigest() for f in files}
    for f in files:
        f.chmod(stat.S_IRUSR | stat.S_IRGRP)
    bag.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        rc, _out, _err = cli(capsys, bag, "-o", tmp_path / "ro.parquet")
        assert rc == 0
        rc = main(["inspect", str(bag)])
        assert rc == 0
        assert sorted(bag.iterdir()) == files
        assert {f: hashlib.sha256(f.read_bytes()).hexdigest() for f in files} == digest
    finally:
        bag.chmod(0o755)
        for f in files:
            os.chmod(f, 0o644)
    rc, _out, err = cli(capsys, bag, "-o", bag)
    assert rc == 2 and "would overwrite the input log" in err
