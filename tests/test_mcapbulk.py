"""The bulk MCAP writer against the real readers and rosbags' own per-message writer."""

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from spinid.logs.typestore import make_typestore
from spinid.sim import mcapbulk
from spinid.sim.mcapbulk import BulkStream, time_order, write_mcap

STORE = make_typestore()


def _vector3_stream(topic: str, stamps_ns: np.ndarray, seed: int) -> BulkStream:
    """Real ``geometry_msgs/msg/Vector3Stamped`` CDR from rosbags' serialiser."""
    rng = np.random.default_rng(seed)
    T = STORE.types
    msgtype = "geometry_msgs/msg/Vector3Stamped"
    rows = []
    for ns in stamps_ns.tolist():
        msg = T[msgtype](header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id="base_link"), vector=T["geometry_msgs/msg/Vector3"](*rng.normal(size=3)))
        rows.append(np.frombuffer(bytes(STORE.serialize_cdr(msg, msgtype)), dtype=np.uint8))
    data = np.stack(rows) if rows else np.zeros((0, 56), dtype=np.uint8)
    return BulkStream(topic, msgtype, STORE.generate_msgdef(msgtype, ros_version=2)[0],
                      stamps_ns, data)


def _streams(n_fast: int = 3000) -> list[BulkStream]:
    """A 1 kHz and a 333 Hz stream (every /slow stamp ties with a /fast one: the tie order)
    and an empty one."""
    fast = np.arange(n_fast, dtype=np.int64) * 1_000_000
    slow = fast[::3].copy()
    return [_vector3_stream("/fast", fast, 1), _vector3_stream("/slow", slow, 2),
            _vector3_stream("/never", np.zeros(0, dtype=np.int64), 3)]


def _rosbags_reference(streams, tmp_path: Path) -> Path:
    """The same messages written one by one by rosbags' rosbag2 writer (storage mcap)."""
    with Writer(tmp_path / "ref", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = [writer.add_connection(s.topic, s.msgtype, typestore=STORE) for s in streams]
        for k, row, ns in zip(*(a.tolist() for a in time_order(streams)), strict=True):
            writer.write(conns[k], ns, streams[k].data[row].tobytes())
    return tmp_path / "ref" / "ref.mcap"


def _messages(path: Path):
    with AnyReader([path], default_typestore=STORE) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        return counts, [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


@pytest.mark.parametrize("compress", [False, True])
def test_bulk_mcap_reads_back_like_rosbags_per_message_writer(tmp_path, monkeypatch, compress):
    monkeypatch.setattr(mcapbulk, "CHUNK_BYTES", 50_000)          # several chunks
    streams = _streams()
    path = tmp_path / "bulk.mcap"
    with path.open("wb") as fh:
        write_mcap(fh, streams, compress=compress)
    ours_counts, ours = _messages(path)
    ref_counts, ref = _messages(_rosbags_reference(streams, tmp_path))
    assert ours == ref and len(ours) == sum(len(s.stamps_ns) for s in streams)
    assert ours_counts == ref_counts == {"/fast": 3000, "/slow": len(streams[1].stamps_ns),
                                         "/never": 0}
    with path.open("rb") as fh:                                    # mcap's own reader, CRCs on
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(ours)
        assert len(summary.chunk_indexes) > 3
        assert {c.compression for c in summary.chunk_indexes} == {"zstd" if compress else ""}
        by_channel = [(summary.channels[m.channel_id].topic, m.log_time, m.data)
                      for _, _, m in reader.iter_messages(log_time_order=False)]
    assert by_channel == ours


@pytest.mark.filterwarnings("ignore:(start|end)_time is deprecated")
def test_time_window_reads_use_the_chunk_indexes(tmp_path, monkeypatch):
    """A log-time window read (chunk and message indexes) returns exactly that window."""
    monkeypatch.setattr(mcapbulk, "CHUNK_BYTES", 20_000)
    streams = _streams(1000)
    path = tmp_path / "bulk.mcap"
    with path.open("wb") as fh:
        write_mcap(fh, streams)
    with path.open("rb") as fh:
        got = [m.log_time for _, _, m in make_reader(fh).iter_messages(
            topics=["/fast"], start_time=200_000_000, end_time=300_000_000)]
    assert got == list(range(200_000_000, 300_000_000, 1_000_000))


def test_same_streams_give_the_same_bytes(tmp_path):
    streams = _streams(500)
    for name in ("a.mcap", "b.mcap"):
        with (tmp_path / name).open("wb") as fh:
            write_mcap(fh, streams)
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()
