"""Log readers, one per storage format, behind :func:`open_source`."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from spinid.errors import LogError
from spinid.logs.sources.base import DamagedLog, Source, TopicData, TopicMeta

__all__ = ["Source", "TopicData", "TopicMeta", "open_source"]

FORMATS_HELP = ("a ROS 1 .bag, a ROS 2 bag directory, .db3 or .mcap, a PX4 .ulg or a "
                ".csv table")


MAGIC = {".bag": (b"#ROSBAG V2.0", "ROS 1 bag"), ".mcap": (b"\x89MCAP0\r\n", "MCAP file"),
         ".ulg": (b"ULog\x01\x12\x35", "PX4 ULog"), ".db3": (b"SQLite format 3\x00", "SQLite bag")}


def _shown(data: bytes) -> str:
    """Bytes for a one-line message: printable ASCII quoted, anything else as hex."""
    if data and all(32 <= b < 127 for b in data):
        return repr(data.decode("ascii"))
    return "hex " + data.hex(" ")


def _format(path: Path) -> str:
    """The storage format (as a suffix) from the file's first bytes, checked against its
    suffix."""
    with path.open("rb") as fh:
        head = fh.read(16)
    found = next((sfx for sfx, (magic, _) in MAGIC.items() if head.startswith(magic)), None)
    suffix = path.suffix.lower()
    if suffix in MAGIC and found != suffix:
        raise LogError(f"{path}: not a valid {MAGIC[suffix][1]} (its first bytes are "
                       f"{_shown(head[:12])}; corrupted or mislabelled)")
    if found is None:
        raise LogError(f"{path}: unknown log format (expected {FORMATS_HELP})")
    return found


def _reason(exc: DamagedLog) -> str:
    """The part of a reader error after the file name."""
    return str(exc).split(": ", 1)[-1]


def open_source(path: str | Path, msg_dirs: Iterable[str | Path] = ()) -> Source:
    """Open ``path`` read-only with the reader its format needs.

    Raises :class:`LogError` with a one-line reason for missing paths, directories that are
    not ROS 2 bags, empty or unrecognised files.
    """
    from spinid.logs.sources.csvlog import CsvSource
    from spinid.logs.sources.mcap import McapSource, mcap_profile
    from spinid.logs.sources.rosbag import RosbagSource
    from spinid.logs.sources.ulog import ULogSource

    path = Path(path)
    msg_dirs = tuple(msg_dirs)
    if not path.exists():
        raise LogError(f"{path}: no such file or directory")
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            inside = sorted(p.name for p in path.iterdir())[:5]
            raise LogError(f"{path}: directory is not a ROS 2 bag (no metadata.yaml; "
                           f"contains {', '.join(inside) or 'nothing'}); expected "
                           f"{FORMATS_HELP}")
        storage = sorted(path.glob("*.mcap"))
        if storage:
            try:
                return RosbagSource(path, msg_dirs)
            except DamagedLog as exc:
                if len(storage) == 1 and mcap_profile(storage[0]) is not None:
                    return McapSource(storage[0], msg_dirs, damaged=_reason(exc))
                raise
        return RosbagSource(path, msg_dirs)
    if path.stat().st_size == 0:
        raise LogError(f"{path}: file is empty")
    if path.suffix.lower() == ".csv":
        return CsvSource(path, msg_dirs)
    suffix = _format(path)
    if suffix == ".ulg":
        return ULogSource(path, msg_dirs)
    if suffix == ".mcap":
        profile = mcap_profile(path)
        if profile is None:
            raise LogError(f"{path}: MCAP header record is unreadable (corrupted file)")
        if profile == "ros1":
            return McapSource(path, msg_dirs)
        try:
            return RosbagSource(path, msg_dirs)
        except DamagedLog as exc:
            return McapSource(path, msg_dirs, damaged=_reason(exc))
    return RosbagSource(path, msg_dirs)
