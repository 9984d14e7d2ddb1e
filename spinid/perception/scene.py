"""Scenes of boxes over a ground plane, LiDAR ray casting, line of sight and the observed set.

Ray casting returns, for each ray, the first surface it meets (slab test against
axis-aligned boxes, plane test against the ground ``z = ground_z``). A LiDAR return exists
when that first surface lies within ``[r_min, R_l]``: a surface closer than ``r_min`` still
blocks the beam but gives no return. :func:`observed_mask` implements the membership test of
the observed set ``O_n`` of Sec. V-B for given points: range, vertical angle in the tilted
sensor frame and ``LOS_k(x) = 1`` verified by casting the ray from ``p_k`` towards ``x``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from spinid.model.lidar import LidarModel
from spinid.perception.trajectory import Trajectory

NO_HIT = -1      #: hit id of a ray that meets nothing within range
GROUND = 0       #: hit id of the ground plane; boxes are numbered from 1


@dataclass(frozen=True)
class Box:
    """Axis-aligned box ``lo <= x <= hi`` [m, world frame]."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    name: str = "box"

    def __post_init__(self) -> None:
        if not all(a < b for a, b in zip(self.lo, self.hi, strict=True)):
            raise ValueError(f"box {self.name}: lo must be below hi on every axis")

    @classmethod
    def cube_at_bearing(cls, size_m: float, distance_m: float, bearing_deg: float,
                        origin_xy: tuple[float, float] = (0.0, 0.0),
                        name: str = "obstacle") -> Box:
        """A cube resting on ``z = 0`` whose face nearest to ``origin_xy`` is ``distance_m``
        away along ``bearing_deg`` (world azimuth, CCW from +x), centred on that bearing.

        The box stays axis-aligned, so the bearing should be a multiple of 90 deg for the
        "near face" reading to be exact; other bearings place the cube centre at
        ``distance_m + size_m / 2`` along the bearing.
        """
        b = math.radians(bearing_deg)
        c = distance_m + 0.5 * size_m
        cx, cy = origin_xy[0] + c * math.cos(b), origin_xy[1] + c * math.sin(b)
        h = 0.5 * size_m
        return cls((cx - h, cy - h, 0.0), (cx + h, cy + h, size_m), name=name)

    def surface_points(self, spacing_m: float) -> np.ndarray:
        """Points on the six faces on a grid of about ``spacing_m`` ``(n, 3)``."""
        lo, hi = np.array(self.lo), np.array(self.hi)
        out = []
        for axis in range(3):
            u, v = [a for a in range(3) if a != axis]
            nu = max(2, int(math.ceil((hi[u] - lo[u]) / spacing_m)) + 1)
            nv = max(2, int(math.ceil((hi[v] - lo[v]) / spacing_m)) + 1)
            U, V = np.meshgrid(np.linspace(lo[u], hi[u], nu), np.linspace(lo[v], hi[v], nv))
            for level in (lo[axis], hi[axis]):
                pts = np.empty((U.size, 3))
                pts[:, u], pts[:, v], pts[:, axis] = U.ravel(), V.ravel(), level
                out.append(pts)
        return np.unique(np.vstack(out), axis=0)


@dataclass(frozen=True)
class Scene:
    """Boxes over an optional ground plane ``z = ground_z`` (``None``: no ground)."""

    boxes: tuple[Box, ...] = field(default_factory=tuple)
    ground_z: float | None = 0.0


