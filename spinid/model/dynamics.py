"""The model of :mod:`spinid.model.rhs` evaluated on tables, for identification and validation.

Every function here evaluates the one model function of :mod:`spinid.model.rhs` with its numpy
backend (:data:`spinid.model.backend.NUMPY`), vectorised over a leading sample axis: vectors
are ``(n, 3)``, quaternions ``(n, 4)`` Hamilton ``[w, x, y, z]`` body -> world, rotor arrays
``(n, N)``. Coefficients come as a :class:`~spinid.model.rhs.ModelTerms` of numpy arrays
(:func:`numeric_terms`).

Sign convention of the rotational residual: eq. (7) as printed,
``J omega_dot = tau + tau_ip - omega x J omega - tau_aero``, so ``tau_aero`` is the moment
the model *subtracts*; the identification residual ``eta_omega`` of eq. (10) estimates it.
"""

from __future__ import annotations

import numpy as np

from spinid.model import rhs
from spinid.model import state as S
from spinid.model.allocation import GRAVITY_MPS2
from spinid.model.backend import NUMPY
from spinid.model.rotations import E3, quat_multiply, rotate_body_to_world, rotate_world_to_body


def numeric_terms(*, mass_kg: float | None = None, inertia: np.ndarray | None = None,
                  allocation: np.ndarray, spin_directions: np.ndarray | None = None,
                  rotor_inertia: float | None = None, drag_over_mass: np.ndarray | None = None,
                  residual: tuple | None = None) -> rhs.ModelTerms:
    """:class:`~spinid.model.rhs.ModelTerms` of numpy coefficients. An unknown rotor inertia,
    drag ``D/m`` or residual ``(c, A_v, B_omega)`` of eq. (8) is zero (the term left out);
    without ``mass_kg`` / ``inertia`` only eq. (1) and ``tau_ip`` can be evaluated."""
    M = np.asarray(allocation, dtype=float)
    J = None if inertia is None else np.asarray(inertia, dtype=float)
    c, A, B = residual if residual is not None else (np.zeros(3), np.zeros((3, 3)),
                                                     np.zeros((3, 3)))
    return rhs.ModelTerms(
        mass_kg=mass_kg, inertia=J, inertia_inv=None if J is None else np.linalg.inv(J),
        allocation=M, spin_directions=(np.zeros(M.shape[1]) if spin_directions is None
                                       else np.asarray(spin_directions, dtype=float)),
        k_t=None, rotor_inertia=0.0 if rotor_inertia is None else float(rotor_inertia),
        tau_m_s=None, gravity=GRAVITY_MPS2,
        drag_over_mass=np.zeros((3, 3)) if drag_over_mass is None else np.asarray(
            drag_over_mass, dtype=float),
        c=np.asarray(c, dtype=float)[:, None], A_v=np.asarray(A, dtype=float),
        B_omega=np.asarray(B, dtype=float))


