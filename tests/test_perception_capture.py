"""Ray casting, line of sight, observed set and the rear-obstacle experiment (Sec. VI-A)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinid.model.airframe import load_airframe
from spinid.model.lidar import LidarModel
from spinid.perception.capture import (
    Mount,
    bearing_plane_depression_deg,
    capture_obstacles,
    reference_mounts,
)
from spinid.perception.scene import GROUND, NO_HIT, Box, Scene, cast_rays, observed_mask, scan
from spinid.perception.trajectory import hover_spin

HEIGHT = 1.2
CUBE = Box.cube_at_bearing(0.6, 1.2, 180.0, name="cube")   # near face 1.2 m behind
SCENE = Scene((CUBE,))


def _first_capture_yaw_by_hand() -> float:
    """Yaw [deg] at which the cube's far top corner (-1.8, +0.3, 0.6) enters the FoV of the
    25-deg tilted Mid-360 turning CCW, from sin(theta_S) = sin b cos e cos a + cos b sin e."""
    dx, dy, dz = -1.8, 0.3, 0.6 - HEIGHT
    e = math.atan2(dz, math.hypot(dx, dy))
    world_az = math.degrees(math.atan2(dy, dx))                    # 170.54 deg
    b = math.radians(25.0)
    c_lo = (math.sin(math.radians(-7.0)) - math.cos(b) * math.sin(e)) / (math.sin(b) * math.cos(e))
    return world_az - math.degrees(math.acos(c_lo))                # body azimuth must reach a1


def test_cast_rays_boxes_ground_and_parallel_rays():
    box = Box((2.0, -1.0, 0.0), (3.0, 1.0, 2.0))
    scene = Scene((box,))
    o = np.array([0.0, 0.0, 1.0])
    dirs = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0],
                     [0.0, 0.0, 1.0]])
    dist, hit = cast_rays(scene, o, dirs)
    assert dist[0] == pytest.approx(2.0) and hit[0] == 1
    assert dist[1] == pytest.approx(1.0) and hit[1] == GROUND
    assert hit[2] == NO_HIT and hit[3] == NO_HIT and hit[4] == NO_HIT
    # slanted ray into the box top: from (0,0,3) towards (2.5, 0, 2)
    d = np.array([[2.5, 0.0, -1.0]]) / math.hypot(2.5, 1.0)
    dist, hit = cast_rays(scene, np.array([0.0, 0.0, 3.0]), d)
    assert hit[0] == 1 and dist[0] == pytest.approx(math.hypot(2.5, 1.0))
    # origin inside a box: blocked at distance 0
    dist, hit = cast_rays(scene, np.array([2.5, 0.0, 1.0]), dirs[:1])
    assert hit[0] == 1 and dist[0] == 0.0


def test_scan_respects_range_limits():
    lidar = LidarModel()
    traj = hover_spin(HEIGHT, 0.0, 0.0)
    rays = lidar.ray_grid(2.0, 2.0)
    _, pts, hit = next(scan(Scene(()), traj, lidar, rays))
    r = np.linalg.norm(pts - traj.position_w_m[0], axis=1)
    assert np.all(hit == GROUND) and r.max() <= 9.0 and r.min() >= 0.1
    # the shallowest ground return is the ray reaching 9 m: depression asin(1.2 / 9)
    dep = np.degrees(np.arcsin(-(pts[:, 2] - HEIGHT) / r))
    assert dep.min() >= math.degrees(math.asin(HEIGHT / 9.0)) - 1e-9
    # a surface closer than r_min blocks every beam and returns nothing
    shell = Scene((Box((-0.05, -0.05, HEIGHT - 0.05), (0.05, 0.05, HEIGHT + 0.05)),))
    _, pts, _ = next(scan(shell, traj, lidar, rays))
    assert pts.shape[0] == 0


def test_required_depression_is_far_top_edge():
    dep = bearing_plane_depression_deg(CUBE, np.array([0.0, 0.0, HEIGHT]))
    assert dep.min_deg == pytest.approx(math.degrees(math.atan(0.6 / 1.8)))   # 18.43 deg
    assert dep.min_deg == pytest.approx(18.4, abs=0.05)
    assert dep.min_point_w_m == pytest.approx((-1.8, 0.0, 0.6))               # far top edge
    assert dep.max_deg == pytest.approx(45.0)                                 # near bottom edge
    assert dep.bearing_deg == pytest.approx(180.0)


def test_rear_obstacle_paper_result():
    """Both fixed references miss the rear cube; the spinning tilted mount captures it."""
    mounts = reference_mounts(load_airframe("II"), 8.20)
    period = 2 * math.pi / 8.20
    res = {m.name: capture_obstacles(m, SCENE, HEIGHT, period)[0] for m in mounts}
    assert not res["fixed horizontal"].captured and res["fixed horizontal"].n_returns == 0
    assert not res["fixed tilted"].captured and res["fixed tilted"].n_returns == 0
    spin = res["spinning tilted"]
    assert spin.captured and spin.n_returns > 1000
    expected = _first_capture_yaw_by_hand()                                   # 104.2 deg
    assert expected == pytest.approx(104.2, abs=0.1)
    assert expected - 0.01 <= spin.first_yaw_deg <= expected + 2.0
    assert spin.first_time_s == pytest.approx(math.radians(spin.first_yaw_deg) / 8.20)
    # every return on the cube looks at least 18.2 deg down (its far corners)
    assert spin.min_depression_deg >= math.degrees(math.atan2(0.6, math.hypot(1.8, 0.3))) - 0.01
    # the opposite spin direction captures it at the mirrored heading
    cw = capture_obstacles(Mount("cw", mounts[0].lidar, -8.20), SCENE, HEIGHT, period)[0]
    assert cw.first_yaw_deg == pytest.approx(-spin.first_yaw_deg, abs=1.01)


def test_fixed_tilted_mount_sees_the_cube_in_front():
    mounts = reference_mounts(load_airframe("II"), 8.20)
    front = Scene((Box.cube_at_bearing(0.6, 1.2, 0.0, name="front"),))
    res = capture_obstacles(mounts[2], front, HEIGHT, 1.0)[0]
    assert res.captured and res.first_time_s == 0.0
    assert not capture_obstacles(mounts[1], front, HEIGHT, 1.0)[0].captured


def test_observed_set_agrees_with_ray_casting():
    """V-B's observed set on sampled cube-surface points: same first-capture heading as the
    hand computation; only faces turned towards the sensor are ever observed."""
    traj = hover_spin(HEIGHT, 8.20, 2 * math.pi / 8.20, max_yaw_step_rad=math.radians(0.25))
    pts = CUBE.surface_points(0.02)
    first = observed_mask(SCENE, traj, LidarModel(), pts)
    seen = first >= 0
    yaw = np.degrees(traj.yaw_swept_rad())
    assert yaw[first[seen].min()] == pytest.approx(_first_capture_yaw_by_hand(), abs=0.3)
    vis = pts[seen]
    # the far face (x = -1.8) is hidden except its top edge; the bottom is never seen
    assert np.all((vis[:, 0] > -1.8 + 1e-9) | (vis[:, 2] >= 0.6 - 1e-9))
    assert not np.any(vis[:, 2] < 1e-9)
    # the top face is fully observed within one turn (all of it lies inside the envelope)
    top = np.isclose(pts[:, 2], 0.6)
    assert np.all(seen[top])
    # the fixed horizontal reference observes none of it
    still = hover_spin(HEIGHT, 0.0, 0.0)
    assert np.all(observed_mask(SCENE, still, LidarModel(tilt_deg=0.0), pts) < 0)
