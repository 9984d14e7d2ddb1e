"""Relative inspection coverage of Sec. VI-E: C_3D, C_3m and time-normalised rates.

Definitions (paper, Sec. VI-E), for runs ``r`` with point clouds and trajectories:

* voxelise every run's cloud at ``voxel_m`` (0.1 m): voxel ``floor(x / voxel_m)`` per axis;
* reference set ``V_ref`` = union of the runs' voxel sets;
* ``C_3D(r) = |V_r| / |V_ref| x 100 %``;
* projected reference map ``C_ref`` = the xy cells of ``V_ref`` (voxel index with z dropped);
  ``d(c)`` = horizontal distance from the centre of cell ``c`` to run ``r``'s trajectory
  (the xy polyline through its samples, distance to segments, not only to samples);
  ``C_3m(r) = |{c in C_ref : d(c) <= radius_m}| / |C_ref| x 100 %`` — as printed in the
  paper, the share of the *reference* map that lies within 3 m of the run's path;
* rates: each coverage divided by the run's duration [%/s] (the paper's 0.57 %/s is
  61.4 % / 108.7 s).

These are relative figures: they compare runs against their shared reference, not against
the complete environment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from spinid.errors import LogError

_BITS = 21
_BIAS = 1 << (_BITS - 1)
_MASK = (1 << _BITS) - 1


def voxel_keys(points_w: np.ndarray, voxel_m: float, source: str = "<points>") -> np.ndarray:
    """Sorted unique int64 keys of the voxels ``floor(x / voxel_m)`` holding the points.

    A key packs the three voxel indices in 21 bits each (+-1 048 576 voxels per axis, i.e.
    +-104 km at 0.1 m).
    """
    if not voxel_m > 0 or not math.isfinite(voxel_m):
        raise ValueError(f"voxel size must be > 0 (got {voxel_m})")
    idx = np.floor(np.asarray(points_w, dtype=float) / voxel_m)
    if idx.size and (idx.min() < -_BIAS or idx.max() >= _BIAS):
        raise LogError(f"{source}: points lie beyond +-{_BIAS * voxel_m:g} m of the origin")
    ijk = idx.astype(np.int64) + _BIAS
    return np.unique((ijk[:, 0] << (2 * _BITS)) | (ijk[:, 1] << _BITS) | ijk[:, 2])


def keys_to_indices(keys: np.ndarray) -> np.ndarray:
    """Voxel indices ``(n, 3)`` of packed keys (inverse of :func:`voxel_keys`)."""
    k = np.asarray(keys, dtype=np.int64)
    return np.column_stack([(k >> (2 * _BITS)) & _MASK, (k >> _BITS) & _MASK, k & _MASK]) - _BIAS


def projected_cells(keys: np.ndarray) -> np.ndarray:
    """Unique xy cell indices ``(m, 2)`` of voxel keys (the projected map)."""
    return np.unique(keys_to_indices(keys)[:, :2], axis=0)


def within_distance_of_path(points_xy: np.ndarray, path_xy: np.ndarray,
                            radius_m: float) -> np.ndarray:
    """Whether each point is within ``radius_m`` of the polyline ``path_xy`` (exact).

    Points within ``radius_m`` of a vertex are in; points farther than ``radius_m`` plus half
    the longest segment from every vertex are out; the rest are resolved against the
    segments that can reach them.
    """
    pts = np.asarray(points_xy, dtype=float)
    path = np.asarray(path_xy, dtype=float)
    if path.shape[0] == 0:
        return np.zeros(pts.shape[0], dtype=bool)
    path = _subdivide(path, max(radius_m / 8.0, 1e-3))
    tree = cKDTree(path)
    d_vertex, _ = tree.query(pts)
    inside = d_vertex <= radius_m
    if path.shape[0] < 2:
        return inside
    seg_a, seg_b = path[:-1], path[1:]
    half_len = 0.5 * np.linalg.norm(seg_b - seg_a, axis=1).max()
    unsure = np.flatnonzero(~inside & (d_vertex <= radius_m + half_len))
    if unsure.size == 0:
        return inside
    # a segment within radius of a point has a vertex within radius + its length of it
    reach = radius_m + 2.0 * half_len
    for i, verts in zip(unsure, tree.query_ball_point(pts[unsure], reach), strict=True):
        segs = np.unique(np.clip(np.concatenate([np.asarray(verts) - 1, verts]), 0,
                                 seg_a.shape[0] - 1))
        a, b = seg_a[segs], seg_b[segs]
        ab = b - a
        denom = np.einsum("ij,ij->i", ab, ab)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.clip(np.einsum("ij,ij->i", pts[i] - a, ab) / denom, 0.0, 1.0)
        u = np.where(denom > 0, u, 0.0)
        d = np.linalg.norm(a + u[:, None] * ab - pts[i], axis=1)
        inside[i] = bool(np.any(d <= radius_m))
    return inside


def _subdivide(path: np.ndarray, max_len: float) -> np.ndarray:
    """The same polyline with segments no longer than ``max_len`` (narrows the unsure band
    of :func:`within_distance_of_path` without changing the answer)."""
    if path.shape[0] < 2:
        return path
    seg = np.diff(path, axis=0)
    pieces = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / max_len)).astype(int)
    idx = np.repeat(np.arange(seg.shape[0]), pieces)
    u = (np.arange(idx.size) - np.repeat(np.cumsum(pieces) - pieces, pieces)) / pieces[idx]
    return np.vstack([path[idx] + u[:, None] * seg[idx], path[-1]])


@dataclass(frozen=True)
class Run:
    """One inspection run: its voxel set, its xy path and its duration (both optional)."""

    name: str
    voxels: np.ndarray
    path_xy_m: np.ndarray | None = None
    duration_s: float | None = None


@dataclass(frozen=True)
class RunCoverage:
    """Coverage figures of one run against the shared reference."""

    name: str
    n_voxels: int
    c3d_pct: float
    c3m_pct: float | None
    duration_s: float | None
    c3d_rate_pct_per_s: float | None
    c3m_rate_pct_per_s: float | None


@dataclass(frozen=True)
class CoverageReport:
    """Figures of all runs plus the reference sizes."""

    voxel_m: float
    radius_m: float
    n_ref_voxels: int
    n_ref_cells: int
    runs: tuple[RunCoverage, ...]


def coverage_metrics(runs: list[Run], voxel_m: float = 0.1,
                     radius_m: float = 3.0) -> CoverageReport:
    """``C_3D``, ``C_3m`` and their rates for each run against the union reference."""
    if not runs:
        raise LogError("coverage needs at least one run")
    ref = np.unique(np.concatenate([r.voxels for r in runs]))
    if ref.size == 0:
        raise LogError("coverage: the runs hold no voxels")
    cells = projected_cells(ref)
    centres = (cells + 0.5) * voxel_m
    rows = []
    for r in runs:
        c3d = 100.0 * np.intersect1d(r.voxels, ref, assume_unique=True).size / ref.size
        c3m = None
        if r.path_xy_m is not None:
            c3m = 100.0 * float(within_distance_of_path(centres, r.path_xy_m, radius_m).mean())
        dur = r.duration_s if r.duration_s is not None and r.duration_s > 0 else None
        rows.append(RunCoverage(
            name=r.name, n_voxels=int(r.voxels.size), c3d_pct=float(c3d), c3m_pct=c3m,
            duration_s=dur,
            c3d_rate_pct_per_s=None if dur is None else float(c3d) / dur,
            c3m_rate_pct_per_s=None if dur is None or c3m is None else c3m / dur))
    return CoverageReport(voxel_m=voxel_m, radius_m=radius_m, n_ref_voxels=int(ref.size),
                          n_ref_cells=int(cells.shape[0]), runs=tuple(rows))
