"""ROS 1 ``.bag``, ROS 2 bag directories and ``.db3``/``.mcap`` files, read with rosbags.

Messages are taken raw from rosbags' :class:`~rosbags.highlevel.AnyReader` and decoded in
batches by :mod:`spinid.logs.rawdecode` (rosbags' own deserializer is the fallback and the
reference). The typestore prefers definitions embedded in the bag, then ``--msg-dir``,
then spinid's shipped ones, then the ROS base distribution.
"""

from __future__ import annotations

from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.interfaces import MessageDefinitionFormat
from tqdm import tqdm

from spinid.logs.sources.base import (
    DamagedLog,
    RosMessageSource,
    TopicData,
    TopicMeta,
    ros_type,
)
from spinid.logs.sources.mcap import McapSource
from spinid.logs.typestore import completed_definitions, make_typestore


def _explain(exc: Exception) -> str:
    """One line for a rosbags open failure."""
    text = str(exc.args[0]) if exc.args else str(exc)
    if "not indexed" in text:
        return ("ROS 1 bag is not indexed (recording interrupted?); run `rosbag reindex` on it "
                "and ingest the reindexed bag")
    if "index looks damaged" in text:
        return (f"ROS 1 bag index is damaged or cut off (truncated recording?) ({text}); run "
                "`rosbag reindex` on it and ingest the reindexed bag")
    if "end magic" in text:
        return f"MCAP file is truncated (no footer: {text})"
    if "seems to be empty" in text:
        return "file is empty (no bag header)"
    return f"cannot open bag ({type(exc).__name__}: {text})"


class RosbagSource(RosMessageSource):
    """A ROS 1 or ROS 2 recording opened through rosbags."""

    def __init__(self, path: Path, msg_dirs=()) -> None:
        super().__init__(path)
        self.msg_dirs = tuple(msg_dirs)
        self.ros1 = path.suffix == ".bag"
        if path.is_dir():
            storage = next((p.suffix for p in sorted(path.iterdir())
                            if p.suffix in (".mcap", ".db3")), "")
            self.format = f"ros2-dir{storage.replace('.', '-')}"
        else:
            self.format = "ros1-bag" if self.ros1 else f"ros2-{path.suffix.lstrip('.')}"
        try:
            base = make_typestore(msg_dirs, ros1=self.ros1)
            self.reader = AnyReader([path], default_typestore=base)
            self.reader.open()
        except Exception as exc:  # rosbags and its storage backends raise assorted errors
            raise DamagedLog(f"{path}: {_explain(exc)}") from None
        conns = self.reader.connections
        embedded = any(c.msgdef.format != MessageDefinitionFormat.NONE for c in conns)
        needed = {ros_type(c.msgtype) for c in conns}
        self.fielddefs, _missing = completed_definitions(
            dict(self.reader.typestore.fielddefs) if embedded else {}, needed, msg_dirs,
            ros1=self.ros1, base=base)
        self._conns: dict[str, list] = {}
        for c in conns:
            self._conns.setdefault(c.topic, []).append(c)
        for topic, cs in self._conns.items():
            types = {ros_type(c.msgtype) for c in cs}
            if len(types) > 1:
                self.warnings.append(f"{path}: topic {topic} has several types "
                                     f"({', '.join(sorted(types))}); using {sorted(types)[0]}")
            msgtype = sorted(types)[0]
            self.topics[topic] = TopicMeta(topic, msgtype, sum(c.msgcount for c in cs),
                                           self.defined(msgtype))
        if not self.reader.message_count:
            self.reader.close()
            raise self.fail(f"bag contains no messages ({len(self._conns)} topic(s) declared)")
        self.start_ns = self.reader.start_time

    def _single_mcap(self) -> Path | None:
        """The one uncompressed-payload .mcap file holding this ROS 2 bag, if any."""
        if self.ros1:
            return None
        if self.path.is_file():
            return self.path if self.path.suffix == ".mcap" else None
        files = sorted(self.path.glob("*.mcap"))
        modes = {r.compression_mode for r in self.reader.readers}
        return files[0] if len(files) == 1 and modes <= {None, "", "file"} else None

    def read(self, requests: dict[str, list[str]], *, progress: bool = False,
             vectorised: bool = True) -> dict[str, TopicData]:
        mcap = self._single_mcap() if vectorised else None
        if mcap is not None:
            out = self.read_chunked(mcap, requests, progress)
            if out is not None:
                return out
        decoders = {}
        conns = []
        for topic, paths in requests.items():
            msgtype = self.topics[topic].type
            dec = self.decoder(topic, paths, vectorised)
            for c in self._conns[topic]:
                if ros_type(c.msgtype) == msgtype:
                    decoders[c.id] = dec
                    conns.append(c)
        total = sum(c.msgcount for c in conns)
        bar = tqdm(total=total, unit="msg", unit_scale=True, desc=self.path.name,
                   disable=not self.show_progress(progress), leave=False)
        n = 0
        try:
            for conn, stamp, raw in self.reader.messages(connections=conns):
                decoders[conn.id].add(raw, stamp)
                n += 1
                if n % 65536 == 0:
                    bar.update(65536)
        except Exception as exc:  # storage backends raise assorted errors on corruption
            reason = (f"bag data unreadable after {n} messages, file corrupted "
                      f"({type(exc).__name__}: {exc})")
            mcaps = [self.path] if self.path.suffix == ".mcap" else sorted(
                self.path.glob("*.mcap")) if self.path.is_dir() else []
            if len(mcaps) != 1:
                raise self.fail(f"corrupted after {n} messages ({reason})") from None
            salvage = McapSource(mcaps[0], self.msg_dirs, damaged=reason)  # record by record
            self.warnings.extend(salvage.warnings)
            return salvage.read(requests, progress=progress, vectorised=vectorised)
        finally:
            bar.close()
        out = {}
        for topic in requests:
            dec = next(d for c, d in decoders.items() if d.topic == topic)
            out[topic] = dec.finish()
        return out

    def close(self) -> None:
        self.reader.close()
