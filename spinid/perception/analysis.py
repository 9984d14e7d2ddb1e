"""What ``spinid fov`` computes: per-mount swept-FoV figures, obstacle capture and, for a
flown or simulated trajectory, the directions actually swept.

Spin rate: given by the user, else predicted for the airframe by the calibrated yaw-damping
law of :mod:`spinid.model.yaw_damping` at the residual torque of eq. (3).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from spinid.errors import LogError
from spinid.jsonsafe import json_safe
from spinid.model.airframe import Airframe
from spinid.model.allocation import residual_yaw_torque
from spinid.model.lidar import LidarModel, envelope_deg, swept_vfov_deg
from spinid.perception import fov
from spinid.perception.capture import (
    Capture,
    Depression,
    Mount,
    bearing_plane_depression_deg,
    capture_obstacles,
    reference_mounts,
)
from spinid.perception.scene import Box, Scene
from spinid.perception.trajectory import Trajectory

#: 1-deg-class equal-area grid for trajectory windows (65 k cells)
TRAJECTORY_GRID = fov.DirectionGrid(180, 360)


def predicted_spin_rate_radps(airframe: Airframe) -> float:
    """Steady hover spin rate [rad/s] of the calibrated yaw-damping law at eq. (3)'s torque."""
    from spinid.model.yaw_damping import calibrated_yaw_law

    return float(calibrated_yaw_law().law.steady_rate(residual_yaw_torque(airframe)))


@dataclass(frozen=True)
class MountFigures:
    """Swept-FoV figures of one mount on a level hover (closed forms of :mod:`fov`)."""

    name: str
    tilt_deg: float
    spin_rate_radps: float
    lowest_deg: float                       #: deepest look-down at any azimuth
    highest_deg: float                      #: highest look-up at any azimuth
    omni_band_deg: tuple[float, float] | None   #: elevations seen all around (after a turn)
    swept_vfov_deg: float                   #: vertical FoV at one azimuth over a turn
    omega_eff_sr: float
    s_fov: float
    refresh_period_s: float
    time_to_fraction_s: dict[str, float]


def mount_figures(mount: Mount, fractions: tuple[float, ...]) -> MountFigures:
    """Closed-form figures of ``mount`` (spinning or fixed) and its times to ``fractions``."""
    li, w = mount.lidar, mount.spin_rate_radps
    lo, hi = envelope_deg(li)
    omega = fov.swept_solid_angle_sr(li) if mount.spinning else fov.native_solid_angle_sr(li)
    return MountFigures(
        name=mount.name, tilt_deg=li.tilt_deg, spin_rate_radps=w, lowest_deg=lo,
        highest_deg=hi, omni_band_deg=fov.omni_band_deg(li, mount.spinning),
        swept_vfov_deg=swept_vfov_deg(li, mount.spinning),
        omega_eff_sr=omega, s_fov=omega / fov.FULL_SPHERE_SR,
        refresh_period_s=2.0 * math.pi / abs(w) if mount.spinning else math.inf,
        time_to_fraction_s={f"{f:g}": fov.time_to_fraction_s(li, w, f) for f in fractions})


@dataclass(frozen=True)
class ObstacleFigures:
    """An obstacle, the depression it requires and what each mount made of it."""

    box: Box
    depression: Depression
    sector_deg: dict[str, float]            #: mount -> azimuth width seeing that depression
    captures: list[Capture]


@dataclass(frozen=True)
class TrajectoryFigures:
    """Directions swept along a trajectory window (direction grid, body tilt included)."""

    source: str
    start_s: float
    duration_s: float
    mean_yaw_rate_radps: float
    turns: float
    envelope_deg: tuple[float, float] | None
    omega_sr: float
    s_fov: float
    first_turn_s: float | None              #: time to turn 2 pi (None if it never does)
    omega_first_turn_sr: float | None
    time_to_fraction_s: dict[str, float]


@dataclass(frozen=True)
class FovAnalysis:
    """Everything ``spinid fov`` reports."""

    airframe: str
    spin_rate_radps: float
    spin_rate_source: str
    hover_height_m: float
    mounts: list[MountFigures]
    obstacles: list[ObstacleFigures] = field(default_factory=list)
    trajectory: TrajectoryFigures | None = None

    def to_dict(self) -> dict:
        """JSON-ready dict (infinities become ``None``)."""
        return json_safe(asdict(self))


