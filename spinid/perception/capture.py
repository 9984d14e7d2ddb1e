"""Obstacle capture by the three mounts of Sec. VI-A: spinning tilted, fixed horizontal,
fixed tilted.

All vehicles hover level at the same height; the spinning one turns about world z at
``Omega_z``. Each mount's LiDAR is simulated by ray casting (:func:`scene.scan`) over one
rotation of the spinning vehicle; an obstacle is *captured* by a mount when at least one
return lands on it, and the first such sample gives the capture time.

The depression an obstacle requires is derived from the geometry in the vertical plane
through the sensor and the obstacle centre (:func:`bearing_plane_depression_deg`): for the
paper's 0.6 m cube whose near face is 1.2 m away, seen from 1.2 m height, the section is the
rectangle ``[1.2, 1.8] x [0, 0.6]`` m and the least-depressed point is the *far top edge*:
``atan((1.2 - 0.6) / 1.8) = 18.43 deg``. Rays raised less than that pass over the cube.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from spinid.errors import SpinidError
from spinid.limits import check_count, check_memory
from spinid.model.airframe import Airframe
from spinid.model.lidar import LidarModel
from spinid.perception.scene import Box, Scene, scan
from spinid.perception.trajectory import hover_spin

#: finest ray/yaw step of the obstacle scan [deg]: 0.25 deg is ~340k rays at each of ~1440
#: headings per turn (minutes of ray casting); finer grids add time, not information
MIN_STEP_DEG = 0.25
_BYTES_PER_RAY = 256   #: ray, rotated ray, distances and hit ids of one sweep, with slack


@dataclass(frozen=True)
class Mount:
    """A LiDAR mount on a vehicle turning at ``spin_rate_radps`` about world z (0: fixed)."""

    name: str
    lidar: LidarModel
    spin_rate_radps: float

    @property
    def spinning(self) -> bool:
        """Whether the vehicle turns."""
        return self.spin_rate_radps != 0.0


def reference_mounts(airframe: Airframe, spin_rate_radps: float) -> tuple[Mount, Mount, Mount]:
    """The paper's comparison (Sec. VI-A): the airframe's tilted LiDAR spinning at
    ``spin_rate_radps``; the same sensor horizontal on a fixed-heading vehicle; the same
    sensor tilted by ``beta`` on a fixed-heading vehicle."""
    tilted = airframe.lidar
    return (Mount("spinning tilted", tilted, float(spin_rate_radps)),
            Mount("fixed horizontal", airframe.lidar.with_tilt(0.0), 0.0),
            Mount("fixed tilted", tilted, 0.0))


@dataclass(frozen=True)
class Depression:
    """Depression angles [deg] of an obstacle's section by the vertical bearing plane."""

    min_deg: float
    max_deg: float
    min_point_w_m: tuple[float, float, float]
    bearing_deg: float


def bearing_plane_depression_deg(box: Box, sensor_w_m: np.ndarray) -> Depression:
    """Least and greatest depression (below horizontal, deg) of the box's section by the
    vertical half-plane from the sensor through the box centre.

    The section is a convex polygon whose vertices are where the plane cuts the box edges;
    the extremes of the depression lie at those vertices.
    """
    p = np.asarray(sensor_w_m, dtype=float)
    lo, hi = np.array(box.lo), np.array(box.hi)
    centre = 0.5 * (lo + hi)
    b = centre[:2] - p[:2]
    if np.linalg.norm(b) < 1e-12:
        raise ValueError("sensor is above the obstacle centre: no bearing plane")
    b = b / np.linalg.norm(b)
    n = np.array([-b[1], b[0], 0.0])
    corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
    pts = []
    for i, j in itertools.combinations(range(8), 2):
        A, B = corners[i], corners[j]
        if np.count_nonzero(A != B) != 1:
            continue  # not an edge
        sa, sb = n @ (A - p), n @ (B - p)
        if sa == 0.0:
            pts.append(A)
        if sb == 0.0:
            pts.append(B)
        if sa * sb < 0.0:
            pts.append(A + sa / (sa - sb) * (B - A))
    sec = np.array([x for x in pts if b @ (x[:2] - p[:2]) > 0.0])
    horiz = sec[:, :2] @ b - p[:2] @ b
    dep = np.degrees(np.arctan2(p[2] - sec[:, 2], horiz))
    k = int(np.argmin(dep))
    return Depression(float(dep.min()), float(dep.max()), tuple(map(float, sec[k])),
                      float(np.degrees(np.arctan2(b[1], b[0]))))