def cast_rays(scene: Scene, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray,
                                                                                  np.ndarray]:
    """First surface along each ray.

    Parameters
    ----------
    origins : (n, 3) or (3,) array
        Ray origins [m, world].
    directions : (n, 3) array
        Unit ray directions (world).

    Returns
    -------
    distance : (n,) array
        Distance to the first surface [m] (``inf`` when none).
    hit_id : (n,) int array
        :data:`GROUND`, ``1 + box index``, or :data:`NO_HIT`.
    """
    d = np.asarray(directions, dtype=float)
    o = np.broadcast_to(np.asarray(origins, dtype=float), d.shape)
    dist = np.full(d.shape[0], np.inf)
    hit = np.full(d.shape[0], NO_HIT, dtype=int)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        if scene.ground_z is not None:
            t = (scene.ground_z - o[:, 2]) * inv[:, 2]
            ok = (t >= 0.0) & np.isfinite(t)
            dist = np.where(ok, t, dist)
            hit = np.where(ok, GROUND, hit)
        for i, box in enumerate(scene.boxes, start=1):
            t1 = (np.array(box.lo) - o) * inv
            t2 = (np.array(box.hi) - o) * inv
            # a ray parallel to a slab: inside it -> (-inf, inf), outside -> empty (nan)
            t1 = np.where(np.isnan(t1), -np.inf, t1)
            t2 = np.where(np.isnan(t2), np.inf, t2)
            t_near = np.max(np.minimum(t1, t2), axis=1)
            t_far = np.min(np.maximum(t1, t2), axis=1)
            t_entry = np.maximum(t_near, 0.0)
            ok = (t_near <= t_far) & (t_far >= 0.0) & (t_entry < dist)
            dist = np.where(ok, t_entry, dist)
            hit = np.where(ok, i, hit)
    return dist, hit


def scan(scene: Scene, trajectory: Trajectory, lidar: LidarModel, rays_sensor: np.ndarray):
    """Simulated returns along a trajectory: one sweep of ``rays_sensor`` per sample.

    Parameters
    ----------
    rays_sensor : (m, 3) array
        Unit ray directions in the sensor frame (e.g. :meth:`LidarModel.ray_grid`).

    Yields
    ------
    (k, points_w, hit_id) : int, (j, 3) array, (j,) int array
        For sample ``k``: the world-frame returns with ``r_min <= r <= R_l`` and what they hit.
    """
    R_ws = lidar.sensor_rotations(trajectory.rotations())
    for k, (p, R) in enumerate(zip(trajectory.position_w_m, R_ws, strict=True)):
        dirs = rays_sensor @ R.T
        dist, hit = cast_rays(scene, p, dirs)
        ok = (hit != NO_HIT) & (dist >= lidar.range_min_m) & (dist <= lidar.range_max_m)
        yield k, p + dirs[ok] * dist[ok, None], hit[ok]


def observed_mask(scene: Scene, trajectory: Trajectory, lidar: LidarModel, points_w: np.ndarray,
                  los_tolerance_m: float = 1e-6) -> np.ndarray:
    """First sample index at which each point enters the observed set ``O_n`` (Sec. V-B).

    A point ``x`` is observed at sample ``k`` when ``r_min <= |x - p_k| <= R_l``,
    ``theta_l <= theta_S,k(x) <= theta_u`` and the first surface along the ray from ``p_k``
    towards ``x`` is not closer than ``|x - p_k| - los_tolerance_m`` (line of sight).

    Returns
    -------
    (n,) int array
        First observing sample index, or -1 for points never observed.
    """
    x = np.asarray(points_w, dtype=float)
    first = np.full(x.shape[0], -1, dtype=int)
    R_ws = lidar.sensor_rotations(trajectory.rotations())
    sl, su = math.sin(math.radians(lidar.lower_deg)), math.sin(math.radians(lidar.upper_deg))
    for k, (p, R) in enumerate(zip(trajectory.position_w_m, R_ws, strict=True)):
        todo = np.flatnonzero(first < 0)
        if todo.size == 0:
            break
        rel = x[todo] - p
        r = np.linalg.norm(rel, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = rel / r[:, None]
        z = u @ R[:, 2]
        cand = (r >= lidar.range_min_m) & (r <= lidar.range_max_m) & (z >= sl) & (z <= su)
        if not cand.any():
            continue
        idx = todo[cand]
        dist, _ = cast_rays(scene, p, u[cand])
        visible = dist >= r[cand] - los_tolerance_m
        first[idx[visible]] = k
    return first
