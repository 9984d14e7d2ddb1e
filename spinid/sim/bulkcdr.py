"""Serialise a whole stream of fixed-layout ROS messages at once (numpy), byte-identical to
rosbags' per-message serialisers.

A simulated stream has one layout for all its messages: every string is the same (frame ids)
and every sequence has the same length (rotor count), so each message is the same bytes
template with its numbers at fixed offsets. :func:`encode` computes the layout from the
typestore's field definitions (the ``.msg`` files) and fills an ``(n, size)`` byte array
column by column:

* ROS 2 CDR (little endian, XCDR1 as rosbags and rmw write it): the 4-byte encapsulation
  header ``00 01 00 00``, then every primitive aligned to its size (at most 8) counted from
  the end of that header; strings ``uint32`` length including the NUL, the bytes, the NUL;
  sequences ``uint32`` count (aligned to 4), then the elements;
* ROS 1: no header and no alignment; strings ``uint32`` length without NUL; variable arrays
  ``uint32`` count.

The field values are given by dotted path (``"pose.pose.position.x"``): a per-message array
of shape ``(n,)`` or ``(n, k)`` (arrays, sequences), or one value for all messages; fields not
given are zero (strings empty, sequences empty).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from rosbags.interfaces import Nodetype

_PRIMITIVES = {"bool": "<u1", "byte": "<u1", "char": "<u1", "int8": "<i1", "uint8": "<u1",
               "int16": "<i2", "uint16": "<u2", "int32": "<i4", "uint32": "<u4",
               "int64": "<i8", "uint64": "<u8", "float32": "<f4", "float64": "<f8"}
CDR_HEADER = b"\x00\x01\x00\x00"


@dataclass(frozen=True)
class _Slot:
    """One primitive field (or fixed array / sequence of them) at a byte offset."""

    path: str
    offset: int
    dtype: np.dtype
    count: int          # elements (1 for a scalar)


class _Layout:
    def __init__(self, ros1: bool) -> None:
        self.ros1, self.size, self.slots, self.constant = ros1, 0, [], []

    def align(self, n: int) -> None:
        if not self.ros1:
            self.size += -self.size % n

    def primitive(self, path: str, dtype: np.dtype, count: int) -> None:
        self.align(min(dtype.itemsize, 8))
        self.slots.append(_Slot(path, self.size, dtype, count))
        self.size += dtype.itemsize * count

    def raw(self, data: bytes, align: int = 1) -> None:
        self.align(align)
        self.constant.append((self.size, data))
        self.size += len(data)


def _count(values: Mapping, path: str) -> int:
    v = values.get(path)
    if v is None:
        return 0
    a = np.asarray(v)
    return int(a.shape[-1]) if a.ndim else 1


def _walk(store, msgtype: str, prefix: str, values: Mapping, out: _Layout) -> None:
    for name, (kind, detail) in store.fielddefs[msgtype][1]:
        path = f"{prefix}{name}"
        if kind == Nodetype.NAME:
            _walk(store, detail, f"{path}.", values, out)
        elif kind == Nodetype.BASE and detail[0] == "string":
            text = str(values.get(path, "")).encode()
            if out.ros1:
                out.raw(np.uint32(len(text)).tobytes() + text)
            else:
                out.raw(np.uint32(len(text) + 1).tobytes(), 4)
                out.raw(text + b"\x00")
        elif kind == Nodetype.BASE:
            out.primitive(path, np.dtype(_PRIMITIVES[detail[0]]), 1)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            (elem_kind, elem), length = detail
            if elem_kind != Nodetype.BASE or elem[0] == "string":
                raise ValueError(f"{msgtype}.{path}: only arrays of numbers are supported")
            if kind == Nodetype.SEQUENCE:
                length = _count(values, path)
                out.raw(np.uint32(length).tobytes(), 4)
            if length:
                out.primitive(path, np.dtype(_PRIMITIVES[elem[0]]), length)
        else:
            raise ValueError(f"{msgtype}.{path}: unsupported field kind {kind}")


def encode(store, msgtype: str, values: Mapping[str, object], n: int, *,
           ros1: bool = False) -> np.ndarray:
    """``(n, size)`` uint8 array: row ``i`` is message ``i`` serialised (CDR or ROS 1).

    Parameters
    ----------
    store : rosbags typestore with ``msgtype``.
    msgtype : e.g. ``"sensor_msgs/msg/Imu"``.
    values : dotted field path -> per-message array ``(n,)`` / ``(n, k)`` or one value.
    n : number of messages.
    ros1 : ROS 1 serialisation instead of ROS 2 CDR.
    """
    layout = _Layout(ros1)
    _walk(store, msgtype, "", values, layout)
    unknown = set(values) - {s.path for s in layout.slots} - _strings(store, msgtype)
    if unknown:
        raise ValueError(f"{msgtype}: no field(s) {', '.join(sorted(unknown))}")
    head = b"" if ros1 else CDR_HEADER
    out = np.zeros((n, len(head) + layout.size), dtype=np.uint8)
    out[:, :len(head)] = np.frombuffer(head, dtype=np.uint8)
    base = len(head)
    for offset, data in layout.constant:
        out[:, base + offset: base + offset + len(data)] = np.frombuffer(data, dtype=np.uint8)
    for slot in layout.slots:
        if slot.path not in values:
            continue
        col = np.broadcast_to(np.asarray(values[slot.path], dtype=slot.dtype),
                              (n, slot.count) if slot.count > 1 else (n,))
        width = slot.dtype.itemsize * slot.count
        start = base + slot.offset
        out[:, start:start + width] = np.ascontiguousarray(col).view(np.uint8).reshape(n, width)
    return out


def _strings(store, msgtype: str, prefix: str = "") -> set[str]:
    """Dotted paths of every string field of ``msgtype``."""
    found = set()
    for name, (kind, detail) in store.fielddefs[msgtype][1]:
        if kind == Nodetype.NAME:
            found |= _strings(store, detail, f"{prefix}{name}.")
        elif kind == Nodetype.BASE and detail[0] == "string":
            found.add(f"{prefix}{name}")
    return found
