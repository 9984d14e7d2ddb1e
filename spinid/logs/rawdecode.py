"""Vectorised decoding of serialized ROS messages straight from their bytes.

In a serialized message every number sits at a byte offset that depends only on the
lengths of the strings and sequences that precede it. For a batch of messages we walk one
*template* with the type's definition, recording the offsets of the requested fields and of
every length prefix met on the way; every other message of the same byte length whose length
prefixes (and CDR encapsulation header) equal the template's has, by induction, exactly the
same layout, so each requested field is read for all of them at once as a strided numpy
view. Messages that differ get a template of their own. The numbers are the very bytes
rosbags' deserializer reads (``tests/test_logs_rawdecode.py`` proves equality), but the
per-message Python work is one list append instead of building message objects.

Wire formats: ROS 2 CDR (XCDR1: 4-byte encapsulation header, primitives aligned to their
size relative to the payload start, strings NUL-terminated) and ROS 1 (packed, little
endian, strings without NUL). Types outside this (``wstring``, ``float128``) raise
:class:`Unsupported` and the caller falls back to the library's own decoder.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterable

import numpy as np
from rosbags.interfaces import Nodetype

from spinid.logs.fieldpath import ALL, PathError, Token, ragged_to_array, values_from_object

_SIZES = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
          "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8}
_DTYPES = {"bool": "u1", "byte": "i1", "char": "u1", "int8": "i1", "uint8": "u1",
           "int16": "i2", "uint16": "u2", "int32": "i4", "uint32": "u4", "int64": "i8",
           "uint64": "u8", "float32": "f4", "float64": "f8"}
_STRINGS = ("string", "wstring")


class Unsupported(Exception):
    """The message uses a construct the vectorised decoder does not handle."""


class Malformed(Exception):
    """A message's bytes do not fit its definition (truncated or corrupted)."""


def _is_numeric(desc) -> bool:
    return desc[0] == Nodetype.BASE and desc[1][0] in _SIZES


def resolve_path(fielddefs: dict, msgtype: str, tokens: tuple[Token, ...]) -> int | None:
    """Number of values ``tokens`` selects in a ``msgtype`` message (``None``: varies).

    Raises :class:`PathError` naming the offending segment when the path does not exist or
    does not end on numbers.
    """
    if msgtype not in fielddefs:
        raise PathError(f"no definition of message type {msgtype}")
    fields = dict(fielddefs[msgtype][1])
    head, rest = tokens[0], tokens[1:]
    if head.name not in fields:
        raise PathError(f"{msgtype} has no field {head.name!r} "
                        f"(fields: {', '.join(fields)})")
    node, detail = fields[head.name]
    if node == Nodetype.BASE:
        if detail[0] not in _SIZES:
            raise PathError(f"{msgtype}.{head.name} is a {detail[0]}, not a number")
        if head.index is not None or rest:
            raise PathError(f"{msgtype}.{head.name} is a single number")
        return 1
    if node == Nodetype.NAME:
        if head.index is not None:
            raise PathError(f"{msgtype}.{head.name} is not an array")
        if not rest:
            raise PathError(f"{msgtype}.{head.name} is a {detail} message; name a field in it")
        return resolve_path(fielddefs, detail, rest)
    elem, length = detail
    n = length if node == Nodetype.ARRAY else None
    if isinstance(head.index, int) and n is not None and head.index >= n:
        raise PathError(f"{msgtype}.{head.name} has {n} elements; index {head.index} is out "
                        "of range")
    if _is_numeric(elem):
        if rest:
            raise PathError(f"{msgtype}.{head.name} is an array of numbers")
        return 1 if isinstance(head.index, int) else n
    if elem[0] != Nodetype.NAME:
        raise PathError(f"{msgtype}.{head.name} is an array of {elem[1][0]}, not numbers")
    if head.index is None:
        raise PathError(f"{msgtype}.{head.name} is an array of {elem[1]}; "
                        f"write {head.name}[*] or {head.name}[0]")
    if not rest:
        raise PathError(f"{msgtype}.{head.name}[] is a {elem[1]} message; name a field in it")
    k = resolve_path(fielddefs, elem[1], rest)
    if head.index == ALL:
        return None if n is None or k is None else n * k
    return k


