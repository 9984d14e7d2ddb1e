"""Field paths: how a topic profile names the numbers inside a message.

A path is a dotted chain of field names, each optionally indexed::

    pose.pose.position.x        one number
    angular_velocities          every element of a numeric array/sequence
    q[0]                        one element of a numeric array
    esc_status[*].rpm           the ``rpm`` of every element of a sequence of messages

A path therefore selects ``k >= 1`` numbers per message (``k`` may vary with a sequence's
length). The same syntax addresses ROS messages (through their definitions) and PX4 ULog
fields (whose flattened names look like ``q[0]`` and ``esc[3].esc_rpm``). CSV columns are
addressed by their literal header text and are not parsed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from spinid.errors import LogError

ALL = "*"  #: index selecting every element

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\*|\d+)\])?$")


@dataclass(frozen=True)
class Token:
    """One path segment: a field name and an optional index (``None``, ``"*"`` or ``int``)."""

    name: str
    index: int | str | None = None


class PathError(LogError):
    """A field path does not exist in (or does not select numbers from) a message type."""


def parse_path(path: str) -> tuple[Token, ...]:
    """Split ``path`` into tokens; raise :class:`PathError` on malformed syntax."""
    tokens = []
    for part in path.split("."):
        m = _SEGMENT.match(part.strip())
        if not m:
            raise PathError(f"field path {path!r}: malformed segment {part!r} "
                            "(expected name, name[3] or name[*])")
        idx = m.group(2)
        tokens.append(Token(m.group(1), None if idx is None else
                            (ALL if idx == ALL else int(idx))))
    return tuple(tokens)


def _alias(obj: object, name: str) -> object:
    """Attribute ``name`` of a decoded message; genpy times spell sec/nanosec secs/nsecs."""
    try:
        return getattr(obj, name)
    except AttributeError:
        alt = {"sec": "secs", "nanosec": "nsecs"}.get(name)
        if alt is None:
            raise
        return getattr(obj, alt)


def values_from_object(obj: object, tokens: tuple[Token, ...]) -> list[float]:
    """The numbers selected by ``tokens`` in a decoded message object, in element order."""
    head, rest = tokens[0], tokens[1:]
    value = _alias(obj, head.name)
    if isinstance(value, (list, tuple, np.ndarray, bytes)):
        items = list(value)
        if head.index is not None and head.index != ALL:
            items = [items[head.index]]
    else:
        items = [value]
    if not rest:
        return [float(v) for v in items]
    out: list[float] = []
    for item in items:
        out.extend(values_from_object(item, rest))
    return out


def ragged_to_array(rows: list[list[float]]) -> np.ndarray:
    """Stack per-message value lists into ``(n, k_max)`` float64, padding with NaN."""
    k = max((len(r) for r in rows), default=0)
    out = np.full((len(rows), k), np.nan)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out
