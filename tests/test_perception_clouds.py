"""Point-cloud readers: round trips through plyfile / pypcd4 / rosbags writers, bad files."""

from __future__ import annotations

import numpy as np
import pytest
from plyfile import PlyData, PlyElement
from pypcd4 import Encoding, PointCloud
from rosbags.typesys import Stores, get_typestore

from spinid.errors import LogError
from spinid.perception.clouds import read_bag_clouds, read_pcd, read_ply


def _points(n: int = 257, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-5.0, 5.0, (n, 3)).astype(np.float32)


# ------------------------------------------------------------------------------ PLY


@pytest.mark.parametrize("text,byte_order", [(True, "="), (False, "<"), (False, ">")])
def test_ply_round_trip(tmp_path, text, byte_order):
    pts = _points()
    vert = np.empty(pts.shape[0], dtype=[("intensity", "u2"), ("x", "f4"), ("y", "f4"),
                                         ("z", "f4"), ("t", "f8")])
    vert["x"], vert["y"], vert["z"] = pts.T
    vert["intensity"] = np.arange(pts.shape[0]) % 700
    vert["t"] = np.linspace(0, 1, pts.shape[0])
    faces = np.empty(2, dtype=[("vertex_indices", "i4", (3,))])
    faces["vertex_indices"] = [[0, 1, 2], [2, 3, 4]]
    path = tmp_path / "cloud.ply"
    PlyData([PlyElement.describe(vert, "vertex"), PlyElement.describe(faces, "face")],
            text=text, byte_order=byte_order, comments=["spinid test"]).write(str(path))
    got = read_ply(path)
    np.testing.assert_allclose(got, pts, rtol=1e-6, atol=1e-6)


