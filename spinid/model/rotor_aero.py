"""Rotor-level aerodynamic forces and moments beyond the paper's lumped model, per unit
coefficient.

The paper lumps the aerodynamics into ``D`` (eq. 5) and ``tau_aero = c + A_v v_B + B_omega
omega`` (eq. 8). At the rotor level (Faessler et al. 2018, the paper's ref. for eq. 8;
Bauersfeld et al., NeuroBEM, RSS 2021) each rotor *i* at body position ``r_i`` moves through
the air with its own velocity

    v_i = v_B + omega x r_i                                  (body frame, still air)

and produces, besides its static thrust ``k_t varpi_i^2 e3``,

* rotor drag (induced drag + blade flapping) ``-k_d varpi_i v_i,perp``, against the in-plane
  air velocity ``v_i,perp = v_i - (v_i . e3) e3``;
* an inflow change of thrust ``-k_z varpi_i v_i,z e3`` (climbing through the disc lowers the
  angle of attack) and a translational-lift / advance-ratio term ``k_h |v_i,perp|^2 e3``;
* a hub (flapping) moment ``-k_f varpi_i e3 x v_i`` about the rotor centre.

Forces at the rotor positions also produce body moments ``sum_i r_i x f_i``; a quadratic body
(parasitic) drag acts at the centre of mass, ``-c_b |v_B| v_B``. Every function here returns
the force or moment for a coefficient of one (units in the names); the identification of
:mod:`spinid.identify.features` multiplies them by fitted coefficients and every backend calls
these same functions.

Shapes: ``v_body``, ``omega`` ``(n, 3)``; ``rotor_speed`` ``(n, N)`` [rad/s]; ``positions``
``(N, 3)`` [m]; per-rotor results ``(n, N, 3)``.
"""

from __future__ import annotations

import numpy as np

from spinid.model.rotations import E3


def rotor_air_velocity(v_body: np.ndarray, omega: np.ndarray, positions: np.ndarray
                       ) -> np.ndarray:
    """``v_i = v_B + omega x r_i`` [m/s] of every rotor hub, body frame, ``(n, N, 3)``."""
    v_body = np.asarray(v_body, dtype=float)
    omega = np.asarray(omega, dtype=float)
    return v_body[:, None, :] + np.cross(omega[:, None, :], np.asarray(positions)[None])


def in_plane(v_rotor: np.ndarray) -> np.ndarray:
    """``v_perp = v - (v . e3) e3``: the component in the rotor disc plane."""
    out = np.array(v_rotor, dtype=float, copy=True)
    out[..., 2] = 0.0
    return out


def rotor_drag_force(rotor_speed: np.ndarray, v_rotor: np.ndarray) -> np.ndarray:
    """Rotor drag per unit ``k_d`` [N per N s/m/rad]: ``-varpi_i v_i,perp``, ``(n, N, 3)``."""
    return -np.asarray(rotor_speed, dtype=float)[..., None] * in_plane(v_rotor)


def inflow_thrust_force(rotor_speed: np.ndarray, v_rotor: np.ndarray) -> np.ndarray:
    """Axial-inflow thrust change per unit ``k_z``: ``-varpi_i v_i,z e3``, ``(n, N, 3)``."""
    return -(np.asarray(rotor_speed, dtype=float) * np.asarray(v_rotor)[..., 2])[..., None] * E3


def edgewise_thrust_force(v_rotor: np.ndarray) -> np.ndarray:
    """Translational-lift thrust change per unit ``k_h``: ``|v_i,perp|^2 e3``, ``(n, N, 3)``."""
    return np.sum(in_plane(v_rotor) ** 2, axis=-1)[..., None] * E3


def hub_moment(rotor_speed: np.ndarray, v_rotor: np.ndarray) -> np.ndarray:
    """Flapping (hub) moment per unit ``k_f``: ``-varpi_i e3 x v_i``, ``(n, N, 3)``."""
    return -np.asarray(rotor_speed, dtype=float)[..., None] * np.cross(E3, v_rotor)


def rotor_thrust_force(rotor_speed: np.ndarray) -> np.ndarray:
    """Static thrust per unit ``k_t`` [N per N s^2]: ``varpi^2 e3`` (Sec. III-B), ``(..., 3)``."""
    return np.square(np.asarray(rotor_speed, dtype=float))[..., None] * E3


def body_quadratic_drag(v_body: np.ndarray) -> np.ndarray:
    """Parasitic body drag per unit ``c_b`` [N per kg/m]: ``-|v_B| v_B``, ``(n, 3)``."""
    v_body = np.asarray(v_body, dtype=float)
    return -np.linalg.norm(v_body, axis=-1, keepdims=True) * v_body


def moment_of_forces(positions: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """``sum_i r_i x f_i`` [N m], ``(n, 3)``, of per-rotor forces ``(n, N, 3)``."""
    return np.sum(np.cross(np.asarray(positions)[None], forces), axis=1)