class Walker:
    """Computes byte layouts of serialized messages of one typestore (ROS 1 or CDR)."""

    def __init__(self, fielddefs: dict, *, ros1: bool) -> None:
        self.fielddefs = fielddefs
        self.ros1 = ros1

    def layout(self, buf: bytes, msgtype: str, requests: dict[str, tuple[Token, ...]]):
        """Walk ``buf``: return ``(prefixes, leaves, endian)``.

        ``prefixes`` lists ``(offset, value)`` of every uint32 length prefix; ``leaves`` maps
        each request key to its ``[(offset, numpy dtype), ...]`` in element order.
        """
        if self.ros1:
            self._base, self._endian = 0, "<"
        else:
            if len(buf) < 4 or buf[0] != 0 or buf[1] not in (0, 1):
                raise Unsupported("not a plain CDR encapsulation")
            self._base, self._endian = 4, "<" if buf[1] == 1 else ">"
        self._buf = buf
        self._u32 = struct.Struct(self._endian + "I").unpack_from
        self.prefixes: list[tuple[int, int]] = []
        self.leaves: dict[str, list[tuple[int, str]]] = {k: [] for k in requests}
        try:
            end = self._struct(self._base, msgtype, list(requests.items()))
        except (struct.error, IndexError) as exc:
            raise Malformed(str(exc)) from None
        if end > len(buf):
            raise Malformed(f"message of {len(buf)} bytes ends at byte {end}")
        return self.prefixes, self.leaves, self._endian

    def _align(self, pos: int, size: int) -> int:
        if self.ros1 or size == 1:
            return pos
        return self._base + -(-(pos - self._base) // size) * size

    def _length(self, pos: int) -> tuple[int, int]:
        pos = self._align(pos, 4)
        if pos + 4 > len(self._buf):
            raise Malformed(f"length prefix at byte {pos} beyond the message end")
        n = self._u32(self._buf, pos)[0]
        self.prefixes.append((pos, n))
        return pos + 4, n

    def _struct(self, pos: int, msgtype: str, reqs) -> int:
        try:
            fields = self.fielddefs[msgtype][1]
        except KeyError:
            raise Unsupported(f"no definition of {msgtype}") from None
        for fname, desc in fields:
            sub = [(key, toks[0].index, toks[1:]) for key, toks in reqs if toks[0].name == fname]
            pos = self._field(pos, desc, sub)
        return pos

    def _record(self, key: str, pos: int, typ: str) -> None:
        self.leaves[key].append((pos, self._endian + _DTYPES[typ]))

    def _field(self, pos: int, desc, sub) -> int:
        node, detail = desc
        if node == Nodetype.BASE:
            typ = detail[0]
            if typ in _STRINGS:
                if typ == "wstring":
                    raise Unsupported("wstring")
                pos, n = self._length(pos)
                return pos + n
            if typ not in _SIZES:
                raise Unsupported(typ)
            pos = self._align(pos, _SIZES[typ])
            for key, _idx, _rest in sub:
                self._record(key, pos, typ)
            return pos + _SIZES[typ]
        if node == Nodetype.NAME:
            return self._struct(pos, detail, [(key, rest) for key, _idx, rest in sub])
        elem, length = detail
        if node == Nodetype.SEQUENCE:
            pos, n = self._length(pos)
        else:
            n = length
        if _is_numeric(elem):
            typ = elem[1][0]
            size = _SIZES[typ]
            if n:
                pos = self._align(pos, size)
            for key, idx, _rest in sub:
                for i in (range(n) if idx in (None, ALL) else [idx]):
                    if i >= n:
                        raise Malformed(f"index {i} beyond the {n} elements present")
                    self._record(key, pos + i * size, typ)
            return pos + n * size
        for i in range(n):
            esub = [(key, None, rest) for key, idx, rest in sub if idx == ALL or idx == i]
            pos = self._field(pos, elem, esub)
        return pos


def _strided(block: np.ndarray, offset: int, dtype: str) -> np.ndarray:
    """Column view: the ``dtype`` value at byte ``offset`` of every row of ``block``."""
    return np.ndarray((block.shape[0],), dtype=dtype, buffer=block, offset=offset,
                      strides=(block.shape[1],))


def decode_vectorised(raws: list, walker: Walker, msgtype: str,
                      requests: dict[str, tuple[Token, ...]]) -> dict[str, np.ndarray]:
    """Decode the requested fields of ``raws`` (serialized ``msgtype``) into ``(n, k)``
    float64 arrays, NaN-padded where a sequence is shorter than in other messages."""
    n = len(raws)
    lengths = np.fromiter(map(len, raws), dtype=np.int64, count=n)
    widths = np.unique(lengths)
    groups = []
    for width in widths:
        idx = np.arange(n) if len(widths) == 1 else np.flatnonzero(lengths == width)
        data = b"".join(raws) if len(widths) == 1 else b"".join([raws[i] for i in idx])
        groups.append((idx, np.frombuffer(data, np.uint8).reshape(idx.size, int(width))))
    return _decode_groups(n, groups, walker, msgtype, requests)


def gather(u8: np.ndarray, starts: np.ndarray, offset: int, dtype: str) -> np.ndarray:
    """The ``dtype`` value at byte ``starts + offset`` of a uint8 buffer, for every start."""
    size = np.dtype(dtype).itemsize
    return u8[(starts + offset)[:, None] + np.arange(size)].view(dtype)[:, 0]


def decode_block(buf: bytes, offsets: np.ndarray, lengths: np.ndarray, walker: Walker,
                 msgtype: str, requests: dict[str, tuple[Token, ...]]) -> dict[str, np.ndarray]:
    """As :func:`decode_vectorised` for messages lying in one buffer (e.g. a decompressed
    MCAP chunk) at ``offsets`` with ``lengths``: only the bytes of length prefixes and
    requested fields are gathered, with no per-message Python work."""
    u8 = np.frombuffer(buf, np.uint8)
    pieces: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []
    widths = np.unique(lengths)
    for width in widths:
        idx = np.arange(offsets.size) if len(widths) == 1 else np.flatnonzero(lengths == width)
        starts = offsets[idx]
        rows = np.arange(idx.size)
        while rows.size:
            first = int(starts[rows[0]])
            tmpl = buf[first:first + int(width)]
            prefixes, leaves, endian = walker.layout(tmpl, msgtype, requests)
            sel = starts[rows]
            ok = np.ones(rows.size, dtype=bool)
            if not walker.ros1:
                ok &= gather(u8, sel, 0, "<u4") == struct.unpack_from("<I", tmpl, 0)[0]
            for off, value in prefixes:
                ok &= gather(u8, sel, off, endian + "u4") == value
            take = sel[ok]
            values = {key: np.column_stack([gather(u8, take, off, dt).astype(np.float64)
                                            for off, dt in offs]) if offs
                      else np.zeros((take.size, 0)) for key, offs in leaves.items()}
            pieces.append((idx[rows[ok]], values))
            rows = rows[~ok]
    return _assemble(offsets.size, pieces, requests)


def _decode_groups(n: int, groups, walker: Walker, msgtype: str, requests
                   ) -> dict[str, np.ndarray]:
    """Decode equal-width groups ``(row indices, (rows, width) uint8 block)``."""
    pieces: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []
    for idx, block in groups:
        rows = np.arange(len(idx))
        while rows.size:
            tmpl = block[int(rows[0])].tobytes()
            prefixes, leaves, endian = walker.layout(tmpl, msgtype, requests)
            ok = np.ones(rows.size, dtype=bool)
            if not walker.ros1:
                ok &= _strided(block, 0, "<u4")[rows] == struct.unpack_from("<I", tmpl, 0)[0]
            for off, value in prefixes:
                ok &= _strided(block, off, endian + "u4")[rows] == value
            take = rows[ok]
            whole = take.size == len(idx)
            values = {}
            for key, offs in leaves.items():
                cols = np.empty((take.size, len(offs)))
                for j, (off, dt) in enumerate(offs):
                    col = _strided(block, off, dt)
                    cols[:, j] = col if whole else col[take]
                values[key] = cols
            pieces.append((idx[take], values))
            rows = rows[~ok]
    return _assemble(n, pieces, requests)


def decode_objects(raws: Iterable, deserialize: Callable[[bytes], object],
                   requests: dict[str, tuple[Token, ...]]) -> dict[str, np.ndarray]:
    """Reference path: decode each message with the library, then pick the fields."""
    rows: dict[str, list[list[float]]] = {k: [] for k in requests}
    for raw in raws:
        msg = deserialize(raw)
        for key, toks in requests.items():
            rows[key].append(values_from_object(msg, toks))
    return {k: ragged_to_array(v) for k, v in rows.items()}


def _assemble(n: int, pieces, requests) -> dict[str, np.ndarray]:
    out = {}
    for key in requests:
        k = max((p[1][key].shape[1] for p in pieces), default=0)
        if len(pieces) == 1 and pieces[0][1][key].shape[1] == k:
            out[key] = pieces[0][1][key]
            continue
        arr = np.full((n, k), np.nan)
        for where, values in pieces:
            arr[where, : values[key].shape[1]] = values[key]
        out[key] = arr
    return out
