"""Point-cloud readers: PLY (ascii, binary little/big endian), PCD (ascii, binary) and
``sensor_msgs/PointCloud2`` messages in ROS 1 / ROS 2 bags (rosbags ``AnyReader``).

Each reader returns the finite ``x, y, z`` coordinates as an ``(n, 3)`` float64 array (rows
with NaN/Inf are dropped, as organised clouds mark missing returns that way). Every problem
with a file is a one-line :class:`~spinid.errors.LogError` naming the file: wrong or missing
header, unsupported encoding, missing ``x``/``y``/``z`` fields, truncated data, no finite
point.

Bags: the cloud topic defaults to the only ``PointCloud2`` topic; the trajectory comes from
the only ``nav_msgs/Odometry`` topic (pose in world). A cloud whose ``header.frame_id`` equals
the odometry's ``child_frame_id`` is in the body frame and is moved to the world with the
pose interpolated at its stamp; any other cloud is taken as already registered in the world
frame (e.g. FAST-LIVO2's ``/cloud_registered``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spinid.errors import LogError
from spinid.model.rotations import rotate_body_to_world
from spinid.perception.coverage import Run, voxel_keys
from spinid.perception.trajectory import Trajectory

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_MAX_HEADER_BYTES = 1 << 20


def _finite_xyz(xyz: np.ndarray, path: Path) -> np.ndarray:
    xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
    if xyz.shape[0] == 0:
        raise LogError(f"{path}: holds no points")
    ok = np.all(np.isfinite(xyz), axis=1)
    if not ok.any():
        raise LogError(f"{path}: no finite points (all {xyz.shape[0]} are NaN/Inf)")
    return xyz[ok]


def _read_header(path: Path, terminator: re.Pattern[bytes],
                 kind: str) -> tuple[list[str], int]:
    """Header lines (decoded, stripped) up to and including the line matching
    ``terminator``, and the byte offset of the data that follows it."""
    lines: list[str] = []
    offset = 0
    with path.open("rb") as fh:
        while offset < _MAX_HEADER_BYTES:
            raw = fh.readline()
            if not raw:
                break
            offset += len(raw)
            try:
                line = raw.decode("ascii").strip()
            except UnicodeDecodeError:
                raise LogError(f"{path}: not a {kind} file (header is not ASCII text)") from None
            lines.append(line)
            if terminator.match(raw):
                return lines, offset
    return lines, -1


# ------------------------------------------------------------------------------------ PLY


def read_ply(path: str | Path) -> np.ndarray:
    """``x, y, z`` of the ``vertex`` element of a PLY file (ascii or binary)."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: no such file")
    with path.open("rb") as fh:
        magic = fh.readline(8).strip()
    if magic != b"ply":
        raise LogError(f"{path}: not a PLY file (first line is not 'ply')")
    lines, data_offset = _read_header(path, re.compile(rb"^end_header\s*$"), "PLY")
    if data_offset < 0:
        raise LogError(f"{path}: PLY header has no 'end_header' line")
    fmt = None
    elements: list[tuple[str, int, list[tuple[str, str | None]]]] = []
    for line in lines[1:-1]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            if len(words) == 5 and words[1] == "list":
                elements[-1][2].append((words[4], None))
            elif len(words) == 3 and words[1] in _PLY_TYPES:
                elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
            else:
                raise LogError(f"{path}: bad PLY property line {line!r}")
        else:
            raise LogError(f"{path}: bad PLY header line {line!r}")
    endian = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
    if fmt not in endian:
        raise LogError(f"{path}: PLY format {fmt!r} is not ascii, binary_little_endian or "
                       "binary_big_endian")
    names = [e[0] for e in elements]
    if "vertex" not in names:
        raise LogError(f"{path}: PLY file has no 'vertex' element")
    vi = names.index("vertex")
    _, n, props = elements[vi]
    prop_names = [p[0] for p in props]
    for axis in "xyz":
        if axis not in prop_names:
            raise LogError(f"{path}: PLY vertex element lacks property '{axis}'")
    if any(t is None for _, t in props):
        raise LogError(f"{path}: PLY vertex element has list properties (not supported)")
    if fmt == "ascii":
        return _finite_xyz(_ply_ascii(path, data_offset, elements, vi), path)
    skip = 0
    for name, count, eprops in elements[:vi]:
        if any(t is None for _, t in eprops):
            raise LogError(f"{path}: PLY element {name!r} before 'vertex' has list "
                           "properties (not supported in binary files)")
        skip += count * np.dtype([(pn, t) for pn, t in eprops]).itemsize
    dtype = np.dtype([(pn, endian[fmt] + t) for pn, t in props])
    start = data_offset + skip
    available = max(0, path.stat().st_size - start) // dtype.itemsize
    if available < n:
        raise LogError(f"{path}: truncated: header declares {n} vertices, data holds {available}")
    rec = np.fromfile(path, dtype=dtype, count=n, offset=start)
    return _finite_xyz(np.column_stack([rec["x"], rec["y"], rec["z"]]), path)


