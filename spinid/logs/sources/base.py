"""What every log reader provides: topic listing, static field checks, columnar reads."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.typesys.msg import normalize_msgtype
from tqdm import tqdm

from spinid.errors import LogError
from spinid.logs.fieldpath import parse_path
from spinid.logs.rawdecode import (
    Malformed,
    Unsupported,
    Walker,
    decode_block,
    decode_objects,
    decode_vectorised,
    resolve_path,
)
from spinid.logs.typestore import referenced_types, typestore_of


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
        #: the log's own parameters (PX4 ULog: initial parameter values), name -> value
        self.parameters: dict[str, float] = {}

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
        self.fielddefs: dict = {}          # definitions of this log's types (embedded win)
        self._store = None

    @property
    def store(self):
        """rosbags typestore of :attr:`fielddefs`, built on first use (the library-decode
        path; the vectorised decoder needs only the definitions)."""
        if self._store is None:
            self._store = typestore_of(self.fielddefs)
        return self._store

    def resolve(self, topic: str, path: str) -> int | None:
        meta = self.topics[topic]
        if not meta.has_definition:
            raise self.undefined(topic)
        return resolve_path(self.fielddefs, meta.type, parse_path(path))

    def defined(self, msgtype: str) -> bool:
        """``msgtype`` and every type nested in it have definitions in :attr:`store`."""
        if msgtype not in self.fielddefs:
            return False
        return all(self.defined(t) for t in referenced_types(self.fielddefs[msgtype][1]))

    def has_header(self, topic: str) -> bool:
        meta = self.topics[topic]
        fields = dict(self.fielddefs.get(meta.type, ((), ()))[1])
        return "header" in fields

    def undefined(self, topic: str) -> LogError:
        meta = self.topics[topic]
        return self.fail(f"topic {topic}: message type {meta.type} has no definition (not "
                         "embedded in the log, not shipped with spinid); pass --msg-dir DIR "
                         f"holding {meta.type}.msg")

    def read_chunked(self, mcap: Path, requests: dict[str, list[str]], progress: bool
                     ) -> dict[str, TopicData] | None:
        """The MCAP fast path (:mod:`spinid.logs.sources.mcapchunks`); None if it does not
        apply to this file."""
        from spinid.logs.sources.mcapchunks import NotApplicable, read_chunked

        decoders = {t: self.decoder(t, paths, True, capacity=self.topics[t].count)
                    for t, paths in requests.items()}
        total = sum(self.topics[t].count for t in requests)
        with tqdm(total=total, unit="msg", unit_scale=True, desc=self.path.name, leave=False,
                  disable=not self.show_progress(progress)) as bar:
            try:
                read_chunked(mcap, requests, lambda topic, *block: decoders[topic]
                             .add_block(*block), bar.update)
            except NotApplicable:
                return None
        return {t: d.finish() for t, d in decoders.items()}

    def deserializer(self, topic: str) -> Callable[[bytes], object]:
        """The library's decoder for one topic's raw messages (the reference path)."""
        msgtype = self.topics[topic].type
        ros1 = self.ros1
        return lambda raw: (self.store.deserialize_ros1 if ros1 else
                            self.store.deserialize_cdr)(raw, msgtype)

    def decoder(self, topic: str, paths: list[str], vectorised: bool,
                capacity: int | None = None) -> TopicDecoder:
        """A batch decoder for ``paths`` of ``topic`` (vectorised, or the library's);
        ``capacity``: the topic's message count, when the log states it exactly."""
        meta = self.topics[topic]
        walker = Walker(self.fielddefs, ros1=self.ros1) if vectorised else None
        return TopicDecoder(self, topic, meta.type, paths, walker, self.deserializer(topic),
                            capacity)


class TopicDecoder:
    """Collects one topic's raw messages and decodes them in batches of :data:`CHUNK`;
    :meth:`finish` returns them in receive-time order (as rosbags' readers yield them).

    With a known message count (``capacity``) every decoded batch is written straight into
    arrays of that length, so a long log's fields are held once instead of as batches and
    then their concatenation; a batch that does not fit (more messages, or a longer sequence
    than the first batch had) turns the filled rows into an ordinary batch.
    """

    def __init__(self, source: Source, topic: str, msgtype: str, paths: list[str],
                 walker: Walker | None, deserialize: Callable[[bytes], object],
                 capacity: int | None = None) -> None:
        self.source, self.topic, self.msgtype = source, topic, msgtype
        self.requests = {p: parse_path(p) for p in paths}
        self.walker = walker
        self.deserialize = deserialize
        self.raws: list = []
        self.times: list[int] = []
        self._parts: list[dict[str, np.ndarray]] = []
        self._time_parts: list[np.ndarray] = []
        self._capacity = capacity
        self._filled: tuple[dict[str, np.ndarray], np.ndarray] | None = None
        self._rows = 0                  # rows of ``_filled`` written

    def _keep(self, values: dict[str, np.ndarray], log_ns: np.ndarray) -> None:
        """Store one decoded batch (into the preallocated arrays when it fits)."""
        a, b = self._rows, self._rows + log_ns.size
        if self._capacity is not None and b <= self._capacity:
            if self._filled is None:
                self._filled = ({k: np.empty((self._capacity, v.shape[1]))
                                 for k, v in values.items()},
                                np.empty(self._capacity, dtype=np.int64))
            fields, times = self._filled
            if all(v.shape[1] <= fields[k].shape[1] for k, v in values.items()):
                for k, v in values.items():
                    fields[k][a:b, :v.shape[1]] = v
                    fields[k][a:b, v.shape[1]:] = np.nan
                times[a:b] = log_ns
                self._rows = b
                return
        if self._filled is not None:          # does not fit: the rows so far become a batch
            fields, times = self._filled
            self._parts.append({k: f[:a] for k, f in fields.items()})
            self._time_parts.append(times[:a])
            self._filled = None
        self._capacity = None
        self._parts.append(values)
        self._time_parts.append(log_ns)

    def add(self, raw, log_ns: int) -> None:
        """Queue one message (decoded when the batch is full)."""
        self.raws.append(raw)
        self.times.append(log_ns)
        if len(self.raws) >= CHUNK:
            self.flush()

    def _vectorised(self, decode, *data):
        """Run a vectorised raw-bytes decoder, or return ``None`` when the layout is not
        supported (the walker is then dropped and rosbags' decoder takes over)."""
        if not self.requests or self.walker is None:
            return None
        try:
            return decode(*data, self.walker, self.msgtype, self.requests)
        except Unsupported:
            self.walker = None
            return None
        except Malformed as exc:
            raise self.source.fail(f"topic {self.topic}: a {self.msgtype} message does "
                                   f"not match its definition ({exc})") from None

    def add_block(self, buf: bytes, offsets: np.ndarray, lengths: np.ndarray,
                  log_ns: np.ndarray) -> None:
        """Decode messages lying in one buffer at ``offsets`` (e.g. an MCAP chunk)."""
        self.flush()
        values = self._vectorised(decode_block, buf, offsets, lengths)
        if values is None:
            self.raws = [buf[o:o + n] for o, n in zip(offsets.tolist(), lengths.tolist(),
                                                       strict=True)]
            self.times = log_ns.tolist()
            self.flush()
            return
        self._keep(values, np.asarray(log_ns, dtype=np.int64))

    def flush(self) -> None:
        """Decode the queued messages."""
        if not self.raws:
            return
        values = self._vectorised(decode_vectorised, self.raws)
        if values is None:
            try:
                values = decode_objects(self.raws, self.deserialize, self.requests)
            except Exception as exc:  # library decode errors share no base class
                raise self.source.fail(f"topic {self.topic}: cannot decode {self.msgtype} "
                                       f"({type(exc).__name__}: {exc})") from None
        self._keep(values, np.asarray(self.times, dtype=np.int64))
        self.raws, self.times = [], []

    def finish(self) -> TopicData:
        """All decoded fields, concatenated (NaN-padded where array lengths differ)."""
        self.flush()
        if self._filled is not None:
            fields, times = self._filled
            self._parts = [{k: f[:self._rows] for k, f in fields.items()}]
            self._time_parts = [times[:self._rows]]
            self._filled = None
        log_ns = (self._time_parts[0] if len(self._time_parts) == 1 else
                  np.concatenate(self._time_parts) if self._time_parts
                  else np.zeros(0, dtype=np.int64))
        order = None if (np.diff(log_ns) >= 0).all() else np.argsort(log_ns, kind="stable")
        fields = {}
        for key in self.requests:
            parts = [p[key] for p in self._parts]
            k = max((p.shape[1] for p in parts), default=0)
            padded = [p if p.shape[1] == k else np.pad(p, ((0, 0), (0, k - p.shape[1])),
                                                       constant_values=np.nan) for p in parts]
            fields[key] = (padded[0] if len(padded) == 1 else np.concatenate(padded)
                           if padded else np.zeros((0, 0)))
            if order is not None:
                fields[key] = fields[key][order]
        self._parts.clear()
        self._time_parts.clear()
        return TopicData(log_ns if order is None else log_ns[order], fields)
