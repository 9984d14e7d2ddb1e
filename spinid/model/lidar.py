"""The LiDAR model: native vertical bounds, range limits, the tilted mount (Sec. V-B), eq. (4).

Frames
------
* World ``W``: z up. Body ``B``: front-left-up (FLU), attitude ``q`` body -> world.
* Sensor ``S``: the body frame rotated by ``+beta`` about the body y axis, i.e.
  ``R_BS = R_y(beta)`` maps sensor vectors into the body frame. With FLU axes a positive
  rotation about y turns x towards -z, so the sensor's forward axis is pitched *down* by
  ``beta``: forward rays reach ``theta_l - beta`` (-32 deg for the Mid-360 at 25 deg) and
  rearward rays are raised to ``theta_l + beta`` (+18 deg). This is the sign that matches the
  paper's fixed tilted reference, which "reaches 32 deg [downward] but only within a fixed
  forward sector" (Sec. VI-A). The sensor origin is taken at the body origin.

The vertical angle of a direction ``u_S`` in the sensor frame is
``theta_S = asin(e3 . u_S / |u_S|)``; a point ``x`` is inside the instantaneous field of view
at pose ``(p_k, R_k)`` when ``r_min <= |x - p_k| <= R_l`` and
``theta_l <= theta_S,k(x) <= theta_u`` with ``u_S = R_BS^T R_k^T (x - p_k)`` — the first two
conditions of the observed set ``O_n`` (Sec. V-B); line of sight is checked by ray casting in
:mod:`spinid.perception.scene`. The horizontal field of view is the full 360 deg.

Eq. (4), the vertical envelope accumulated over one rotation, ``FoV_native + 2 beta``, is
:func:`swept_vfov_deg` (clipped at the poles; 109 deg for the Mid-360 at 25 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from spinid.errors import AirframeError
from spinid.model.rotations import rot_y


@dataclass(frozen=True)
class LidarModel:
    """A 360-deg-azimuth LiDAR with native vertical bounds, range limits and a tilt.

    Attributes
    ----------
    lower_deg, upper_deg : float
        Native vertical bounds ``(theta_l, theta_u)`` in the sensor frame [deg].
    range_min_m, range_max_m : float
        Range limits ``(r_min, R_l)`` [m].
    tilt_deg : float
        Mount tilt ``beta`` [deg] about the body y axis (positive: sensor front pitched down).
    """

    lower_deg: float = -7.0
    upper_deg: float = 52.0
    range_min_m: float = 0.1
    range_max_m: float = 9.0
    tilt_deg: float = 25.0

    def __post_init__(self) -> None:
        if not -90.0 <= self.lower_deg < self.upper_deg <= 90.0:
            raise AirframeError(f"lidar vertical bounds must satisfy -90 <= lower < upper <= 90 "
                                f"(got {self.lower_deg}, {self.upper_deg})")
        if not 0.0 <= self.range_min_m < self.range_max_m:
            raise AirframeError(f"lidar range must satisfy 0 <= min < max "
                                f"(got {self.range_min_m}, {self.range_max_m})")
        if not -90.0 <= self.tilt_deg <= 90.0:
            raise AirframeError(f"lidar tilt must lie in [-90, 90] deg (got {self.tilt_deg})")

    def with_tilt(self, tilt_deg: float) -> LidarModel:
        """The same sensor on another mount tilt (e.g. 0 for a horizontal reference)."""
        return replace(self, tilt_deg=float(tilt_deg))

    @property
    def native_vfov_deg(self) -> float:
        """``theta_u - theta_l`` [deg]."""
        return self.upper_deg - self.lower_deg

    @property
    def body_from_sensor(self) -> np.ndarray:
        """``R_BS = R_y(beta)``: sensor-frame vectors into the body frame."""
        return rot_y(math.radians(self.tilt_deg))

    def sensor_rotations(self, body_to_world: np.ndarray) -> np.ndarray:
        """``R_WS = R_WB R_BS`` for a stack of body attitudes ``(n, 3, 3)``."""
        return np.asarray(body_to_world) @ self.body_from_sensor

    def ray_grid(self, vertical_step_deg: float, azimuth_step_deg: float) -> np.ndarray:
        """Unit ray directions in the sensor frame on a regular angular grid ``(n, 3)``.

        Elevations from ``theta_l`` to ``theta_u`` inclusive, azimuths over 360 deg. This is
        an idealised, uniform sampling of the field of view (the Mid-360's non-repetitive
        pattern fills the same envelope densely within a fraction of a second).
        """
        if vertical_step_deg <= 0 or azimuth_step_deg <= 0:
            raise ValueError("ray grid steps must be > 0")
        n_el = max(2, int(math.ceil(self.native_vfov_deg / vertical_step_deg)) + 1)
        el = np.radians(np.linspace(self.lower_deg, self.upper_deg, n_el))
        n_az = max(1, int(round(360.0 / azimuth_step_deg)))
        az = np.arange(n_az) * (2.0 * math.pi / n_az)
        E, A = np.meshgrid(el, az, indexing="ij")
        return np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)],
                        axis=-1).reshape(-1, 3)


def envelope_deg(lidar: LidarModel) -> tuple[float, float]:
    """Lowest and highest world elevation [deg] seen at *some* azimuth by a level body:
    ``theta_l - beta`` and ``theta_u + beta``, clipped at the poles.

    A spinning body sees each of them at every azimuth after one turn; a fixed one only in
    a sector (its lowest ray looks forward, its highest rearward for ``beta > 0``).
    """
    b = abs(lidar.tilt_deg)
    return max(lidar.lower_deg - b, -90.0), min(lidar.upper_deg + b, 90.0)


def swept_vfov_deg(lidar: LidarModel, spinning: bool = True) -> float:
    """Vertical envelope over one rotation [deg]: ``FoV_native + 2 beta`` (eq. 4), clipped at
    the poles; the native ``theta_u - theta_l`` for a body that does not turn."""
    if not spinning:
        return lidar.native_vfov_deg
    lo, hi = envelope_deg(lidar)
    return hi - lo