def _ply_ascii(path: Path, data_offset: int, elements, vi: int) -> np.ndarray:
    with path.open("rb") as fh:
        fh.seek(data_offset)
        text = fh.read().decode("ascii", errors="replace").splitlines()
    rows = [r for r in text if r.strip()]
    first = sum(count for _, count, _ in elements[:vi])
    _, n, props = elements[vi]
    body = rows[first:first + n]
    if len(body) < n:
        raise LogError(f"{path}: truncated: header declares {n} vertices, data holds "
                       f"{max(0, len(body))}")
    order = [next(i for i, (pn, _) in enumerate(props) if pn == a) for a in "xyz"]
    try:
        table = np.array([r.split() for r in body], dtype=float)
    except ValueError:
        raise LogError(f"{path}: PLY ascii vertex rows are not {len(props)} numbers") from None
    if table.ndim != 2 or table.shape[1] != len(props):
        raise LogError(f"{path}: PLY ascii vertex rows are not {len(props)} numbers")
    return table[:, order]


# ------------------------------------------------------------------------------------ PCD

_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT",
             "POINTS", "DATA")


def read_pcd(path: str | Path) -> np.ndarray:
    """``x, y, z`` of a PCL ``.pcd`` file with ``DATA ascii`` or ``DATA binary``.

    ``VIEWPOINT`` is ignored (PCL stores it beside the points, not applied to them).
    """
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: no such file")
    lines, data_offset = _read_header(path, re.compile(rb"^DATA\b"), "PCD")
    if data_offset < 0:
        raise LogError(f"{path}: not a PCD file (no 'DATA' header line)")
    hdr: dict[str, list[str]] = {}
    for line in lines:
        if not line or line.startswith("#"):
            continue
        words = line.split()
        if words[0] not in _PCD_KEYS:
            raise LogError(f"{path}: not a PCD file (unexpected header line {line!r})")
        hdr[words[0]] = words[1:]
    for key in ("FIELDS", "SIZE", "TYPE", "DATA"):
        if key not in hdr:
            raise LogError(f"{path}: PCD header lacks {key}")
    fields = hdr["FIELDS"]
    nf = len(fields)
    try:
        sizes = [int(s) for s in hdr["SIZE"]]
        counts = [int(c) for c in hdr.get("COUNT", ["1"] * nf)]
        width = int(hdr.get("WIDTH", ["0"])[0])
        height = int(hdr.get("HEIGHT", ["1"])[0])
        n = int(hdr["POINTS"][0]) if "POINTS" in hdr else width * height
    except (ValueError, IndexError):
        raise LogError(f"{path}: PCD header has non-integer SIZE/COUNT/WIDTH/HEIGHT/POINTS") \
            from None
    types = hdr["TYPE"]
    if not (len(sizes) == len(types) == len(counts) == nf):
        raise LogError(f"{path}: PCD header FIELDS/SIZE/TYPE/COUNT have different lengths")
    for axis in "xyz":
        if axis not in fields:
            raise LogError(f"{path}: PCD file lacks field '{axis}'")
    kinds = {"F": "f", "I": "i", "U": "u"}
    dt = []
    for name, size, typ, cnt in zip(fields, sizes, types, counts, strict=True):
        if typ not in kinds or size not in (1, 2, 4, 8) or (typ == "F" and size not in (4, 8)):
            raise LogError(f"{path}: PCD field {name!r} has unsupported TYPE {typ} SIZE {size}")
        if name in "xyz" and cnt != 1:
            raise LogError(f"{path}: PCD field {name!r} has COUNT {cnt} (expected 1)")
        dt.append((name if name != "_" else f"_pad{len(dt)}", f"<{kinds[typ]}{size}",
                   (cnt,) if cnt > 1 else ()))
    dtype = np.dtype(dt)
    encoding = hdr["DATA"][0] if hdr["DATA"] else ""
    if encoding == "ascii":
        xyz = _pcd_ascii(path, data_offset, fields, counts, n)
    elif encoding == "binary":
        available = max(0, path.stat().st_size - data_offset) // dtype.itemsize
        if available < n:
            raise LogError(f"{path}: truncated: header declares {n} points, data holds "
                           f"{available}")
        rec = np.fromfile(path, dtype=dtype, count=n, offset=data_offset)
        xyz = np.column_stack([rec["x"], rec["y"], rec["z"]])
    elif encoding == "binary_compressed":
        raise LogError(f"{path}: PCD 'DATA binary_compressed' is not supported; save the "
                       "cloud as binary or ascii")
    else:
        raise LogError(f"{path}: PCD DATA encoding {encoding!r} is not ascii or binary")
    return _finite_xyz(xyz, path)