def trajectory_figures(traj: Trajectory, lidar: LidarModel, fractions: tuple[float, ...], *,
                       start_s: float = 0.0, turns: float = 2.0,
                       grid: fov.DirectionGrid = TRAJECTORY_GRID) -> TrajectoryFigures:
    """Swept-FoV figures along ``traj`` from ``start_s`` for ``turns`` rotations (or to the
    end), numerically on ``grid``."""
    t = traj.t_s - traj.t_s[0]
    yaw = traj.yaw_swept_rad()
    i0 = int(np.searchsorted(t, start_s))
    if i0 >= t.size - 1:
        raise LogError(f"{traj.source}: --start {start_s:g} s is beyond the trajectory "
                       f"({t[-1]:.3g} s)")
    turned = np.abs(yaw[i0:] - yaw[i0])
    i1 = i0 + int(np.searchsorted(turned, turns * 2.0 * math.pi))
    i1 = min(max(i1, i0 + 1), t.size - 1)
    win = Trajectory(t[i0:i1 + 1], traj.position_w_m[i0:i1 + 1], traj.quat_wb[i0:i1 + 1],
                     source=traj.source)
    cov = fov.swept_coverage(win, lidar, grid)
    dur = win.duration_s
    swept = win.yaw_swept_rad()
    k_turn = np.flatnonzero(np.abs(swept) >= 2.0 * math.pi)
    first_turn = float(win.t_s[k_turn[0]] - win.t_s[0]) if k_turn.size else None
    omega_turn = None
    if first_turn is not None:
        n = int(np.searchsorted(cov.t_s - cov.t_s[0], first_turn - 1e-12))
        omega_turn = float(cov.fraction[min(n, cov.fraction.size - 1)]) * fov.FULL_SPHERE_SR
    return TrajectoryFigures(
        source=traj.source, start_s=float(t[i0]), duration_s=dur,
        mean_yaw_rate_radps=float(swept[-1] / dur) if dur > 0 else 0.0,
        turns=float(abs(swept[-1]) / (2.0 * math.pi)), envelope_deg=cov.envelope_deg(),
        omega_sr=cov.solid_angle_sr, s_fov=cov.solid_angle_sr / fov.FULL_SPHERE_SR,
        first_turn_s=first_turn, omega_first_turn_sr=omega_turn,
        time_to_fraction_s={f"{f:g}": cov.time_to_fraction_s(f) for f in fractions})


def fov_analysis(airframe: Airframe, spin_rate_radps: float | None = None, *,
                 obstacles: tuple[Box, ...] = (), hover_height_m: float = 1.2,
                 fractions: tuple[float, ...] = (0.5, 0.6, 0.7),
                 trajectory: Trajectory | None = None, start_s: float = 0.0,
                 turns: float = 2.0, ray_step_deg: float = 1.0) -> FovAnalysis:
    """Swept-FoV figures of the airframe's mount and the two fixed references (Sec. VI-A),
    obstacle capture over one rotation, and optionally a trajectory's swept directions."""
    source = "given"
    if spin_rate_radps is None:
        spin_rate_radps, source = predicted_spin_rate_radps(airframe), "yaw-damping law"
    mounts = reference_mounts(airframe, spin_rate_radps)
    figs = [mount_figures(m, fractions) for m in mounts]
    obs = []
    if obstacles:
        scene = Scene(tuple(obstacles))
        period = 2.0 * math.pi / abs(spin_rate_radps) if spin_rate_radps else 0.0
        caps = {m.name: capture_obstacles(m, scene, hover_height_m, period,
                                          ray_step_deg=ray_step_deg, yaw_step_deg=ray_step_deg)
                for m in mounts}
        for i, box in enumerate(obstacles):
            dep = bearing_plane_depression_deg(box, np.array([0.0, 0.0, hover_height_m]))
            sector = {}
            for m in mounts:
                width = fov.covered_azimuth_rad(m.lidar, np.radians(-dep.min_deg),
                                                2.0 * math.pi if m.spinning else 0.0)
                sector[m.name] = float(np.degrees(width))
            obs.append(ObstacleFigures(box, dep, sector, [caps[m.name][i] for m in mounts]))
    traj = None
    if trajectory is not None:
        traj = trajectory_figures(trajectory, airframe.lidar, fractions,
                                  start_s=start_s, turns=turns)
    return FovAnalysis(airframe=airframe.name, spin_rate_radps=float(spin_rate_radps),
                       spin_rate_source=source, hover_height_m=hover_height_m, mounts=figs,
                       obstacles=obs, trajectory=traj)
