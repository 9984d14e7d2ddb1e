"""Vectorised numpy terms of eqs. (1), (5), (7)-(10) for identification and validation.

Every function is vectorised over a leading sample axis: vectors are ``(n, 3)`` (or
``(3,)``), quaternions ``(n, 4)`` Hamilton ``[w, x, y, z]`` body -> world, rotor arrays
``(n, N)``. The fitters, the validator and the simulator all call these functions.

Sign convention of the rotational residual: eq. (7) as printed,
``J omega_dot = tau + tau_ip - omega x J omega - tau_aero``, so ``tau_aero`` is the moment
the model *subtracts*; the identification residual ``eta_omega`` of eq. (10) estimates it.
"""

from __future__ import annotations

import numpy as np

from spinid.model.allocation import GRAVITY_MPS2
from spinid.model.rotations import (
    E3,
    quat_multiply,
    rotate_body_to_world,
    rotate_world_to_body,
)

#: lower limit [N] of the thrust a rotor speed is computed from (:func:`rotor_speed_from_thrust`):
#: keeps ``sqrt(f / k_t)`` and the ``1 / varpi`` of its rate finite when a thrust reaches zero.
#: 1 mN is the airframe's default ``thrust_min_n``, so inside the thrust bounds it never acts.
THRUST_FLOOR_N = 1e-3


def rotor_thrusts_from_speeds(rotor_speeds_radps: np.ndarray, k_t: float) -> np.ndarray:
    """``f_i = k_t varpi_i^2`` [N] (Sec. III-B)."""
    return k_t * np.square(rotor_speeds_radps)


def rotor_speed_from_thrust(thrust_n, k_t, xp=np):
    """``varpi_i = sqrt(max(f_i, THRUST_FLOOR_N) / k_t)`` [rad/s], the inverse of
    :func:`rotor_thrusts_from_speeds` (Sec. III-B). ``xp`` is ``numpy`` or ``casadi`` (both
    spell ``sqrt`` and ``fmax``), so the truth plant, the NMPC and the sensors share it."""
    return xp.sqrt(xp.fmax(thrust_n, THRUST_FLOOR_N) / k_t)


def rotor_speed_rate(thrust_rate_n_s, speed_radps, k_t):
    """``varpi_dot = f_dot / (2 k_t varpi)`` [rad/s^2], the rate of
    :func:`rotor_speed_from_thrust` (numpy or casadi)."""
    return thrust_rate_n_s / (2.0 * k_t * speed_radps)