def _pcd_ascii(path: Path, data_offset: int, fields, counts, n: int) -> np.ndarray:
    with path.open("rb") as fh:
        fh.seek(data_offset)
        rows = [r for r in fh.read().decode("ascii", errors="replace").splitlines()
                if r.strip()]
    if len(rows) < n:
        raise LogError(f"{path}: truncated: header declares {n} points, data holds {len(rows)}")
    width = sum(counts)
    try:
        table = np.array([r.split() for r in rows[:n]], dtype=float)
    except ValueError:
        raise LogError(f"{path}: PCD ascii rows are not {width} numbers") from None
    if table.ndim != 2 or table.shape[1] != width:
        raise LogError(f"{path}: PCD ascii rows are not {width} numbers")
    starts = np.cumsum([0, *counts[:-1]])
    return table[:, [int(starts[fields.index(a)]) for a in "xyz"]]


# ------------------------------------------------------------------------------ bags

_PC2_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
ODOMETRY = "nav_msgs/msg/Odometry"


def pointcloud2_xyz(msg, where: str) -> np.ndarray:
    """``(n, 3)`` float64 ``x, y, z`` of a deserialised ``sensor_msgs/PointCloud2`` message
    (all points, NaN included), honouring ``point_step``, ``row_step`` and endianness."""
    by_name = {f.name: f for f in msg.fields}
    for axis in "xyz":
        if axis not in by_name:
            raise LogError(f"{where}: PointCloud2 lacks field '{axis}'")
    order = ">" if msg.is_bigendian else "<"
    fmt = {}
    for axis in "xyz":
        f = by_name[axis]
        if f.datatype not in _PC2_TYPES:
            raise LogError(f"{where}: PointCloud2 field '{axis}' has unknown datatype "
                           f"{f.datatype}")
        fmt[axis] = (order + _PC2_TYPES[f.datatype], f.offset)
    step = int(msg.point_step)
    dtype = np.dtype({"names": list(fmt), "formats": [v[0] for v in fmt.values()],
                      "offsets": [v[1] for v in fmt.values()], "itemsize": step})
    h, w, row = int(msg.height), int(msg.width), int(msg.row_step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if h * w == 0:
        return np.empty((0, 3))
    if row < w * step or data.size < (h - 1) * row + w * step:
        raise LogError(f"{where}: PointCloud2 data is shorter than height*row_step "
                       f"({data.size} < {h * row} bytes)")
    if row != w * step:
        data = np.concatenate([data[r * row:r * row + w * step] for r in range(h)])
    rec = np.frombuffer(data[:h * w * step].tobytes(), dtype=dtype, count=h * w)
    return np.column_stack([rec["x"], rec["y"], rec["z"]]).astype(float)


@dataclass(frozen=True)
class BagClouds:
    """Point clouds of a bag, in the world frame, and the odometry trajectory (if any)."""

    chunks: list[np.ndarray]
    trajectory: Trajectory | None
    stamps_s: np.ndarray
    cloud_topic: str
    frames: tuple[str, ...]


def read_bag_clouds(path: str | Path, cloud_topic: str | None = None,
                    odom_topic: str | None = None) -> BagClouds:
    """Read every ``PointCloud2`` message of ``cloud_topic`` and the ``Odometry`` trajectory.

    Times are seconds since the first cloud or odometry stamp (``header.stamp``).
    """
    from rosbags.highlevel import AnyReader

    from spinid.logs.typestore import make_typestore

    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file or directory")
    try:
        with AnyReader([path], default_typestore=make_typestore()) as reader:
            clouds = [c for c in reader.connections if c.msgtype == POINTCLOUD2]
            odoms = [c for c in reader.connections if c.msgtype == ODOMETRY]
            cloud_conn = _pick(path, clouds, cloud_topic, "PointCloud2", required=True)
            odom_conn = _pick(path, odoms, odom_topic, "Odometry", required=False)
            raw_clouds, odo = [], []
            conns = [cloud_conn] + ([odom_conn] if odom_conn is not None else [])
            for conn, _, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                if conn is cloud_conn:
                    raw_clouds.append((stamp, msg.header.frame_id,
                                       pointcloud2_xyz(msg, f"{path} {conn.topic}")))
                else:
                    po, ori = msg.pose.pose.position, msg.pose.pose.orientation
                    odo.append((stamp, msg.child_frame_id, po.x, po.y, po.z,
                                ori.w, ori.x, ori.y, ori.z))
    except LogError:
        raise
    except Exception as exc:  # rosbags raises many reader/deserialiser error types
        raise LogError(f"{path}: cannot read bag ({type(exc).__name__}: {exc})") from None
    if not raw_clouds:
        raise LogError(f"{path}: topic {cloud_conn.topic} has no messages")
    t0 = min([c[0] for c in raw_clouds] + [o[0] for o in odo])
    traj, body_frame = None, None
    if odo:
        odo.sort(key=lambda r: r[0])
        arr = np.array([r[2:] for r in odo], dtype=float)
        t = np.array([r[0] for r in odo]) - t0
        keep = np.concatenate([[True], np.diff(t) > 0])
        traj = Trajectory(t[keep], arr[keep, :3], arr[keep, 3:],
                          source=f"{path} {odom_conn.topic}")
        body_frame = odo[0][1]
    chunks, stamps, frames = [], [], set()
    for stamp, frame, xyz in raw_clouds:
        frames.add(frame)
        ok = np.all(np.isfinite(xyz), axis=1)
        xyz = xyz[ok]
        if traj is not None and frame == body_frame and xyz.size:
            p, q = traj.interpolate(np.array([stamp - t0]))
            xyz = p[0] + rotate_body_to_world(q[0], xyz)
        chunks.append(xyz)
        stamps.append(stamp - t0)
    if not any(c.size for c in chunks):
        raise LogError(f"{path}: topic {cloud_conn.topic} has no finite points")
    return BagClouds(chunks, traj, np.array(stamps), cloud_conn.topic, tuple(sorted(frames)))


def _pick(path: Path, conns, topic: str | None, kind: str, *, required: bool):
    if topic is not None:
        match = [c for c in conns if c.topic == topic]
        if not match:
            have = ", ".join(sorted({c.topic for c in conns})) or "none"
            raise LogError(f"{path}: no {kind} topic {topic!r} (has: {have})")
        return match[0]
    topics = sorted({c.topic for c in conns})
    if not topics:
        if required:
            raise LogError(f"{path}: bag has no {kind} topic")
        return None
    if len(topics) > 1:
        raise LogError(f"{path}: several {kind} topics ({', '.join(topics)}); choose one")
    return next(c for c in conns if c.topic == topics[0])


def read_cloud_file(path: str | Path) -> np.ndarray:
    """Finite points of a ``.ply`` or ``.pcd`` file ``(n, 3)``."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".ply":
        return read_ply(p)
    if suffix == ".pcd":
        return read_pcd(p)
    raise LogError(f"{p}: not a point-cloud file (.ply or .pcd)")


def load_run(path: str | Path, voxel_m: float, trajectory: Trajectory | None = None, *,
             cloud_topic: str | None = None, odom_topic: str | None = None) -> Run:
    """One inspection run for :func:`~spinid.perception.coverage.coverage_metrics`.

    ``path`` is a ``.ply``/``.pcd`` file (its trajectory, if any, given separately) or a bag
    (``.bag``, ``.mcap``, ``.db3`` or a rosbag2 directory) holding the clouds and, normally,
    the odometry. The duration is the trajectory's time span (for a bag without odometry,
    the span of the cloud stamps).
    """
    p = Path(path)
    if p.suffix.lower() in (".ply", ".pcd"):
        keys = voxel_keys(read_cloud_file(p), voxel_m, str(p))
        traj = trajectory
        duration = traj.duration_s if traj is not None else None
    else:
        if trajectory is not None:
            raise LogError(f"{p}: a bag carries its own trajectory (odometry); do not pass one")
        bag = read_bag_clouds(p, cloud_topic, odom_topic)
        keys = np.unique(np.concatenate([voxel_keys(c, voxel_m, str(p)) for c in bag.chunks]))
        traj = bag.trajectory
        duration = traj.duration_s if traj is not None else float(np.ptp(bag.stamps_s))
    return Run(name=p.name, voxels=keys,
               path_xy_m=None if traj is None else traj.position_w_m[:, :2],
               duration_s=duration)
