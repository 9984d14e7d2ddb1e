"""Perception figures of one airframe at one spin rate, for the alpha-sweep design loop."""

from __future__ import annotations

import math

from spinid.model.airframe import Airframe
from spinid.model.lidar import envelope_deg, swept_vfov_deg
from spinid.perception import fov


def perception_metrics(airframe: Airframe, spin_rate_radps: float) -> dict:
    """Swept-FoV figures of the airframe's tilted LiDAR on a level body spinning at
    ``spin_rate_radps`` about world z (closed forms of :mod:`spinid.perception.fov`).

    Returns
    -------
    dict
        ``swept_vfov_deg``
            Vertical envelope over one rotation, ``FoV_native + 2 beta`` (eq. 4), clipped at
            the poles; the native FoV when not spinning.
        ``envelope_lower_deg``, ``envelope_upper_deg``
            Its bounds (world elevation, deg).
        ``omega_eff_sr``, ``s_fov``
            Solid angle seen over one rotation and ``S_FoV = Omega_eff / (4 pi)`` (Sec. VII);
            the instantaneous (native) values when not spinning.
        ``refresh_period_s``
            Time to sweep the whole envelope: one rotation, ``T_s = 2 pi / |Omega_z|``
            (Sec. VI-B). Every direction of the envelope is revisited at this period; the
            lowest and highest elevations are seen at every azimuth only after a full turn.
            ``inf`` when not spinning.
        ``coverage_rate_sr_per_s``
            Solid angle of the envelope refreshed per second, ``Omega_eff / T_s`` [sr/s];
            0 when not spinning.
        ``t90_s``
            Time for the seen solid angle to reach 90 % of ``Omega_eff`` starting from any
            heading [s] (``inf`` when not spinning): shorter than ``T_s`` because the band
            ``[theta_l + beta, theta_u - beta]`` is seen all around at once.
    """
    lidar = airframe.lidar
    w = abs(float(spin_rate_radps))
    if not math.isfinite(w):
        raise ValueError(f"spin rate must be finite (got {spin_rate_radps})")
    spinning = w > 0.0
    lo, hi = envelope_deg(lidar) if spinning else (lidar.lower_deg,
                                                                 lidar.upper_deg)
    omega_eff = fov.swept_solid_angle_sr(lidar) if spinning else fov.native_solid_angle_sr(lidar)
    period = 2.0 * math.pi / w if spinning else math.inf
    return {
        "swept_vfov_deg": swept_vfov_deg(lidar, spinning),
        "envelope_lower_deg": lo,
        "envelope_upper_deg": hi,
        "omega_eff_sr": omega_eff,
        "s_fov": omega_eff / fov.FULL_SPHERE_SR,
        "refresh_period_s": period,
        "coverage_rate_sr_per_s": omega_eff / period if spinning else 0.0,
        "t90_s": fov.yaw_to_reach_rad(lidar, 0.9 * omega_eff) / w if spinning else math.inf,
    }