def test_ply_drops_nan_rows(tmp_path):
    pts = _points(10).astype("f4")
    pts[[2, 5], 1] = np.nan
    vert = np.array([tuple(p) for p in pts], dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    path = tmp_path / "nan.ply"
    PlyData([PlyElement.describe(vert, "vertex")]).write(str(path))
    assert read_ply(path).shape == (8, 3)


# ------------------------------------------------------------------------------ PCD


@pytest.mark.parametrize("encoding", [Encoding.ASCII, Encoding.BINARY])
def test_pcd_round_trip(tmp_path, encoding):
    pts = _points()
    inten = np.arange(pts.shape[0], dtype=np.float32)
    cloud = PointCloud.from_points([inten, pts[:, 0], pts[:, 1], pts[:, 2]],
                                   ("intensity", "x", "y", "z"),
                                   (np.float32, np.float32, np.float32, np.float32))
    path = tmp_path / "cloud.pcd"
    cloud.save(path, encoding=encoding)
    np.testing.assert_allclose(read_pcd(path), pts, rtol=1e-6, atol=1e-5)


def test_pcd_float64_and_multicount(tmp_path):
    path = tmp_path / "d.pcd"
    rows = "\n".join(f"{i} {i + 0.5} -{i} 7 8 9" for i in range(5))
    path.write_text("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z normal\nSIZE 8 8 8 4\n"
                    "TYPE F F F F\nCOUNT 1 1 1 3\nWIDTH 5\nHEIGHT 1\n"
                    "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 5\nDATA ascii\n" + rows + "\n")
    got = read_pcd(path)
    np.testing.assert_allclose(got[:, 1], np.arange(5) + 0.5)


# ------------------------------------------------------------------------------ bad files


def _write_ply(path, n=20, text=False):
    vert = np.array([tuple(p) for p in _points(n)], dtype=[("x", "f4"), ("y", "f4"),
                                                            ("z", "f4")])
    PlyData([PlyElement.describe(vert, "vertex")], text=text).write(str(path))


def _bad_files(tmp_path):
    out = {}
    p = tmp_path / "truncated.ply"
    _write_ply(p)
    p.write_bytes(p.read_bytes()[:-30])
    out[p] = "truncated"
    p = tmp_path / "truncated_ascii.ply"
    _write_ply(p, text=True)
    p.write_text("\n".join(p.read_text().splitlines()[:-4]) + "\n")
    out[p] = "truncated"
    p = tmp_path / "header.ply"
    p.write_bytes(b"plx\nformat ascii 1.0\nend_header\n")
    out[p] = "not a PLY"
    p = tmp_path / "noend.ply"
    p.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n")
    out[p] = "end_header"
    p = tmp_path / "noz.ply"
    vert = np.zeros(3, dtype=[("x", "f4"), ("y", "f4")])
    PlyData([PlyElement.describe(vert, "vertex")]).write(str(p))
    out[p] = "lacks property 'z'"
    p = tmp_path / "nan.ply"
    vert = np.full(4, np.nan, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    PlyData([PlyElement.describe(vert, "vertex")]).write(str(p))
    out[p] = "no finite points"
    p = tmp_path / "truncated.pcd"
    PointCloud.from_xyz_points(_points(30)).save(p, encoding=Encoding.BINARY)
    p.write_bytes(p.read_bytes()[:-7])
    out[p] = "truncated"
    p = tmp_path / "noz.pcd"
    PointCloud.from_points([_points(5)[:, 0], _points(5)[:, 1]], ("x", "y"),
                           (np.float32, np.float32)).save(p, encoding=Encoding.ASCII)
    out[p] = "lacks field 'z'"
    p = tmp_path / "nan.pcd"
    PointCloud.from_xyz_points(np.full((6, 3), np.nan, np.float32)).save(p)
    out[p] = "no finite points"
    p = tmp_path / "compressed.pcd"
    p.write_bytes(b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                  b"WIDTH 6\nHEIGHT 1\nPOINTS 6\nDATA binary_compressed\n" + bytes(40))
    out[p] = "binary_compressed"
    p = tmp_path / "garbage.pcd"
    p.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    out[p] = "PCD"
    return out


def test_bad_point_cloud_files_give_one_line_errors(tmp_path):
    for path, what in _bad_files(tmp_path).items():
        reader = read_ply if path.suffix == ".ply" else read_pcd
        with pytest.raises(LogError) as exc:
            reader(path)
        msg = str(exc.value)
        assert str(path) in msg and what in msg and "\n" not in msg, (path.name, msg)


# ------------------------------------------------------------------------------ bags


def _cloud_msg(types, pts, stamp_ns, frame, *, ros1):
    PointField = types["sensor_msgs/msg/PointField"]
    Header = types["std_msgs/msg/Header"]
    Time = types["builtin_interfaces/msg/Time"]
    rec = np.zeros(pts.shape[0], dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
                                        ("pad", "<f4"), ("intensity", "<f4")])
    rec["x"], rec["y"], rec["z"] = pts.T
    fields = [PointField(name=n, offset=o, datatype=7, count=1)
              for n, o in (("x", 0), ("y", 4), ("z", 8), ("intensity", 16))]
    sec, nsec = divmod(stamp_ns, 10**9)
    hdr = (Header(seq=0, stamp=Time(sec=sec, nanosec=nsec), frame_id=frame) if ros1
           else Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame))
    return types["sensor_msgs/msg/PointCloud2"](
        header=hdr, height=1, width=pts.shape[0], fields=fields, is_bigendian=False,
        point_step=20, row_step=20 * pts.shape[0], data=rec.view(np.uint8).copy(),
        is_dense=True)


