"""Swept-FoV perception analysis and inspection coverage (paper Secs. III-B, V-B, VI-A, VI-E,
VII).

* :mod:`~spinid.model.lidar` — the tilted LiDAR (native bounds, range, mount; eq. 4).
* :mod:`~spinid.perception.fov` — swept envelope (eq. 4), ``Omega_eff``, ``S_FoV``, refresh.
* :mod:`~spinid.perception.scene` — ray casting, line of sight, the observed set.
* :mod:`~spinid.perception.capture` — the rear-obstacle experiment for the three mounts.
* :mod:`~spinid.perception.clouds` — PLY / PCD / PointCloud2 readers.
* :mod:`~spinid.perception.coverage` — voxel coverage ``C_3D``, ``C_3m`` and rates.
"""

from spinid.model.lidar import LidarModel, swept_vfov_deg
from spinid.perception.capture import (
    Capture,
    Mount,
    bearing_plane_depression_deg,
    capture_obstacles,
    reference_mounts,
)
from spinid.perception.clouds import load_run, read_bag_clouds, read_pcd, read_ply
from spinid.perception.coverage import Run, coverage_metrics, voxel_keys
from spinid.perception.fov import (
    DirectionGrid,
    swept_coverage,
    swept_solid_angle_sr,
    time_to_fraction_s,
)
from spinid.perception.metrics import perception_metrics
from spinid.perception.scene import Box, Scene, cast_rays, observed_mask, scan
from spinid.perception.trajectory import Trajectory, hover_spin, read_trajectory

__all__ = [
    "Box", "Capture", "DirectionGrid", "LidarModel", "Mount", "Run", "Scene", "Trajectory",
    "bearing_plane_depression_deg", "capture_obstacles", "cast_rays", "coverage_metrics",
    "hover_spin", "load_run", "observed_mask", "perception_metrics", "read_bag_clouds",
    "read_pcd", "read_ply", "read_trajectory", "reference_mounts", "scan", "swept_coverage",
    "swept_solid_angle_sr", "swept_vfov_deg", "time_to_fraction_s", "voxel_keys",
]
