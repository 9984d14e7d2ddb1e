"""Swept-FoV geometry: vertical envelope, covered solid angle and refresh (eq. 4, Sec. VII).

Closed forms (level body spinning about world z)
------------------------------------------------
With the sensor pitched down by ``beta`` (see :mod:`spinid.model.lidar`), a body
direction at elevation ``e`` and body azimuth ``a`` has sensor vertical angle
``sin theta_S = sin(beta) cos(e) cos(a) + cos(beta) sin(e)``. It is seen when
``sin theta_l <= sin theta_S <= sin theta_u``, i.e. when ``cos a`` lies in
``[c_lo(e), c_hi(e)]`` with ``c = (sin theta - cos(beta) sin e) / (sin(beta) cos e)``: two
arcs ``a0(e) <= |a| <= a1(e)`` (``a0 = acos c_hi``, ``a1 = acos c_lo``). A yaw sweep of
``psi`` widens each arc by ``psi`` into the gap that follows it (front gap ``2 a0``, rear gap
``2 (pi - a1)``), so the covered azimuth length at elevation ``e`` is

    ``L(e, psi) = 2 (a1 - a0) + min(psi, 2 a0) + min(psi, 2 pi - 2 a1)``

and the covered solid angle is ``Omega(psi) = integral of L(e, psi) cos(e) de``, evaluated by
Gauss-Legendre quadrature in ``sin e`` between the elevations where ``L`` has kinks (the
critical elevations ``theta_l -+ beta``, ``theta_u -+ beta`` and those where a widened arc
closes its gap). After one full turn (``psi = 2 pi``) every
elevation in ``[theta_l - beta, theta_u + beta]`` (clipped to +-90 deg) is covered at every
azimuth, so the envelope is ``FoV_native + 2 beta`` (eq. 4: 109 deg for the Mid-360 at
25 deg) and

    ``Omega_eff = 2 pi (sin(min(theta_u + beta, 90)) - sin(max(theta_l - beta, -90)))``

exactly; ``S_FoV = Omega_eff / (4 pi)`` (Sec. VII). With ``psi = 0`` the integral returns the
native solid angle ``2 pi (sin theta_u - sin theta_l)`` for any tilt (a rotation preserves
solid angle): a fixed mount, tilted or not, never sees more than that.

Numerical check
---------------
:class:`DirectionGrid` is an equal-area grid (uniform in ``sin e`` and azimuth). For any
attitude history (a flown or simulated trajectory, body tilting included) the union of the
instantaneous fields of view is accumulated cell by cell; for a level spinning hover it
agrees with the closed forms to the grid resolution (tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from spinid.model.lidar import LidarModel, envelope_deg
from spinid.perception.trajectory import Trajectory

FULL_SPHERE_SR = 4.0 * math.pi


# ----------------------------------------------------------------- closed forms (level hover)


def omni_band_deg(lidar: LidarModel, spinning: bool) -> tuple[float, float] | None:
    """Elevation band [deg] seen at *every* azimuth: after one turn when spinning, at one
    instant otherwise. ``None`` when no elevation is seen all around."""
    if spinning:
        return envelope_deg(lidar)
    b = abs(lidar.tilt_deg)
    lo, hi = lidar.lower_deg + b, lidar.upper_deg - b
    return (lo, hi) if lo <= hi else None


def native_solid_angle_sr(lidar: LidarModel) -> float:
    """Instantaneous solid angle ``2 pi (sin theta_u - sin theta_l)`` [sr] (any tilt)."""
    return 2.0 * math.pi * (math.sin(math.radians(lidar.upper_deg))
                            - math.sin(math.radians(lidar.lower_deg)))


def swept_solid_angle_sr(lidar: LidarModel) -> float:
    """``Omega_eff`` after one full rotation [sr], closed form (module docstring)."""
    lo, hi = envelope_deg(lidar)
    return 2.0 * math.pi * (math.sin(math.radians(hi)) - math.sin(math.radians(lo)))


def covered_azimuth_rad(lidar: LidarModel, elevation_rad: np.ndarray,
                        yaw_swept_rad: float) -> np.ndarray:
    """Covered azimuth length ``L(e, psi)`` [rad] at world elevation(s) ``e`` after a yaw
    sweep ``psi`` of a level body (module docstring). ``psi >= 2 pi`` is a full turn."""
    e = np.asarray(elevation_rad, dtype=float)
    psi = min(max(float(yaw_swept_rad), 0.0), 2.0 * math.pi)
    sl, su = math.sin(math.radians(lidar.lower_deg)), math.sin(math.radians(lidar.upper_deg))
    beta = math.radians(abs(lidar.tilt_deg))
    sb, cb = math.sin(beta), math.cos(beta)
    se, ce = np.sin(e), np.cos(e)
    if sb < 1e-12:  # horizontal mount: all azimuths or none
        return np.where((se >= sl) & (se <= su), 2.0 * math.pi, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        c_lo = (sl - cb * se) / (sb * ce)
        c_hi = (su - cb * se) / (sb * ce)
    # at the poles (cos e = 0) every azimuth is the same direction
    pole = ce < 1e-12
    c_lo = np.where(pole, np.where(cb * se >= sl, -np.inf, np.inf), c_lo)
    c_hi = np.where(pole, np.where(cb * se <= su, np.inf, -np.inf), c_hi)
    empty = (c_lo > 1.0) | (c_hi < -1.0)
    a0 = np.arccos(np.clip(c_hi, -1.0, 1.0))
    a1 = np.arccos(np.clip(c_lo, -1.0, 1.0))
    length = 2.0 * (a1 - a0) + np.minimum(psi, 2.0 * a0) + np.minimum(psi, 2.0 * math.pi - 2.0 * a1)
    return np.where(empty | (a1 < a0), 0.0, np.minimum(length, 2.0 * math.pi))


def _break_sines(lidar: LidarModel, psi: float) -> np.ndarray:
    """``sin e`` of every elevation where ``L(e, psi)`` has a kink or a square-root end:
    ``c_lo(e)`` or ``c_hi(e)`` equal to +-1 (arc ends) or to +-cos(psi / 2) (a widened arc
    closing its gap). Each solves ``cos(beta) sin e + k sin(beta) cos e = sin theta``."""
    beta = math.radians(abs(lidar.tilt_deg))
    cb, sb = math.cos(beta), math.sin(beta)
    out = [-1.0, 1.0]
    for th in (lidar.lower_deg, lidar.upper_deg):
        st = math.sin(math.radians(th))
        for k in (1.0, -1.0, math.cos(psi / 2.0), -math.cos(psi / 2.0)):
            r = math.hypot(cb, k * sb)
            if abs(st) > r:
                continue
            phi = math.atan2(k * sb, cb)
            base = math.asin(st / r)
            for e in (base - phi, math.pi - base - phi):
                e = (e + math.pi) % (2.0 * math.pi) - math.pi
                if -0.5 * math.pi < e < 0.5 * math.pi:
                    out.append(math.sin(e))
    return np.unique(out)


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(48)


def solid_angle_after_sweep_sr(lidar: LidarModel, yaw_swept_rad: float) -> float:
    """Solid angle [sr] covered by a level body after turning ``yaw_swept_rad`` about world z.

    ``Omega(0)`` is the native solid angle; ``Omega(2 pi)`` is ``Omega_eff``. Gauss-Legendre
    quadrature in ``sin e`` on each smooth piece between the break points.
    """
    psi = min(max(float(yaw_swept_rad), 0.0), 2.0 * math.pi)
    knots = _break_sines(lidar, psi)
    a, b = knots[:-1, None], knots[1:, None]
    s = 0.5 * (b - a) * _GL_NODES + 0.5 * (a + b)
    L = covered_azimuth_rad(lidar, np.arcsin(np.clip(s, -1.0, 1.0)), psi)
    return float(np.sum(0.5 * (b - a) * (L @ _GL_WEIGHTS[:, None])))


def yaw_to_reach_rad(lidar: LidarModel, solid_angle_sr: float) -> float:
    """Yaw sweep [rad] after which a level body has seen ``solid_angle_sr``: 0 if the
    instantaneous FoV already covers it, ``inf`` if even a full turn does not."""
    if native_solid_angle_sr(lidar) >= solid_angle_sr:
        return 0.0
    full = swept_solid_angle_sr(lidar)
    if full < solid_angle_sr - 1e-12:
        return math.inf
    if full <= solid_angle_sr:
        return 2.0 * math.pi
    return brentq(lambda p: solid_angle_after_sweep_sr(lidar, p) - solid_angle_sr,
                  0.0, 2.0 * math.pi, xtol=1e-9)


def time_to_fraction_s(lidar: LidarModel, spin_rate_radps: float, fraction: float) -> float:
    """Time [s] after which a level body spinning at ``spin_rate_radps`` has seen
    ``fraction`` of the full sphere; 0 if the instantaneous FoV already covers it and
    ``inf`` if it never will (beyond ``S_FoV``, or not spinning)."""
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"fraction must lie in [0, 1] (got {fraction})")
    psi = yaw_to_reach_rad(lidar, fraction * FULL_SPHERE_SR)
    if psi == 0.0:
        return 0.0
    return math.inf if spin_rate_radps == 0.0 else psi / abs(spin_rate_radps)


# ---------------------------------------------------------------------- numerical (any motion)


@dataclass(frozen=True)
class DirectionGrid:
    """Equal-area direction grid: ``n_el`` bands uniform in ``sin e`` times ``n_az`` azimuths.

    Every cell has solid angle ``4 pi / (n_el n_az)``.
    """

    n_el: int = 360
    n_az: int = 720

    @property
    def cell_sr(self) -> float:
        """Solid angle of one cell [sr]."""
        return FULL_SPHERE_SR / (self.n_el * self.n_az)

    def elevations_rad(self) -> np.ndarray:
        """Band-centre elevations ``(n_el,)`` [rad]."""
        s = -1.0 + (np.arange(self.n_el) + 0.5) * (2.0 / self.n_el)
        return np.arcsin(s)

    def directions(self) -> np.ndarray:
        """Cell-centre unit vectors ``(n_el, n_az, 3)`` (world frame)."""
        e = self.elevations_rad()
        a = (np.arange(self.n_az) + 0.5) * (2.0 * math.pi / self.n_az)
        E, A = np.meshgrid(e, a, indexing="ij")
        return np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=-1)


@dataclass(frozen=True)
class SweptCoverage:
    """Directions seen along a trajectory (cell mask) and the covered fraction over time.

    Attributes
    ----------
    grid : DirectionGrid
    seen : (n_el, n_az) bool array
        Cells inside the FoV at least once.
    t_s : (k,) array
        Sample times of the (densified) trajectory.
    fraction : (k,) array
        Fraction of the full sphere seen up to each sample (non-decreasing).
    """

    grid: DirectionGrid
    seen: np.ndarray
    t_s: np.ndarray
    fraction: np.ndarray

    @property
    def solid_angle_sr(self) -> float:
        """Total solid angle seen [sr]."""
        return float(self.seen.sum()) * self.grid.cell_sr

    def envelope_deg(self) -> tuple[float, float] | None:
        """Lowest / highest band-centre elevation seen at some azimuth [deg]."""
        rows = np.flatnonzero(self.seen.any(axis=1))
        if rows.size == 0:
            return None
        e = np.degrees(self.grid.elevations_rad())
        return float(e[rows[0]]), float(e[rows[-1]])

    def time_to_fraction_s(self, fraction: float) -> float:
        """First time [s] (from the trajectory start) the seen fraction reaches ``fraction``;
        ``inf`` if it never does."""
        hit = np.flatnonzero(self.fraction >= fraction - 1e-12)
        return float(self.t_s[hit[0]] - self.t_s[0]) if hit.size else math.inf


def swept_coverage(trajectory: Trajectory, lidar: LidarModel,
                   grid: DirectionGrid = DirectionGrid(),
                   max_rotation_step_rad: float | None = None) -> SweptCoverage:
    """Accumulate the instantaneous FoV over a trajectory on a direction grid.

    A world direction ``u`` is inside the FoV at sample ``k`` when the sensor-frame vector
    ``R_BS^T R_k^T u`` has vertical angle in ``[theta_l, theta_u]`` (Sec. V-B); range and
    line of sight do not restrict *directions* and are handled by the scene functions. The
    trajectory is first densified so attitudes step by at most one grid cell in azimuth.
    """
    step = (2.0 * math.pi / grid.n_az) if max_rotation_step_rad is None else max_rotation_step_rad
    traj = trajectory.densified(step)
    R_ws = lidar.sensor_rotations(traj.rotations())
    dirs = grid.directions().reshape(-1, 3)
    sl, su = math.sin(math.radians(lidar.lower_deg)), math.sin(math.radians(lidar.upper_deg))
    seen = np.zeros(dirs.shape[0], dtype=bool)
    counts = np.empty(R_ws.shape[0])
    for k, R in enumerate(R_ws):
        z = dirs @ R[:, 2]  # e3 . (R_WS^T u) = (R_WS e3) . u
        seen |= (z >= sl) & (z <= su)
        counts[k] = seen.sum()
    return SweptCoverage(grid=grid, seen=seen.reshape(grid.n_el, grid.n_az), t_s=traj.t_s,
                         fraction=counts / dirs.shape[0])
