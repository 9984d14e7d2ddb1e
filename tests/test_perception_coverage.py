"""C_3D, C_3m and rates (Sec. VI-E) on synthetic scenes with hand-computed answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plyfile import PlyData, PlyElement

from spinid.errors import LogError
from spinid.perception.clouds import load_run
from spinid.perception.coverage import (
    Run,
    coverage_metrics,
    keys_to_indices,
    projected_cells,
    voxel_keys,
    within_distance_of_path,
)
from spinid.perception.trajectory import Trajectory

V = 0.1


def _centres(nx, ny, nz, x0=0, y0=0, z0=0, per_voxel=1, seed=0):
    """Points inside every voxel of an nx x ny x nz block starting at voxel (x0, y0, z0)."""
    i, j, k = np.meshgrid(np.arange(nx) + x0, np.arange(ny) + y0, np.arange(nz) + z0,
                          indexing="ij")
    base = np.column_stack([i.ravel(), j.ravel(), k.ravel()]).astype(float)
    jitter = np.random.default_rng(seed).uniform(0.05, 0.95, (per_voxel, *base.shape))
    return ((base[None] + jitter) * V).reshape(-1, 3)


def test_voxel_keys_round_trip_and_negative_coordinates():
    pts = np.array([[-0.05, 0.0, 0.0], [-0.15, 10.0, -3.01], [0.0999, 0.0, 0.0]])
    keys = voxel_keys(pts, V)
    idx = keys_to_indices(keys)
    assert {tuple(r) for r in idx} == {(-1, 0, 0), (-2, 100, -31), (0, 0, 0)}
    with pytest.raises(LogError, match="beyond"):
        voxel_keys(np.array([[1e6, 0.0, 0.0]]), V)


def test_synthetic_scene_hand_computed():
    """Run A: a 1 x 2 x 1 m block (10 x 20 x 10 voxels), 10 s, path along x = -1 m.
    Run B: a 4 x 2 m floor slab one voxel thick (40 x 20 x 1), 20 s, path along x = 4.5 m.

    |V_A| = 2000, |V_B| = 800, overlap = 10 x 20 x 1 = 200 -> |V_ref| = 2600.
    C_ref = xy cells of the union = 40 x 20 = 800 cells (x centres 0.05 .. 3.95).
    A: cells with x_c + 1 <= 3, i.e. x_c <= 2: 20 columns -> 400 / 800 = 50 %.
    B: cells with 4.5 - x_c <= 3, i.e. x_c >= 1.5: 25 columns -> 500 / 800 = 62.5 %.
    """
    a = _centres(10, 20, 10, per_voxel=3, seed=1)
    b = _centres(40, 20, 1, per_voxel=2, seed=2)
    # two-sample paths: the distance must be to the segment, not to its ends
    path_a = np.array([[-1.0, -5.0], [-1.0, 7.0]])
    path_b = np.array([[4.5, -5.0], [4.5, 7.0]])
    rep = coverage_metrics([Run("A", voxel_keys(a, V), path_a, 10.0),
                            Run("B", voxel_keys(b, V), path_b, 20.0)], voxel_m=V, radius_m=3.0)
    assert rep.n_ref_voxels == 2600 and rep.n_ref_cells == 800
    ra, rb = rep.runs
    assert ra.n_voxels == 2000 and rb.n_voxels == 800
    assert ra.c3d_pct == pytest.approx(100 * 2000 / 2600)
    assert rb.c3d_pct == pytest.approx(100 * 800 / 2600)
    assert ra.c3m_pct == pytest.approx(50.0)
    assert rb.c3m_pct == pytest.approx(62.5)
    assert ra.c3d_rate_pct_per_s == pytest.approx(100 * 2000 / 2600 / 10.0)
    assert rb.c3m_rate_pct_per_s == pytest.approx(62.5 / 20.0)
    # a third run changes the reference and so every figure (relative metric)
    c = _centres(10, 10, 1, x0=-20, seed=3)
    rep3 = coverage_metrics([Run("A", voxel_keys(a, V), path_a, 10.0),
                             Run("B", voxel_keys(b, V), path_b, 20.0),
                             Run("C", voxel_keys(c, V))], voxel_m=V)
    assert rep3.n_ref_voxels == 2700 and rep3.n_ref_cells == 900
    assert rep3.runs[0].c3d_pct == pytest.approx(100 * 2000 / 2700)
    assert rep3.runs[2].c3m_pct is None and rep3.runs[2].c3d_rate_pct_per_s is None


def test_within_distance_matches_brute_force():
    rng = np.random.default_rng(7)
    path = np.cumsum(rng.normal(0.0, 1.5, (30, 2)), axis=0)
    pts = rng.uniform(path.min(0) - 4, path.max(0) + 4, (4000, 2))
    a, b = path[:-1], path[1:]
    ab = b - a
    u = np.clip(np.einsum("pij,ij->pi", pts[:, None] - a, ab) / np.sum(ab * ab, 1), 0, 1)
    d = np.linalg.norm(a + u[..., None] * ab - pts[:, None], axis=2).min(axis=1)
    got = within_distance_of_path(pts, path, 3.0)
    assert np.array_equal(got, d <= 3.0)
    assert 0.1 < got.mean() < 0.9


def test_projected_cells_drop_z():
    keys = voxel_keys(_centres(3, 2, 5), V)
    assert projected_cells(keys).shape == (6, 2)


def test_load_run_from_ply_with_trajectory(tmp_path):
    pts = _centres(5, 5, 2, per_voxel=2)
    vert = np.array([tuple(p) for p in pts.astype("f4")],
                    dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    path = tmp_path / "run.ply"
    PlyData([PlyElement.describe(vert, "vertex")]).write(str(path))
    t = np.linspace(0.0, 12.5, 6)
    traj = Trajectory(t, np.column_stack([t, np.zeros(6), np.ones(6)]),
                      np.tile([1.0, 0, 0, 0], (6, 1)))
    run = load_run(path, V, traj)
    assert run.voxels.size == 50 and run.duration_s == pytest.approx(12.5)
    assert run.path_xy_m.shape == (6, 2)
    assert math.isclose(coverage_metrics([run]).runs[0].c3d_pct, 100.0)


def test_simulated_inspection_spinning_mount_covers_most():
    """Ray-cast scans of a walled room with pillars along one straight pass, by the three
    mounts of Sec. VI-A: the spinning tilted LiDAR maps the most voxels; C_3m depends on the
    path only (same path, same C_3m), as defined."""
    from spinid.model.airframe import load_airframe
    from spinid.model.rotations import quat_from_axis_angle
    from spinid.perception.capture import reference_mounts
    from spinid.perception.scene import Box, Scene, scan

    walls = (Box((-0.2, -0.2, 0.0), (12.2, 0.0, 3.0)), Box((-0.2, 8.0, 0.0), (12.2, 8.2, 3.0)),
             Box((-0.2, 0.0, 0.0), (0.0, 8.0, 3.0)), Box((12.0, 0.0, 0.0), (12.2, 8.0, 3.0)))
    pillars = tuple(Box((x, y, 0.0), (x + 0.4, y + 0.4, 3.0))
                    for x, y in ((3.0, 2.0), (3.0, 5.6), (8.0, 2.0), (8.0, 5.6)))
    scene = Scene(walls + pillars)
    t = np.arange(0.0, 8.0 + 1e-9, 0.1)
    pos = np.column_stack([1.0 + t, np.full(t.size, 4.0), np.full(t.size, 1.2)])
    runs = []
    for m in reference_mounts(load_airframe("II"), 8.20):
        q = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), m.spin_rate_radps * t)
        traj = Trajectory(t, pos, q)
        pts = np.vstack([p for _, p, _ in scan(scene, traj, m.lidar, m.lidar.ray_grid(3, 3))])
        runs.append(Run(m.name, voxel_keys(pts, V), pos[:, :2], traj.duration_s))
    rep = coverage_metrics(runs, voxel_m=V, radius_m=3.0)
    spin, horiz, tilted = rep.runs
    assert spin.c3d_pct > max(horiz.c3d_pct, tilted.c3d_pct) + 5.0
    assert spin.c3m_pct == horiz.c3m_pct == tilted.c3m_pct
    assert spin.c3d_rate_pct_per_s == pytest.approx(spin.c3d_pct / 8.0)