@dataclass(frozen=True)
class Capture:
    """What one mount saw of one obstacle during the scan."""

    mount: str
    obstacle: str
    captured: bool
    first_time_s: float | None
    first_yaw_deg: float | None
    n_returns: int
    min_depression_deg: float | None   #: lowest-looking return on the obstacle, deg below horizon


def capture_obstacles(mount: Mount, scene: Scene, hover_height_m: float, duration_s: float, *,
                      ray_step_deg: float = 1.0, yaw_step_deg: float = 1.0,
                      yaw0_rad: float = 0.0) -> list[Capture]:
    """Scan ``scene`` from a level hover at ``hover_height_m`` above the origin for
    ``duration_s`` and report, per box, whether and when the mount's LiDAR first returned on it.

    The heading starts at ``yaw0_rad``; a fixed mount is scanned once (nothing changes).
    """
    check_count(ray_step_deg, "--ray-step [deg]", MIN_STEP_DEG, 30.0)
    check_count(yaw_step_deg, "yaw step [deg]", MIN_STEP_DEG, 30.0)
    n_rays = (mount.lidar.native_vfov_deg / ray_step_deg + 2) * (360.0 / ray_step_deg + 1)
    check_memory(n_rays * _BYTES_PER_RAY, f"an obstacle scan at --ray-step {ray_step_deg:g} deg "
                 f"({n_rays:.3g} rays)", "a larger --ray-step")
    rays = mount.lidar.ray_grid(ray_step_deg, ray_step_deg)
    traj = hover_spin(hover_height_m, mount.spin_rate_radps,
                      duration_s if mount.spinning else 0.0,
                      max_yaw_step_rad=math.radians(yaw_step_deg), yaw0_rad=yaw0_rad)
    yaw = np.degrees(traj.yaw_swept_rad())
    n_box = len(scene.boxes)
    first = [None] * n_box
    count = np.zeros(n_box, dtype=int)
    min_dep = np.full(n_box, np.inf)
    p = traj.position_w_m[0]
    for k, pts, hit in scan(scene, traj, mount.lidar, rays):
        for i in range(n_box):
            on = hit == i + 1
            if on.any():
                if first[i] is None:
                    first[i] = k
                count[i] += int(on.sum())
                rel = pts[on] - p
                dep = np.degrees(np.arctan2(-rel[:, 2], np.linalg.norm(rel[:, :2], axis=1)))
                min_dep[i] = min(min_dep[i], float(dep.min()))
    return [Capture(mount=mount.name, obstacle=box.name, captured=first[i] is not None,
                    first_time_s=None if first[i] is None else float(traj.t_s[first[i]]),
                    first_yaw_deg=None if first[i] is None else float(yaw[first[i]]),
                    n_returns=int(count[i]),
                    min_depression_deg=None if first[i] is None else float(min_dep[i]))
            for i, box in enumerate(scene.boxes)]


#: the obstacle of Sec. VI-A: 0.6 m cube, near face 1.2 m away, straight behind the start heading
PAPER_OBSTACLE = {"size": 0.6, "distance": 1.2, "bearing": 180.0}


def parse_obstacle(spec: str, index: int = 1) -> Box:
    """A cube on the ground from ``"size=S,distance=D,bearing=B[,name=N]"`` (metres, deg;
    bearing in the world frame from the vehicle's initial heading, CCW), or ``"paper"`` for
    the Sec. VI-A cube. Missing keys take the paper's values."""
    values: dict[str, float] = dict(PAPER_OBSTACLE)
    name = f"obstacle {index}"
    if spec.strip().lower() != "paper":
        for part in filter(None, (p.strip() for p in spec.split(","))):
            key, sep, raw = part.partition("=")
            key = key.strip().lower()
            if not sep or key not in (*PAPER_OBSTACLE, "name"):
                raise SpinidError(f"--obstacle {spec!r}: expected key=value pairs of size, "
                                  "distance, bearing, name (or 'paper')")
            if key == "name":
                name = raw.strip()
                continue
            try:
                values[key] = float(raw)
            except ValueError:
                raise SpinidError(f"--obstacle {spec!r}: {key} must be a number") from None
    if not (values["size"] > 0 and values["distance"] > 0) or not all(
            map(math.isfinite, values.values())):
        raise SpinidError(f"--obstacle {spec!r}: size and distance must be finite and > 0")
    return Box.cube_at_bearing(values["size"], values["distance"], values["bearing"], name=name)