def _odom_msg(types, t_ns, x, yaw, *, ros1):
    T = types
    sec, nsec = divmod(t_ns, 10**9)
    stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
    hdr = (T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="world") if ros1
           else T["std_msgs/msg/Header"](stamp=stamp, frame_id="world"))
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=0.0, z=1.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=np.sin(yaw / 2),
                                                      w=np.cos(yaw / 2)))
    twist = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0, y=0, z=0),
                                         angular=T["geometry_msgs/msg/Vector3"](x=0, y=0, z=0))
    return T["nav_msgs/msg/Odometry"](
        header=hdr, child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def write_cloud_bag(path, clouds, odom, *, ros1=False):
    """Write ``clouds`` = [(t_s, frame, pts)] and ``odom`` = [(t_s, x, yaw)] with rosbags."""
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = store.types
    pc_t = "sensor_msgs/msg/PointCloud2"
    od_t = "nav_msgs/msg/Odometry"
    if ros1:
        from rosbags.rosbag1 import Writer
        writer = Writer(path)
        ser = store.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer
        writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        ser = store.serialize_cdr
    with writer:
        c_pc = writer.add_connection("/cloud", pc_t, typestore=store) if clouds else None
        c_od = writer.add_connection("/spinid/odometry", od_t, typestore=store) if odom else None
        events = [(int(round(t * 1e9)), c_od, _odom_msg(types, int(round(t * 1e9)), x, yaw,
                                                         ros1=ros1), od_t)
                  for t, x, yaw in odom]
        events += [(int(round(t * 1e9)), c_pc, _cloud_msg(types, pts, int(round(t * 1e9)), fr,
                                                           ros1=ros1), pc_t)
                   for t, fr, pts in clouds]
        for t_ns, conn, msg, typ in sorted(events, key=lambda e: e[0]):
            writer.write(conn, t_ns + 10**9, ser(msg, typ))


@pytest.mark.parametrize("ros1", [False, True])
def test_bag_pointcloud2_round_trip(tmp_path, ros1):
    pts = _points(40)
    # odometry: x = t, yaw = (pi/2) t, over 2 s
    odom = [(t, float(t), np.pi / 2 * t) for t in np.linspace(0.0, 2.0, 21)]
    clouds = [(0.5, "world", pts), (1.0, "base_link", pts)]
    path = tmp_path / ("run.bag" if ros1 else "run_ros2")
    write_cloud_bag(path, clouds, odom, ros1=ros1)
    got = read_bag_clouds(path)
    assert got.cloud_topic == "/cloud" and got.frames == ("base_link", "world")
    np.testing.assert_allclose(got.chunks[0], pts, atol=1e-6)
    # body-frame cloud at t = 1 s: pose x = 1, z = 1, yaw = 90 deg
    expect = np.column_stack([1.0 - pts[:, 1], pts[:, 0], 1.0 + pts[:, 2]])
    np.testing.assert_allclose(got.chunks[1], expect, atol=1e-5)
    assert got.trajectory.duration_s == pytest.approx(2.0)
    np.testing.assert_allclose(got.stamps_s, [0.5, 1.0])


def test_bag_errors(tmp_path):
    path = tmp_path / "only_odom"
    write_cloud_bag(path, [], [(0.0, 0.0, 0.0), (1.0, 1.0, 0.0)])
    with pytest.raises(LogError, match="no PointCloud2 topic"):
        read_bag_clouds(path)
    path = tmp_path / "nan_cloud"
    write_cloud_bag(path, [(0.0, "world", np.full((5, 3), np.nan, np.float32))], [])
    with pytest.raises(LogError, match="no finite points"):
        read_bag_clouds(path)
    with pytest.raises(LogError, match="no PointCloud2 topic '/nope'"):
        read_bag_clouds(tmp_path / "nan_cloud", cloud_topic="/nope")
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag at all")
    with pytest.raises(LogError, match="junk.bag: cannot read bag"):
        read_bag_clouds(junk)


def test_pointcloud2_organised_padded_big_endian():
    from spinid.perception.clouds import pointcloud2_xyz

    types = get_typestore(Stores.ROS2_HUMBLE).types
    h, w, step, row = 2, 3, 16, 16 * 3 + 5                      # 5 padding bytes per row
    pts = _points(h * w)[:, :2]
    z = np.arange(h * w, dtype=">f4")
    data = np.zeros(h * row, dtype=np.uint8)
    for r in range(h):
        for c in range(w):
            i = r * w + c
            base = r * row + c * step
            rec = np.array([pts[i, 0]], ">f4").tobytes() + np.array([pts[i, 1]], ">f4").tobytes()
            data[base:base + 8] = np.frombuffer(rec, np.uint8)
            data[base + 12:base + 16] = np.frombuffer(z[i:i + 1].tobytes(), np.uint8)
    PF = types["sensor_msgs/msg/PointField"]
    msg = types["sensor_msgs/msg/PointCloud2"](
        header=types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](
            sec=0, nanosec=0), frame_id="world"),
        height=h, width=w, fields=[PF(name="x", offset=0, datatype=7, count=1),
                                   PF(name="y", offset=4, datatype=7, count=1),
                                   PF(name="z", offset=12, datatype=7, count=1)],
        is_bigendian=True, point_step=step, row_step=row, data=data, is_dense=True)
    got = pointcloud2_xyz(msg, "test")
    np.testing.assert_allclose(got[:, :2], pts.astype("f4"), rtol=1e-6)
    np.testing.assert_allclose(got[:, 2], np.arange(h * w))
    msg.data = data[:-10]
    with pytest.raises(LogError, match="shorter"):
        pointcloud2_xyz(msg, "test")
