"""MCAP files read with the ``mcap`` library: the ROS 1 profile, and salvage of damaged files.

ROS 1-profile MCAP (``ros1msg`` schemas, ROS 1 serialization) is read through the indexed
:func:`mcap.reader.make_reader`; the reference decoder is mcap-ros1-support's
:class:`~mcap_ros1.decoder.DecoderFactory`. A file whose summary or footer is missing
(truncated recording, corrupted tail) of either profile is instead read record by record
with :class:`mcap.stream_reader.StreamReader` up to the first unreadable record, and a
warning says how much was recovered.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros1.decoder import DecoderFactory
from rosbags.typesys import get_types_from_idl, get_types_from_msg
from tqdm import tqdm

from spinid.logs.sources.base import RosMessageSource, TopicData, TopicMeta, ros_type
from spinid.logs.typestore import completed_definitions


def mcap_profile(path: Path) -> str | None:
    """The profile string of an MCAP file's header record (None if not MCAP)."""
    with path.open("rb") as fh:
        try:
            for record in StreamReader(fh, skip_magic=False).records:
                return getattr(record, "profile", None)
        except Exception:  # not MCAP at all
            return None
    return None


def _schema_types(schema: Schema) -> dict:
    text = schema.data.decode("utf-8", "replace")
    name = ros_type(schema.name)
    if schema.encoding in ("ros1msg", "ros2msg"):
        return get_types_from_msg(text, name)
    if schema.encoding == "ros2idl":
        return get_types_from_idl(text)
    return {}


class McapSource(RosMessageSource):
    """An MCAP file (ROS 1 profile, or any ROS profile when salvaging)."""

    def __init__(self, path: Path, msg_dirs=(), *, damaged: str | None = None) -> None:
        super().__init__(path)
        profile = mcap_profile(path)
        self.ros1 = profile == "ros1"
        self.format = f"{'ros1' if self.ros1 else 'ros2'}-mcap"
        self.damaged = damaged
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        counts: dict[int, int] = {}
        if damaged is None:
            try:
                with path.open("rb") as fh:
                    summary = make_reader(fh).get_summary()
            except Exception as exc:  # truncated footer / summary
                summary = None
                self.damaged = (f"MCAP summary unreadable, file truncated or corrupted "
                                f"({type(exc).__name__}: {exc})")
            if summary is not None and summary.statistics is not None:
                self.schemas, self.channels = dict(summary.schemas), dict(summary.channels)
                counts = dict(summary.statistics.channel_message_counts)
            elif self.damaged is None:
                self.damaged = "MCAP file has no summary section (recording not finished?)"
        if self.damaged is not None:
            counts = self._scan()
        if not sum(counts.values()):
            raise self.fail(f"MCAP file contains no messages ({len(self.channels)} channel(s) "
                            "declared)")
        embedded: dict = {}
        for schema in self.schemas.values():
            try:
                embedded.update(_schema_types(schema))
            except Exception as exc:
                raise self.fail(f"schema {schema.name}: cannot parse embedded definition "
                                f"({exc})") from None
        needed = {ros_type(s.name) for s in self.schemas.values()}
        self.fielddefs, _missing = completed_definitions(embedded, needed, msg_dirs,
                                                             ros1=self.ros1)
        for cid, ch in self.channels.items():
            schema = self.schemas.get(ch.schema_id)
            msgtype = ros_type(schema.name) if schema else "unknown/msg/Unknown"
            meta = self.topics.get(ch.topic)
            if meta is None:
                self.topics[ch.topic] = TopicMeta(ch.topic, msgtype, counts.get(cid, 0),
                                                  self.defined(msgtype))
            else:
                meta.count += counts.get(cid, 0)

    def _records(self, fh):
        """Records up to the first unreadable one; remembers why reading stopped."""
        self._stopped = None
        try:
            yield from StreamReader(fh, skip_magic=False).records
        except Exception as exc:  # truncation/corruption surfaces as assorted errors
            self._stopped = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__

    def _scan(self) -> dict[int, int]:
        counts: dict[int, int] = {}
        first = last = None
        with self.path.open("rb") as fh:
            for rec in self._records(fh):
                if isinstance(rec, Schema):
                    self.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    self.channels[rec.id] = rec
                elif isinstance(rec, Message):
                    counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
                    first = rec.log_time if first is None else min(first, rec.log_time)
                    last = rec.log_time if last is None else max(last, rec.log_time)
        if not counts:
            raise self.fail(f"{self.damaged}; no complete message could be recovered")
        self.warnings.append(
            f"{self.path}: {self.damaged}; salvaged {sum(counts.values())} messages (log time "
            f"{first / 1e9:.3f}-{last / 1e9:.3f} s) from the readable part of the "
            f"{self.path.stat().st_size}-byte file; reading stopped at: "
            f"{self._stopped or 'end of data'}")
        return counts

    def deserializer(self, topic: str):
        """mcap-ros1-support's genpy decoder for ROS 1 topics, rosbags' for CDR ones."""
        if not self.ros1:
            return super().deserializer(topic)
        chan = next(c for c in self.channels.values() if c.topic == topic)
        return DecoderFactory().decoder_for("ros1", self.schemas[chan.schema_id])

    def read(self, requests: dict[str, list[str]], *, progress: bool = False,
             vectorised: bool = True) -> dict[str, TopicData]:
        if vectorised and self.damaged is None and all(t in self.topics for t in requests):
            out = self.read_chunked(self.path, requests, progress)
            if out is not None:
                return out
        lost_requests = {t: p for t, p in requests.items() if t not in self.topics}
        requests = {t: p for t, p in requests.items() if t in self.topics}  # cut off by damage
        decoders = {}
        by_channel = {}
        for topic, paths in requests.items():
            decoders[topic] = self.decoder(topic, paths, vectorised)
            for c in self.channels.values():
                if c.topic == topic:
                    by_channel[c.id] = decoders[topic]
        total = sum(self.topics[t].count for t in requests)
        bar = tqdm(total=total, unit="msg", unit_scale=True, desc=self.path.name,
                   disable=not self.show_progress(progress), leave=False)
        with self.path.open("rb") as fh:
            if self.damaged is None:
                try:
                    for _schema, channel, message in make_reader(fh).iter_messages(
                            topics=list(requests)):
                        by_channel[channel.id].add(message.data, message.log_time)
                        bar.update(1)
                except Exception as exc:
                    raise self.fail(f"corrupted MCAP data ({type(exc).__name__}: {exc})"
                                    ) from None
            else:
                for rec in self._records(fh):
                    if isinstance(rec, Message) and rec.channel_id in by_channel:
                        by_channel[rec.channel_id].add(rec.data, rec.log_time)
                        bar.update(1)
        bar.close()
        out = {topic: dec.finish() for topic, dec in decoders.items()}
        out.update({t: TopicData(np.zeros(0, np.int64), {p: np.zeros((0, 1)) for p in paths})
                    for t, paths in lost_requests.items()})
        return out