def body_wrench(allocation: np.ndarray, thrusts_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Collective thrust ``F`` [N] and rotor moment ``tau`` [N m] from thrusts via ``M`` (eq. 1).

    Returns ``F`` of shape ``(n,)`` and ``tau`` of shape ``(n, 3)``.
    """
    w = np.asarray(thrusts_n, dtype=float) @ allocation.T
    return w[..., 0], w[..., 1:4]


def translational_acceleration(q: np.ndarray, v_world: np.ndarray, thrust_n: np.ndarray,
                               mass_kg: float, drag_over_mass: np.ndarray,
                               gravity: float = GRAVITY_MPS2) -> np.ndarray:
    """World acceleration of eq. (5): ``p_ddot = F/m R e3 - R (D/m) R^T v - g e3``."""
    thrust_n = np.asarray(thrust_n, dtype=float)
    v_body = rotate_world_to_body(q, v_world)
    body_accel = thrust_n[..., None] / mass_kg * E3 - v_body @ np.asarray(drag_over_mass).T
    return rotate_body_to_world(q, body_accel) - gravity * E3


def specific_force_body(v_body: np.ndarray, thrust_n: np.ndarray, mass_kg: float,
                        drag_over_mass: np.ndarray) -> np.ndarray:
    """What an accelerometer reads in B: ``R^T (p_ddot + g e3) = F/m e3 - (D/m) v_B`` (eq. 5)."""
    thrust_n = np.asarray(thrust_n, dtype=float)
    return thrust_n[..., None] / mass_kg * E3 - np.asarray(v_body) @ np.asarray(drag_over_mass).T


def drag_residual(q: np.ndarray, accel_world: np.ndarray, thrust_n: np.ndarray, mass_kg: float,
                  gravity: float = GRAVITY_MPS2) -> np.ndarray:
    """Translational residual of eq. (9): ``eta_D = R^T (F/m R e3 - g e3 - p_ddot)``.

    Equals ``(D/m) v_B`` under the model of eq. (5).
    """
    thrust_n = np.asarray(thrust_n, dtype=float)
    return thrust_n[..., None] / mass_kg * E3 - rotate_world_to_body(
        q, np.asarray(accel_world) + gravity * E3)


def quaternion_step(q: np.ndarray, omega_body: np.ndarray, dt: float) -> np.ndarray:
    """Exact integration of eq. (6) for constant ``omega`` over ``dt``: ``q ⊗ exp(omega dt/2)``.

    Preserves ``|q| = 1`` to rounding, unlike an explicit Euler step.
    """
    omega_body = np.asarray(omega_body, dtype=float)
    rate = np.linalg.norm(omega_body, axis=-1, keepdims=True)
    half = 0.5 * rate * dt
    axis = np.divide(omega_body, rate, out=np.zeros_like(omega_body), where=rate > 0)
    dq = np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)
    return quat_multiply(q, dq)


def rotor_angular_momentum(rotor_speeds_radps: np.ndarray, spin_directions: np.ndarray,
                           rotor_inertia_kg_m2: float) -> np.ndarray:
    """Total rotor angular momentum in B, ``h_r = I_r sum_i d_i varpi_i e3`` [N m s]."""
    h_z = rotor_inertia_kg_m2 * (np.asarray(rotor_speeds_radps) @ np.asarray(spin_directions))
    return np.asarray(h_z)[..., None] * E3


def rotor_inertia_moment(omega_body: np.ndarray, rotor_speeds_radps: np.ndarray,
                         rotor_accels_radps2: np.ndarray, spin_directions: np.ndarray,
                         rotor_inertia_kg_m2: float) -> np.ndarray:
    """Rotor-inertia moment ``tau_ip`` of eq. (7) [N m].

    From the angular momentum of body plus rotors, ``d/dt(J omega + h_r) + omega x (J omega
    + h_r) = tau``, the rotors contribute ``tau_ip = -omega x h_r - h_r_dot`` (gyroscopic
    term plus the reaction of rotor spin-up), with ``h_r_dot = I_r sum_i d_i varpi_dot_i e3``.
    """
    h = rotor_angular_momentum(rotor_speeds_radps, spin_directions, rotor_inertia_kg_m2)
    h_dot = rotor_angular_momentum(rotor_accels_radps2, spin_directions, rotor_inertia_kg_m2)
    return -np.cross(omega_body, h) - h_dot


def aero_residual_moment(v_body: np.ndarray, omega_body: np.ndarray, bias: np.ndarray,
                         velocity_coeff: np.ndarray, rate_coeff: np.ndarray) -> np.ndarray:
    """Lumped rotational residual of eq. (8): ``tau_aero = c + A_v R^T v + B_omega omega``."""
    return (np.asarray(bias) + np.asarray(v_body) @ np.asarray(velocity_coeff).T
            + np.asarray(omega_body) @ np.asarray(rate_coeff).T)


def gyroscopic_moment(omega_body: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """``omega x J omega`` [N m]."""
    omega_body = np.asarray(omega_body, dtype=float)
    return np.cross(omega_body, omega_body @ np.asarray(inertia).T)


def angular_acceleration(omega_body: np.ndarray, tau: np.ndarray, tau_ip: np.ndarray,
                         tau_aero: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Rotational dynamics of eq. (7): ``J^-1 (tau + tau_ip - omega x J omega - tau_aero)``."""
    net = np.asarray(tau) + tau_ip - gyroscopic_moment(omega_body, inertia) - tau_aero
    return np.linalg.solve(np.asarray(inertia), np.asarray(net).T).T


def rotational_residual(omega_body: np.ndarray, omega_dot_body: np.ndarray, tau: np.ndarray,
                        tau_ip: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Identification residual of eq. (10): ``eta_omega = tau + tau_ip - J omega_dot - omega x J
    omega``; equals ``tau_aero`` under eq. (7)."""
    return (np.asarray(tau) + tau_ip - np.asarray(omega_dot_body) @ np.asarray(inertia).T
            - gyroscopic_moment(omega_body, inertia))


def body_point_kinematics(position_w: np.ndarray, q: np.ndarray, v_world: np.ndarray,
                          omega_body: np.ndarray, offset_b: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
    """World position and velocity of a body-fixed point ``r_B`` (e.g. an IMU off the
    centre of mass): ``p + R r_B`` and ``v + R (omega x r_B)`` (rigid-body kinematics of
    eq. (6)); what an estimator reports when it tracks that point instead of the centre."""
    r = np.asarray(offset_b, dtype=float)
    return (np.asarray(position_w) + rotate_body_to_world(q, r),
            np.asarray(v_world) + rotate_body_to_world(q, np.cross(omega_body, r)))
