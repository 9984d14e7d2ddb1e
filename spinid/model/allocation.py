"""Thrust allocation ``M(alpha)`` and the hover equilibrium (paper Sec. III-B, eqs. 1-3).

For rotor *i* at body position ``(x_i, y_i, z_i)`` with spin direction ``d_i`` and thrust
``f_i`` along ``+z_B``, the body wrench is

    F     = sum_i f_i
    tau_x = sum_i  y_i f_i
    tau_y = sum_i -x_i f_i
    tau_z = sum_i -d_i kappa_tau f_i

which for the tricopter geometry is exactly the matrix of eq. (1)::

    [[1, 1, 1], [0, sqrt(3)/2 L, -sqrt(3)/2 L], [-L, alpha L, alpha L], [-k, k, k]]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from spinid.errors import DesignError
from spinid.model.lidar import swept_vfov_deg

if TYPE_CHECKING:
    from spinid.model.airframe import Airframe

GRAVITY_MPS2 = 9.81


def allocation_matrix(af: Airframe) -> np.ndarray:
    """Thrust-to-wrench map ``M`` (4 x N), rows ``[F, tau_x, tau_y, tau_z]`` (eq. 1)."""
    x, y = af.rotor_positions_m[:, 0], af.rotor_positions_m[:, 1]
    return np.vstack([np.ones(af.n_rotors), y, -x,
                      -af.rotor_spin_directions * af.torque_coefficient_m])


def thrust_roll_pitch_matrix(af: Airframe) -> np.ndarray:
    """``M_Fxy(alpha)``: the total-thrust, roll and pitch rows of ``M`` (used by INDI, eq. 16)."""
    return allocation_matrix(af)[:3]


def thrust_roll_pitch_inverse(af: Airframe) -> np.ndarray:
    """``M_Fxy^-1`` (square N = 3) or its Moore-Penrose pseudo-inverse (N > 3)."""
    return np.linalg.pinv(thrust_roll_pitch_matrix(af))


def hover_thrusts(af: Airframe, gravity: float = GRAVITY_MPS2) -> np.ndarray:
    """Equilibrium rotor thrusts [N] of eq. (2): total thrust ``m g``, zero roll/pitch moment.

    For the tricopter ``f_1 = alpha m g / (1 + alpha)``, ``f_2 = f_3 = m g / (2 (1 + alpha))``;
    for N > 3 the minimum-norm solution.
    """
    wrench = np.array([af.mass_kg * gravity, 0.0, 0.0])
    return thrust_roll_pitch_inverse(af) @ wrench


def residual_yaw_torque(af: Airframe, gravity: float = GRAVITY_MPS2) -> float:
    """Residual yaw counter-torque [N m] of the hover thrust split (eq. 3).

    ``tau_z_res = kappa_tau (-f_1 + f_2 + f_3) = kappa_tau m g (1 - alpha) / (1 + alpha)``.
    Positive drives a counter-clockwise (+z) spin.
    """
    return float(allocation_matrix(af)[3] @ hover_thrusts(af, gravity))


def normalized_residual_torque(af: Airframe, gravity: float = GRAVITY_MPS2) -> float:
    """``tau_n = tau_z_res / (kappa_tau m g)``; ``(1 - alpha)/(1 + alpha)`` for the tricopter."""
    return residual_yaw_torque(af, gravity) / (af.torque_coefficient_m * af.mass_kg * gravity)


@dataclass(frozen=True)
class AllocationSummary:
    """What ``spinid airframe show`` prints; all derived from the airframe."""

    matrix: np.ndarray
    hover_thrusts_n: np.ndarray
    hover_utilisation: float
    residual_yaw_torque_n_m: float
    tau_n: float
    cond_m_fxy: float
    swept_vfov_deg: float
    hoverable: bool


def summarize(af: Airframe, gravity: float = GRAVITY_MPS2) -> AllocationSummary:
    """Compute the allocation summary of an airframe (eqs. 1-4) and its conditioning."""
    f = hover_thrusts(af, gravity)
    return AllocationSummary(
        matrix=allocation_matrix(af),
        hover_thrusts_n=f,
        hover_utilisation=float(np.max(f) / af.thrust_max_n),
        residual_yaw_torque_n_m=residual_yaw_torque(af, gravity),
        tau_n=normalized_residual_torque(af, gravity),
        cond_m_fxy=float(np.linalg.cond(thrust_roll_pitch_matrix(af))),
        swept_vfov_deg=swept_vfov_deg(af.lidar),
        hoverable=bool(np.all(f >= af.thrust_min_n) and np.all(f <= af.thrust_max_n)),
    )


def require_hoverable(af: Airframe, gravity: float = GRAVITY_MPS2) -> np.ndarray:
    """Hover thrusts, or a :class:`DesignError` naming the rotor that leaves its bounds."""
    f = hover_thrusts(af, gravity)
    for i, fi in enumerate(f, start=1):
        if not af.thrust_min_n <= fi <= af.thrust_max_n:
            raise DesignError(
                f"{af.name}: cannot hover: rotor {i} would need {fi:.3f} N, outside "
                f"[{af.thrust_min_n}, {af.thrust_max_n}] N")
    return f
