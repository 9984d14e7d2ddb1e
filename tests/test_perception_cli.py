"""``spinid fov`` and ``spinid coverage`` end to end (JSON, text, reports, one-line errors)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from plyfile import PlyData, PlyElement
from pypcd4 import Encoding, PointCloud
from test_perception_clouds import write_cloud_bag

from spinid.cli import main
from spinid.logs import schema
from spinid.model.rotations import quat_from_axis_angle, quat_multiply
from spinid.report.check import parse


def _run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def _table(path, t, xy, yaw_rate=0.0, wobble_rad=0.0):
    """Canonical flight table (CSV) of a level or wobbling body spinning at ``yaw_rate``."""
    q = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw_rate * t)
    if wobble_rad:
        pitch = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), wobble_rad * np.sin(3.0 * t))
        q = quat_multiply(q, pitch)
    df = pd.DataFrame({schema.TIME: t})
    for c, v in zip(schema.POSITION, (xy[:, 0], xy[:, 1], np.full(t.size, 1.2)), strict=True):
        df[c] = v
    for c, v in zip(schema.QUATERNION, q.T, strict=True):
        df[c] = v
    df.to_csv(path, index=False)
    return path


def test_fov_json_rear_obstacle(capsys):
    rc, out, _ = _run(capsys, "fov", "-a", "II", "--spin-rate", "8.2", "--obstacle", "paper",
                      "--ray-step", "2", "--json")
    assert rc == 0
    res = json.loads(out)
    spin, horiz, tilted = res["mounts"]
    assert spin["swept_vfov_deg"] == pytest.approx(109.0)
    assert horiz["lowest_deg"] == pytest.approx(-7.0) and horiz["refresh_period_s"] is None
    assert tilted["lowest_deg"] == pytest.approx(-32.0)
    caps = {c["mount"]: c for c in res["obstacles"][0]["captures"]}
    assert caps["spinning tilted"]["captured"]
    assert not caps["fixed horizontal"]["captured"] and not caps["fixed tilted"]["captured"]
    assert res["obstacles"][0]["depression"]["min_deg"] == pytest.approx(18.43, abs=0.01)


def test_fov_text_default_spin_rate_and_trajectory(tmp_path, capsys):
    t = np.linspace(0.0, 3.0, 301)                       # 100 Hz, 11 rad/s: 6.3 deg/sample
    path = _table(tmp_path / "hover.csv", t, np.zeros((t.size, 2)), yaw_rate=11.0,
                  wobble_rad=math.radians(5.0))
    rc, out, _ = _run(capsys, "fov", "-a", "I", "--trajectory", str(path), "--turns", "1.5")
    assert rc == 0
    assert "yaw-damping law" in out and "spinning tilted" in out and "turns at +11.000" in out
    rc, out, _ = _run(capsys, "fov", "-a", "I", "--trajectory", str(path), "--json")
    tr = json.loads(out)["trajectory"]
    assert tr["mean_yaw_rate_radps"] == pytest.approx(11.0)
    # a +-5 deg pitch wobble widens the envelope beyond the level 109 deg
    lo, hi = tr["envelope_deg"]
    assert lo < -34.0 and hi - lo > 112.0
    assert tr["first_turn_s"] == pytest.approx(2 * math.pi / 11.0, abs=0.01)


def test_fov_report(tmp_path, capsys):
    out_html = tmp_path / "fov.html"
    rc, out, _ = _run(capsys, "fov", "-a", "III", "--spin-rate", "4.69", "--obstacle",
                      "size=0.6,distance=1.2,bearing=180,name=rear cube", "--ray-step", "2",
                      "--report", str(out_html))
    assert rc == 0 and str(out_html) in out
    page = parse(out_html.read_text())
    assert not page.errors and len(page.images) == 4      # the coverage curve's print version
    assert out_html.read_text().count('data-interactive="bokeh"') == 1
    ids = [s[0] for s in page.sections]
    assert {"summary", "swept-envelope", "obstacle-capture", "provenance"} <= set(ids)
    assert any("rear cube" in t for t in page.text)


def _ply(path, pts):
    vert = np.array([tuple(p) for p in pts.astype("f4")],
                    dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    PlyData([PlyElement.describe(vert, "vertex")]).write(str(path))
    return path


def _block(nx, ny, nz, seed):
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    base = np.column_stack([i.ravel(), j.ravel(), k.ravel()]).astype(float)
    return (base + np.random.default_rng(seed).uniform(0.1, 0.9, base.shape)) * 0.1


def test_coverage_cli_hand_computed(tmp_path, capsys):
    """Same scene as tests/test_perception_coverage.py, through files: A as PLY, B as PCD."""
    a = _ply(tmp_path / "a.ply", _block(10, 20, 10, 1))
    b = tmp_path / "b.pcd"
    PointCloud.from_xyz_points(_block(40, 20, 1, 2).astype(np.float32)).save(
        b, encoding=Encoding.BINARY)
    ta = _table(tmp_path / "ta.csv", np.array([0.0, 10.0]),
                np.array([[-1.0, -5.0], [-1.0, 7.0]]))
    tb = _table(tmp_path / "tb.csv", np.array([0.0, 20.0]), np.array([[4.5, -5.0], [4.5, 7.0]]))
    rc, out, _ = _run(capsys, "coverage", str(a), str(b), "--trajectory", str(ta),
                      "--trajectory", str(tb), "--json")
    assert rc == 0
    res = json.loads(out)
    assert res["n_ref_voxels"] == 2600 and res["n_ref_cells"] == 800
    ra, rb = res["runs"]
    assert ra["c3d_pct"] == pytest.approx(100 * 2000 / 2600) and ra["c3m_pct"] == 50.0
    assert rb["c3d_pct"] == pytest.approx(100 * 800 / 2600) and rb["c3m_pct"] == 62.5
    assert rb["c3m_rate_pct_per_s"] == pytest.approx(62.5 / 20)
    html = tmp_path / "cov.html"
    rc, out, _ = _run(capsys, "coverage", str(a), str(b), "--report", str(html))
    assert rc == 0 and "76.9%" in out and "n/a" in out
    page = parse(html.read_text())
    assert not page.errors and len(page.images) == 1


def test_coverage_cli_bag_runs(tmp_path, capsys):
    """Two bags: the same wall seen from two paths; the second also sees the floor."""
    wall = _block(1, 30, 20, 3) + np.array([3.0, -1.5, 0.0])
    floor = _block(20, 30, 1, 4)
    odom = [(t, 0.5 * t, 0.0) for t in np.linspace(0.0, 4.0, 41)]
    write_cloud_bag(tmp_path / "one", [(1.0, "world", wall.astype(np.float32))], odom)
    write_cloud_bag(tmp_path / "two.bag", [(1.0, "world", wall.astype(np.float32)),
                                            (2.0, "world", floor.astype(np.float32))],
                    odom, ros1=True)
    rc, out, err = _run(capsys, "coverage", str(tmp_path / "one"), str(tmp_path / "two.bag"),
                        "--json")
    assert rc == 0, err
    one, two = json.loads(out)["runs"]
    assert two["c3d_pct"] == pytest.approx(100.0)
    assert one["c3d_pct"] == pytest.approx(100 * 600 / (600 + 600))
    assert one["duration_s"] == pytest.approx(4.0)


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.ply"
    bad.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\n"
                    b"property float y\nproperty float z\nend_header\n1 2 3\n")
    rc, _, err = _run(capsys, "coverage", str(bad))
    assert rc == 2 and err.count("\n") == 1 and str(bad) in err and "truncated" in err
    rc, _, err = _run(capsys, "coverage", str(bad), "--trajectory", str(bad),
                      "--trajectory", str(bad))
    assert rc == 2 and err.count("\n") == 1
    rc, _, err = _run(capsys, "fov", "-a", "II", "--obstacle", "size=-1")
    assert rc == 2 and "--obstacle" in err and err.count("\n") == 1
    rc, _, err = _run(capsys, "fov", "-a", "II", "--fraction", "1.5")
    assert rc == 2 and "--fraction" in err
    missing = tmp_path / "nope.parquet"
    rc, _, err = _run(capsys, "fov", "-a", "II", "--trajectory", str(missing))
    assert rc == 2 and "no such file" in err


def test_fov_trajectory_from_a_flight_log(capsys):
    log = Path(__file__).resolve().parents[1] / "datasets" / "fit" / "II" / "hover.mcap"
    rc, out, _ = _run(capsys, "fov", "-a", "II", "--trajectory", str(log), "--json")
    tr = json.loads(out)["trajectory"]
    assert rc == 0 and 6.5 < tr["mean_yaw_rate_radps"] < 8.5      # the simulated passive spin
    lo, hi = tr["envelope_deg"]
    assert lo == pytest.approx(-32.0, abs=1.0) and hi == pytest.approx(77.0, abs=1.0)
