"""Write a ROS 2-profile MCAP file from whole streams of already-serialised messages.

The simulator serialises each stream at once (:func:`spinid.sim.bulkcdr.encode`, one
``(n, size)`` byte array per topic), so writing one message at a time through a generic writer
(rosbags' or mcap's ``add_message``, about 50 k and 130 k messages/s here) costs more than
the flight itself. This writer lays out the two per-message records of the MCAP
specification (https://mcap.dev/spec) with numpy, a whole chunk at a time:

* Message (opcode 0x05): ``uint64`` record length, ``uint16`` channel id, ``uint32``
  sequence, ``uint64`` log time, ``uint64`` publish time [ns], then the CDR bytes;
* Message Index (opcode 0x07), one per channel and chunk: ``uint16`` channel id, ``uint32``
  byte length, then ``(uint64 log time, uint64 offset in the chunk)`` per message.

Every other record (Header, Schema, Channel, Chunk, Chunk Index, Statistics, Summary Offset,
Data End, Footer) is the ``mcap`` library's own (:mod:`mcap.records`). The file has the
layout ``ros2 bag record -s mcap`` and rosbags write: ``ros2`` profile, ``ros2msg`` schemas,
``cdr`` channels, a summary with chunk indexes and statistics, chunks of about 1 MiB,
optionally zstd-compressed. It opens with :class:`rosbags.highlevel.AnyReader` and
:func:`mcap.reader.make_reader`. Message log and publish times are the header stamps.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

#: opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_HEAD = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"),
                          ("sequence", "<u4"), ("log_time", "<u8"), ("publish_time", "<u8")])
CHUNK_BYTES = 1 << 20


@dataclass(frozen=True)
class BulkStream:
    """One topic: its ROS 2 type and definition, and every message already serialised.

    Attributes
    ----------
    topic : e.g. ``"/spinid/imu"``.
    msgtype : ROS 2 type name, e.g. ``"sensor_msgs/msg/Imu"``.
    msgdef : the ``ros2msg`` schema text (the type's ``.msg`` with its dependencies, as
        rosbags' ``generate_msgdef`` writes it).
    stamps_ns : ``(n,)`` int64 log times [ns], non-decreasing.
    data : ``(n, size)`` uint8, row ``i`` the CDR bytes of message ``i``.
    """

    topic: str
    msgtype: str
    msgdef: str
    stamps_ns: np.ndarray
    data: np.ndarray


def _records(stream: BulkStream, channel_id: int) -> np.ndarray:
    """``(n, 31 + size)`` uint8: every Message record of one stream."""
    n, size = stream.data.shape
    head = np.zeros(n, dtype=_MESSAGE_HEAD)
    head["opcode"] = Opcode.MESSAGE
    head["length"] = _MESSAGE_HEAD.itemsize - 9 + size
    head["channel"] = channel_id
    head["log_time"] = head["publish_time"] = stream.stamps_ns
    return np.hstack([head.view(np.uint8).reshape(n, _MESSAGE_HEAD.itemsize), stream.data])


def _message_index(channel_id: int, times: np.ndarray, offsets: np.ndarray) -> bytes:
    """One Message Index record (opcode 0x07)."""
    entries = np.column_stack([times, offsets]).astype("<u8").tobytes()
    return struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + len(entries), channel_id,
                       len(entries)) + entries


def time_order(streams: Sequence[BulkStream]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(stream index, row, stamp [ns])`` of every message in log-time order (ties: stream
    order)."""
    ranks = np.concatenate([np.full(len(s.stamps_ns), k) for k, s in enumerate(streams)])
    rows = np.concatenate([np.arange(len(s.stamps_ns)) for s in streams])
    times = np.concatenate([np.asarray(s.stamps_ns, dtype=np.int64) for s in streams])
    order = np.lexsort((ranks, times))
    return ranks[order], rows[order], times[order]


def _chunk_payload(records: Sequence[np.ndarray], rank: np.ndarray, row: np.ndarray) -> bytes:
    """The records of one chunk back to back: row ``i`` is message ``row[i]`` of stream
    ``rank[i]``. Rows are laid out padded to the widest record, then the padding is dropped
    (row-major boolean selection), so no per-message Python loop runs."""
    widths = np.array([r.shape[1] for r in records])
    padded = np.empty((len(rank), widths.max()), dtype=np.uint8)
    for k, recs in enumerate(records):
        mine = rank == k
        padded[mine, :widths[k]] = recs[row[mine]]
    return padded[np.arange(widths.max()) < widths[rank][:, None]].tobytes()


def _write_record(out: BinaryIO, record) -> int:
    """Write one :mod:`mcap.records` record; its length in bytes."""
    builder = RecordBuilder()
    record.write(builder)
    return out.write(builder.end())


def write_mcap(out: BinaryIO, streams: Sequence[BulkStream], *, compress: bool = False,
               library: str = "spinid") -> None:
    """Write ``streams`` to the binary file ``out`` as one ROS 2 MCAP file.

    Parameters
    ----------
    out : a file opened ``"wb"`` (seekable or not).
    streams : the topics in channel order (channel and schema ids 1, 2, ...).
    compress : zstd-compress each chunk.
    library : the Header record's writer name.
    """
    import zstandard

    out.write(MCAP0_MAGIC)
    pos = len(MCAP0_MAGIC) + _write_record(out, Header(profile="ros2", library=library))
    schemas = [Schema(id=k, name=s.msgtype, encoding="ros2msg", data=s.msgdef.encode())
               for k, s in enumerate(streams, start=1)]
    channels = [Channel(id=k, topic=s.topic, message_encoding="cdr", schema_id=k,
                        metadata={"offered_qos_profiles": ""})
                for k, s in enumerate(streams, start=1)]
    for record in (*schemas, *channels):
        pos += _write_record(out, record)

    rank, row, times = time_order(streams)
    records = [_records(s, k) for k, s in enumerate(streams, start=1)]
    widths = np.array([r.shape[1] for r in records], dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(widths[rank])])
    chunk_of = start[:-1] // CHUNK_BYTES
    bounds = np.flatnonzero(np.diff(chunk_of)) + 1
    edges = zip(np.r_[0, bounds], np.r_[bounds, len(rank)], strict=True) if len(rank) else ()
    indexes = []
    for lo, hi in edges:
        payload = _chunk_payload(records, rank[lo:hi], row[lo:hi])
        data = zstandard.compress(payload) if compress else payload
        chunk = Chunk(compression="zstd" if compress else "", data=data,
                      message_start_time=int(times[lo]), message_end_time=int(times[hi - 1]),
                      uncompressed_crc=zlib.crc32(payload), uncompressed_size=len(payload))
        chunk_start = pos
        pos += _write_record(out, chunk)
        offsets, index_start = {}, pos
        in_chunk = start[lo:hi] - start[lo]
        for k in np.unique(rank[lo:hi]).tolist():
            mine = rank[lo:hi] == k
            offsets[k + 1] = pos
            pos += out.write(_message_index(k + 1, times[lo:hi][mine], in_chunk[mine]))
        indexes.append(ChunkIndex(
            message_start_time=chunk.message_start_time,
            message_end_time=chunk.message_end_time, chunk_start_offset=chunk_start,
            chunk_length=index_start - chunk_start, message_index_offsets=offsets,
            message_index_length=pos - index_start, compression=chunk.compression,
            compressed_size=len(data), uncompressed_size=len(payload)))
    pos += _write_record(out, DataEnd(data_section_crc=0))

    summary = RecordBuilder()
    groups = []
    statistics = Statistics(
        attachment_count=0, channel_count=len(channels),
        channel_message_counts={k: len(s.stamps_ns) for k, s in enumerate(streams, start=1)},
        chunk_count=len(indexes), message_count=len(rank),
        message_start_time=int(times[0]) if len(times) else 0,
        message_end_time=int(times[-1]) if len(times) else 0, metadata_count=0,
        schema_count=len(schemas))
    for opcode, group in ((Opcode.SCHEMA, schemas), (Opcode.CHANNEL, channels),
                          (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, indexes)):
        group_start = summary.count
        for record in group:
            record.write(summary)
        groups.append(SummaryOffset(group_opcode=opcode, group_start=pos + group_start,
                                    group_length=summary.count - group_start))
    offsets_start = pos + summary.count
    for group in groups:
        group.write(summary)
    summary_bytes = summary.end()
    footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, pos, offsets_start)
    out.write(summary_bytes)
    _write_record(out, Footer(summary_start=pos, summary_offset_start=offsets_start,
                              summary_crc=zlib.crc32(footer_head, zlib.crc32(summary_bytes))))
    out.write(MCAP0_MAGIC)
