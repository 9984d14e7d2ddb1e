"""What every log reader provides: topic listing, static field checks, columnar reads."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.typesys.msg import normalize_msgtype

from spinid.errors import LogError
from spinid.logs.fieldpath import parse_path
from spinid.logs.rawdecode import (
    Malformed,
    Unsupported,
    Walker,
    decode_objects,
    decode_vectorised,
    resolve_path,
)
from spinid.logs.typestore import referenced_types


class DamagedLog(LogError):
    """The file is truncated or corrupted (a salvage reader may recover a prefix)."""


CHUNK = 8192  #: messages decoded per batch (bounds the raw bytes held in memory)
PROGRESS_MIN_BYTES = 32 * 2**20  #: files at least this large get a progress bar


@dataclass
class TopicMeta:
    """One topic (ROS), message instance (ULog) or the table (CSV) of a log."""

    name: str
    type: str
    count: int
    has_definition: bool = True
    fields: tuple[str, ...] = ()   #: flat field names (ULog, CSV)


@dataclass
class TopicData:
    """Requested fields of one topic: ``fields[path]`` is ``(n, k)`` float64 per message."""

    log_ns: np.ndarray | None      #: receive / log time [ns] per message (None: CSV)
    fields: dict[str, np.ndarray] = field(default_factory=dict)


class Source(ABC):
    """An open log. Readers never write to the input."""

    format: str = ""        #: e.g. "ros2-mcap", "ros1-bag", "ulog", "csv"
    family: str = ""        #: profile format it serves: "ros", "ulog" or "csv"

    def __init__(self, path: Path) -> None:
        self.path = path
        self.topics: dict[str, TopicMeta] = {}
        self.warnings: list[str] = []

    @abstractmethod
    def resolve(self, topic: str, path: str) -> int | None:
        """Values per message that ``path`` selects on ``topic`` (None: varies); raises
        :class:`spinid.logs.fieldpath.PathError` when it does not exist."""

    @abstractmethod
    def read(self, requests: dict[str, list[str]], *, progress: bool = False,
             vectorised: bool = True) -> dict[str, TopicData]:
        """Read the requested field paths of each topic in one pass over the log."""

    def has_header(self, topic: str) -> bool:
        """Whether the topic's messages carry ``header.stamp``."""
        return False

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release file handles."""

    def fail(self, what: str) -> LogError:
        """A :class:`LogError` naming this file."""
        return LogError(f"{self.path}: {what}")

    def show_progress(self, progress: bool) -> bool:
        """Progress bars only for large files, and only when asked."""
        if not progress:
            return False
        files = [self.path] if self.path.is_file() else list(self.path.iterdir())
        return sum(p.stat().st_size for p in files if p.is_file()) >= PROGRESS_MIN_BYTES


def ros_type(name: str) -> str:
    """ROS 2 spelling ``pkg/msg/Type`` of a ROS 1 or ROS 2 type name."""
    return normalize_msgtype(name)


class RosMessageSource(Source):
    """Shared logic of readers whose messages are serialized ROS messages."""

    family = "ros"
    ros1 = False

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self.store = None                  # rosbags Typestore of this log's types
        self.missing_types: set[str] = set()

    def resolve(self, topic: str, path: str) -> int | None:
        meta = self.topics[topic]
        if not meta.has_definition:
            raise self.undefined(topic)
        return resolve_path(self.store.fielddefs, meta.type, parse_path(path))

    def defined(self, msgtype: str) -> bool:
        """``msgtype`` and every type nested in it have definitions in :attr:`store`."""
        if msgtype not in self.store.fielddefs:
            return False
        return all(self.defined(t) for t in referenced_types(self.store.fielddefs[msgtype][1]))

    def has_header(self, topic: str) -> bool:
        meta = self.topics[topic]
        fields = dict(self.store.fielddefs.get(meta.type, ((), ()))[1])
        return "header" in fields

    def undefined(self, topic: str) -> LogError:
        meta = self.topics[topic]
        return self.fail(f"topic {topic}: message type {meta.type} has no definition (not "
                         "embedded in the log, not shipped with spinid); pass --msg-dir DIR "
                         f"holding {meta.type}.msg")

    def decoder(self, topic: str, paths: list[str], deserialize: Callable[[bytes], object],
                vectorised: bool) -> TopicDecoder:
        meta = self.topics[topic]
        walker = Walker(self.store.fielddefs, ros1=self.ros1) if vectorised else None
        return TopicDecoder(self, topic, meta.type, paths, walker, deserialize)


class TopicDecoder:
    """Collects one topic's raw messages and decodes them in batches of :data:`CHUNK`."""

    def __init__(self, source: Source, topic: str, msgtype: str, paths: list[str],
                 walker: Walker | None, deserialize: Callable[[bytes], object]) -> None:
        self.source, self.topic, self.msgtype = source, topic, msgtype
        self.requests = {p: parse_path(p) for p in paths}
        self.walker = walker
        self.deserialize = deserialize
        self.raws: list = []
        self.times: list[int] = []
        self._parts: list[dict[str, np.ndarray]] = []
        self._time_parts: list[np.ndarray] = []

    def add(self, raw, log_ns: int) -> None:
        """Queue one message (decoded when the batch is full)."""
        self.raws.append(raw)
        self.times.append(log_ns)
        if len(self.raws) >= CHUNK:
            self.flush()

    def flush(self) -> None:
        """Decode the queued messages."""
        if not self.raws:
            return
        values = None
        if self.requests and self.walker is not None:
            try:
                values = decode_vectorised(self.raws, self.walker, self.msgtype, self.requests)
            except Unsupported:
                self.walker = None
            except Malformed as exc:
                raise self.source.fail(f"topic {self.topic}: a {self.msgtype} message does "
                                       f"not match its definition ({exc})") from None
        if values is None:
            try:
                values = decode_objects(self.raws, self.deserialize, self.requests)
            except Exception as exc:  # library decode errors share no base class
                raise self.source.fail(f"topic {self.topic}: cannot decode {self.msgtype} "
                                       f"({type(exc).__name__}: {exc})") from None
        self._parts.append(values)
        self._time_parts.append(np.asarray(self.times, dtype=np.int64))
        self.raws, self.times = [], []

    def finish(self) -> TopicData:
        """All decoded fields, concatenated (NaN-padded where array lengths differ)."""
        self.flush()
        log_ns = (np.concatenate(self._time_parts) if self._time_parts
                  else np.zeros(0, dtype=np.int64))
        fields = {}
        for key in self.requests:
            parts = [p[key] for p in self._parts]
            k = max((p.shape[1] for p in parts), default=0)
            fields[key] = np.concatenate(
                [p if p.shape[1] == k else np.pad(p, ((0, 0), (0, k - p.shape[1])),
                                                  constant_values=np.nan) for p in parts]
            ) if parts else np.zeros((0, 0))
        return TopicData(log_ns, fields)
