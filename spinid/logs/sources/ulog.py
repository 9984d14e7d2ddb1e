"""PX4 ULog files read with pyulog.

Topics are uORB message names; instance ``i > 0`` of a multi-instance message is
``name:i``. pyulog flattens arrays and nested messages into names like ``q[0]`` and
``esc[3].esc_rpm``, which the field paths of :mod:`spinid.logs.fieldpath` address
(``q`` = every ``q[i]``, ``esc[*].esc_rpm`` = every ``esc[i].esc_rpm``).
"""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import numpy as np
from pyulog import ULog

from spinid.logs.fieldpath import ALL, PathError, parse_path
from spinid.logs.sources.base import Source, TopicData, TopicMeta


def _pattern(path: str) -> re.Pattern:
    parts = []
    for tok in parse_path(path):
        if tok.index is None:
            parts.append(rf"{tok.name}(?:\[(\d+)\])?")
        elif tok.index == ALL:
            parts.append(rf"{tok.name}\[(\d+)\]")
        else:
            parts.append(rf"{tok.name}\[{tok.index}\]")
    return re.compile(r"\.".join(parts) + "$")


def _cut_at(path: Path) -> tuple[int, int] | None:
    """``(message start, file size)`` if the file ends inside a message, else None.

    ULog is a 16-byte file header then messages, each a 3-byte header (uint16 size, uint8
    type) and ``size`` payload bytes; walking the sizes finds an incomplete tail.
    """
    blob = path.read_bytes()
    pos, size = 16, len(blob)
    while pos + 3 <= size:
        nxt = pos + 3 + int.from_bytes(blob[pos:pos + 2], "little")
        if nxt > size:
            return pos, size
        pos = nxt
    return (pos, size) if pos != size else None


class ULogSource(Source):
    """A PX4 ``.ulg`` flight log."""

    format = "ulog"
    family = "ulog"

    def __init__(self, path: Path, msg_dirs=()) -> None:
        super().__init__(path)
        said = io.StringIO()   # pyulog prints its own diagnostics; they become warnings
        try:
            with contextlib.redirect_stdout(said):
                self.ulog = ULog(str(path))
        except Exception as exc:  # pyulog raises assorted errors on garbage
            raise self.fail(f"not a readable ULog file ({type(exc).__name__}: {exc})") from None
        cut = _cut_at(path)
        if cut is not None:
            self.warnings.append(f"{path}: ULog is truncated (its last message is cut off at "
                                 f"byte {cut[0]} of {cut[1]}); pyulog read the complete "
                                 "messages before it")
        elif getattr(self.ulog, "file_corruption", False):
            self.warnings.append(f"{path}: ULog is corrupted; pyulog skipped the damaged bytes "
                                 "and recovered the readable messages")
        self.parameters = dict(self.ulog.initial_parameters)
        self.data = {}
        for d in self.ulog.data_list:
            name = d.name if d.multi_id == 0 else f"{d.name}:{d.multi_id}"
            self.data[name] = d.data
            n = len(d.data["timestamp"])
            self.topics[name] = TopicMeta(name, d.name, n, True,
                                          tuple(k for k in d.data if not k.startswith("_")))
        if not self.topics:
            raise self.fail("ULog contains no logged messages")
        self.start_ns = int(self.ulog.start_timestamp) * 1000

    def _columns(self, topic: str, path: str) -> list[str]:
        pat = _pattern(path)
        hits = []
        for name in self.topics[topic].fields:
            m = pat.match(name)
            if m:
                hits.append((tuple(int(g) for g in m.groups() if g is not None), name))
        if not hits:
            raise PathError(f"ULog message {topic} has no field {path!r} (fields: "
                            f"{', '.join(self.topics[topic].fields[:40])})")
        return [name for _, name in sorted(hits)]

    def resolve(self, topic: str, path: str) -> int | None:
        return len(self._columns(topic, path))

    def read(self, requests: dict[str, list[str]], *, progress: bool = False,
             vectorised: bool = True) -> dict[str, TopicData]:
        out = {}
        for topic, paths in requests.items():
            data = self.data[topic]
            fields = {p: np.column_stack([np.asarray(data[c], dtype=np.float64)
                                          for c in self._columns(topic, p)]) for p in paths}
            out[topic] = TopicData(np.asarray(data["timestamp"], dtype=np.int64) * 1000, fields)
        return out