def _rotors(terms: rhs.ModelTerms, speeds, accels, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Columns of rotor speeds/accelerations for ``tau_ip``; zeros (no ``tau_ip``) when the
    rotor inertia or either signal is unknown."""
    if not terms.rotor_inertia or speeds is None or accels is None:
        zero = np.zeros((terms.allocation.shape[1], n))
        return zero, zero
    return np.asarray(speeds, dtype=float).T, np.asarray(accels, dtype=float).T


def body_wrench(allocation: np.ndarray, thrusts_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``F`` (n,) [N] and ``tau`` (n, 3) [N m] of eq. (1) (:func:`spinid.model.rhs.body_wrench`)."""
    F, tau = rhs.body_wrench(np.asarray(allocation, dtype=float),
                             np.asarray(thrusts_n, dtype=float).T)
    return F, tau.T


def rotor_inertia_moment(terms: rhs.ModelTerms, omega_body: np.ndarray, rotor_speeds_radps,
                         rotor_accels_radps2) -> np.ndarray:
    """``tau_ip`` (n, 3) [N m] of eq. (7) (:func:`spinid.model.rhs.rotor_inertia_moment`);
    zeros when the rotor inertia or the rotor speeds/accelerations are unknown."""
    omega = np.asarray(omega_body, dtype=float)
    speeds, accels = _rotors(terms, rotor_speeds_radps, rotor_accels_radps2, omega.shape[0])
    return rhs.rotor_inertia_moment(omega.T, speeds, accels, terms, NUMPY).T


def rates(terms: rhs.ModelTerms, q: np.ndarray, v_world: np.ndarray, omega_body: np.ndarray,
          thrusts_n: np.ndarray, rotor_speeds_radps=None, rotor_accels_radps2=None,
          resisting: tuple | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World acceleration ``v_dot`` [m/s^2], ``omega_dot`` [rad/s^2] and the body specific
    force [m/s^2] (each (n, 3)) of eqs. (5)-(8): :func:`spinid.model.rhs.rigid_body_rates` on
    every sample (position unused).

    ``resisting``: per-sample ``(d_B (n, 3), m_B (n, 3))`` of an extra aerodynamic term (a
    specific force and a moment it resists with, as :data:`spinid.model.rhs.AeroTerm`).
    """
    omega = np.asarray(omega_body, dtype=float)
    n = omega.shape[0]
    x = np.vstack([np.zeros((3, n)), np.asarray(q, dtype=float).T,
                   np.asarray(v_world, dtype=float).T, omega.T])
    if resisting is not None:
        d_b, m_b = (np.asarray(a, dtype=float).T for a in resisting)
        terms = terms.with_extra(lambda *_: (d_b, m_b))
    speeds, accels = _rotors(terms, rotor_speeds_radps, rotor_accels_radps2, n)
    x_dot, sf_b = rhs.rigid_body_rates(x, np.asarray(thrusts_n, dtype=float).T, speeds, accels,
                                       terms, xp=NUMPY)
    return x_dot[S.V].T, x_dot[S.W].T, sf_b.T


def measured_specific_force(q: np.ndarray, accel_world: np.ndarray) -> np.ndarray:
    """``R^T (p_ddot + g e3)`` (n, 3) [m/s^2]: the body specific force of a measured world
    acceleration (what eq. (5)'s :func:`spinid.model.rhs.specific_force` predicts)."""
    return rotate_world_to_body(q, np.asarray(accel_world) + GRAVITY_MPS2 * E3)


def drag_residual(terms: rhs.ModelTerms, q: np.ndarray, accel_world: np.ndarray,
                  thrust_n: np.ndarray) -> np.ndarray:
    """Translational residual of eq. (9): ``eta_D = R^T (F/m R e3 - g e3 - p_ddot)`` (n, 3),
    the specific force of eq. (5) without drag (:func:`spinid.model.rhs.specific_force` at
    ``v_B = 0``) minus the measured one; equals ``(D/m) v_B`` under eq. (5)."""
    thrust_n = np.asarray(thrust_n, dtype=float)
    sf = rhs.specific_force(thrust_n, np.zeros((3, thrust_n.size)), terms, NUMPY)
    return sf.T - measured_specific_force(q, accel_world)


def rotational_residual(terms: rhs.ModelTerms, omega_body: np.ndarray,
                        omega_dot_body: np.ndarray, thrusts_n: np.ndarray,
                        rotor_speeds_radps=None, rotor_accels_radps2=None) -> np.ndarray:
    """Identification residual of eq. (10) (n, 3) [N m],
    ``eta_omega = tau + tau_ip - J omega_dot - omega x J omega``
    (:func:`spinid.model.rhs.rotational_residual`); equals ``tau_aero`` under eq. (7)."""
    omega = np.asarray(omega_body, dtype=float)
    _, tau = rhs.body_wrench(terms.allocation, np.asarray(thrusts_n, dtype=float).T)
    tau_ip = rotor_inertia_moment(terms, omega, rotor_speeds_radps, rotor_accels_radps2).T
    return rhs.rotational_residual(omega.T, np.asarray(omega_dot_body, dtype=float).T, tau,
                                   tau_ip, terms, NUMPY).T


def aero_residual_moment(terms: rhs.ModelTerms, v_body: np.ndarray,
                         omega_body: np.ndarray) -> np.ndarray:
    """``tau_aero = c + A_v v_B + B_omega omega`` (n, 3) [N m] of eq. (8)
    (:func:`spinid.model.rhs.aero_residual`)."""
    return rhs.aero_residual(np.asarray(v_body, dtype=float).T,
                             np.asarray(omega_body, dtype=float).T, terms).T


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


def body_point_kinematics(position_w: np.ndarray, q: np.ndarray, v_world: np.ndarray,
                          omega_body: np.ndarray, offset_b: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
    """World position and velocity of a body-fixed point ``r_B`` (e.g. an IMU off the
    centre of mass): ``p + R r_B`` and ``v + R (omega x r_B)`` (rigid-body kinematics of
    eq. (6)); what an estimator reports when it tracks that point instead of the centre."""
    r = np.asarray(offset_b, dtype=float)
    return (np.asarray(position_w) + rotate_body_to_world(q, r),
            np.asarray(v_world) + rotate_body_to_world(q, np.cross(omega_body, r)))
