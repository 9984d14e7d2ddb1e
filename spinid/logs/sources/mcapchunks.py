"""Fast path for indexed, chunked MCAP files (ROS 1 or ROS 2 profile).

The mcap library reads the summary (chunk index, channels, statistics), each chunk record
and decompresses it (:func:`mcap.stream_reader.get_chunk_data_stream`, CRC checked). Inside a
decompressed chunk, message records (MCAP spec: opcode ``0x05``, uint64 length, then
channel id u16, sequence u32, log time u64, publish time u64, payload) are located through
the chunk's MessageIndex records (or, without them, by walking the record headers), and each
wanted channel's payloads are handed to
:meth:`~spinid.logs.sources.base.TopicDecoder.add_block` as offsets into the chunk buffer, so
no per-message Python object is ever made. Files this path cannot vouch for (no chunk index,
message counts that do not match the statistics) are read by the library readers instead.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import CRCValidationError, get_chunk_data_stream

from spinid.errors import LogError
from spinid.logs.rawdecode import gather

_HEADER = struct.Struct("<BQ").unpack_from
_MESSAGE = 0x05


class NotApplicable(Exception):
    """The file lacks what the fast path relies on."""


def _message_records(buf: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Offsets and lengths of the message records in a decompressed chunk."""
    pos, end = 0, len(buf)
    offs, lens = [], []
    while pos < end:
        op, length = _HEADER(buf, pos)
        if op == _MESSAGE:
            offs.append(pos)
            lens.append(length)
        pos += 9 + length
    if pos != end:
        raise NotApplicable("chunk records overrun the chunk")
    return np.asarray(offs, dtype=np.int64), np.asarray(lens, dtype=np.int64)


def _indexed(fh, offset: int) -> np.ndarray:
    """Message offsets inside the chunk from one MessageIndex record (MCAP spec: opcode
    0x07, uint64 length, channel id u16, uint32 byte length, then (log time, offset) u64
    pairs)."""
    fh.seek(offset)
    op, length = _HEADER(fh.read(9), 0)
    body = fh.read(length)
    if op != 0x07 or len(body) != length:
        raise NotApplicable("unreadable message index")
    n = int.from_bytes(body[2:6], "little")
    pairs = np.frombuffer(body, dtype="<u8", count=n // 8, offset=6).reshape(-1, 2)
    return pairs[:, 1].astype(np.int64)


def _chunk_data(fh, path: Path, offset: int) -> bytes:
    """The decompressed, CRC-checked data of the chunk record at ``offset``.

    Raises
    ------
    LogError
        One line naming the file and the chunk when it is damaged (CRC mismatch, a
        compressed stream that does not decompress, a truncated record).
    """
    fh.seek(offset + 9)
    try:
        chunk = Chunk.read(ReadDataStream(fh))
        stream, size = get_chunk_data_stream(chunk, validate_crc=True)
        return stream.read(size)
    except CRCValidationError as exc:
        cause = f"CRC {exc.actual:#010x} of its data, {exc.expected:#010x} recorded"
    except Exception as exc:   # zstd/lz4 errors, truncated records: the library's own types
        cause = f"{type(exc).__name__}: {' '.join(str(exc).split())[:120]}"
    raise LogError(f"{path}: damaged MCAP chunk at byte {offset} ({cause}); the file is "
                   "corrupt: copy or record it again")


def read_chunked(path: Path, topics: Iterable[str], sink: Callable, progress=None) -> int:
    """Feed every message of ``topics`` to ``sink(topic, buf, offsets, lengths, log_ns)``.

    Returns the number of messages delivered; raises :class:`NotApplicable` (before calling
    ``sink``) when the file has no usable chunk index.
    """
    wanted = set(topics)
    with path.open("rb") as fh:
        try:
            summary = make_reader(fh).get_summary()
        except Exception as exc:  # damaged summary: the caller salvages instead
            raise NotApplicable(str(exc)) from None
        if summary is None or not summary.chunk_indexes or summary.statistics is None:
            raise NotApplicable("no chunk index")
        channels = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in wanted}
        expected = sum(summary.statistics.channel_message_counts.get(c, 0) for c in channels)
        chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        if any(c.compression not in ("", "zstd", "lz4") for c in chunks):
            raise NotApplicable("unsupported chunk compression")
        delivered = 0
        for index in chunks:
            indexed = index.message_index_offsets
            if indexed and not any(cid in channels for cid in indexed):
                continue
            buf = _chunk_data(fh, path, index.chunk_start_offset)
            size = len(buf)
            u8 = np.frombuffer(buf, np.uint8)
            if indexed:
                located = {cid: _indexed(fh, indexed[cid]) for cid in channels if cid in indexed}
            else:
                offs, _lens = _message_records(buf)
                chan = gather(u8, offs, 9, "<u2") if offs.size else offs
                located = {cid: offs[chan == cid] for cid in channels}
            for cid, o in located.items():
                if not o.size:
                    continue
                if (o + 31 > size).any() or (u8[o] != _MESSAGE).any() or \
                        (gather(u8, o, 9, "<u2") != cid).any():
                    raise NotApplicable("message index does not match the chunk")
                n = gather(u8, o, 1, "<u8").astype(np.int64)
                if (n < 22).any() or (o + 9 + n > size).any():
                    raise NotApplicable("a message record overruns its chunk")
                log_ns = gather(u8, o, 15, "<u8").astype(np.int64)
                sink(channels[cid], buf, o + 31, n - 22, log_ns)
                delivered += int(o.size)
                if progress is not None:
                    progress(int(o.size))
    if delivered != expected:
        raise NotApplicable(f"found {delivered} messages in chunks, statistics say {expected}")
    return delivered
