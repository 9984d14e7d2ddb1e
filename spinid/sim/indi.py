"""Incremental nonlinear dynamic inversion of the roll-pitch moment (paper Sec. V-A, eqs. 15-16).

At every inner-loop tick (rate ``> NMPC rate``)::

    tau_xy^d = tau_xy^f + J_xy (omega_dot_xy^des - omega_dot_xy^f)          (16)
    u_INDI   = M_Fxy(alpha)^-1 [F; tau_xy^d],   F = sum(u_NMPC)              (17)

* ``tau_xy^f = M_xy f^f``: the roll-pitch moment of the thrusts derived from the *measured*
  rotor speeds (``f = k_t varpi^2``, nominal ``k_t``);
* ``omega_dot^f``: backward difference of the low-pass-filtered gyro rate;
* **matched filters**: both signals pass the same Butterworth low-pass, and the thrust path
  also gets the 2-tap mean ``(y_k + y_{k-1}) / 2`` that matches the half-sample delay of the
  backward difference, so ``tau^f`` and ``omega_dot^f`` describe the same instant;
* ``omega_dot^des``: the nominal model's angular acceleration on the NMPC's first shooting
  interval, i.e. eq. (7) with the nominal parameters evaluated at the state the NMPC used and
  the rotor thrusts at that interval's command ``u_0`` (:func:`desired_rate_expr`). With a
  perfect model the INDI correction ``u_INDI - u_NMPC`` then vanishes, so its RMS
  (``Delta f_RMS``) measures model mismatch;
* output saturated to ``[u_min, u_max]``; yaw is left to the passive spin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from spinid.errors import SpinidError
from spinid.model import state as S
from spinid.model.airframe import Airframe
from spinid.model.allocation import thrust_roll_pitch_inverse, thrust_roll_pitch_matrix
from spinid.sim.plant import rhs_expr


@dataclass(frozen=True)
class IndiConfig:
    """INDI filter settings: second-order Butterworth low-pass at ``cutoff_hz``."""

    cutoff_hz: float = 40.0


def filter_coefficients(cutoff_hz: float, rate_hz: float) -> np.ndarray:
    """``[b0, b1, b2, a1, a2]`` of the discrete 2nd-order Butterworth low-pass.

    The analogue prototype :math:`1/(s^2 + \\sqrt2 s + 1)` at the pre-warped cutoff through the
    bilinear transform (what ``scipy.signal.butter(2, cutoff_hz, fs=rate_hz)`` computes, without
    importing scipy.signal at simulator start-up): with :math:`K = \\tan(\\pi f_c / f_s)` and
    :math:`d = 1 + \\sqrt2 K + K^2`, :math:`b = K^2 (1, 2, 1) / d`,
    :math:`a_1 = 2 (K^2 - 1) / d`, :math:`a_2 = (1 - \\sqrt2 K + K^2) / d`.
    """
    if not 0.0 < cutoff_hz < 0.5 * rate_hz:
        raise SpinidError(f"INDI filter cutoff {cutoff_hz} Hz must lie in (0, {rate_hz / 2} Hz)"
                          " (the inner-loop Nyquist rate)")
    k = math.tan(math.pi * cutoff_hz / rate_hz)
    d = 1.0 + math.sqrt(2.0) * k + k * k
    b0 = k * k / d
    return np.array([b0, 2.0 * b0, b0, 2.0 * (k * k - 1.0) / d,
                     (1.0 - math.sqrt(2.0) * k + k * k) / d])


def n_filter_states(n_rotors: int) -> int:
    """Biquad states (2 per channel) plus the previous filtered value, channels = 3 + N."""
    return 3 * (3 + n_rotors)


def initial_filter_state(coeffs: np.ndarray, gyro_radps, thrusts_n) -> np.ndarray:
    """Filter state at rest on constant inputs (unit DC gain, no start-up transient)."""
    b0, _, b2, _, a2 = coeffs
    z = np.concatenate([np.asarray(gyro_radps, float), np.asarray(thrusts_n, float)])
    return np.concatenate([z * (1.0 - b0), z * (b2 - a2), z])


def control_parameters(nominal: Airframe, cfg: IndiConfig, rate_hz: float,
                       use_indi: bool) -> np.ndarray:
    """Packed controller-side constants: filter, rate, on/off, nominal ``k_t``, ``M_xy``,
    ``M_Fxy^-1``, ``J_xy`` and the thrust bounds."""
    M = thrust_roll_pitch_matrix(nominal)
    return np.concatenate([
        filter_coefficients(cfg.cutoff_hz, rate_hz), [1.0 / rate_hz, float(use_indi),
                                                      float(nominal.thrust_coefficient_n_s2)],
        M[1:3].ravel("F"), thrust_roll_pitch_inverse(nominal).ravel("F"),
        np.asarray(nominal.inertia_kg_m2, float)[:2, :2].ravel("F"),
        [nominal.thrust_min_n, nominal.thrust_max_n],
    ])


def n_control_params(n_rotors: int) -> int:
    """Length of :func:`control_parameters`."""
    return 5 + 3 + 2 * n_rotors + 3 * n_rotors + 4 + 2


def desired_rate_expr(x_ctrl: ca.SX, u_nmpc: ca.SX, p_nominal: ca.SX, n: int) -> ca.SX:
    """``omega_dot^des`` (3,): nominal eq. (7) at the NMPC's state with thrusts ``f = u_0``."""
    x = ca.vertcat(x_ctrl[S.RIGID], u_nmpc)
    zero3 = ca.DM.zeros(3)
    x_dot, _ = rhs_expr(x, u_nmpc, zero3, zero3, zero3, ca.DM.ones(n), p_nominal, n)
    return x_dot[S.W]


def indi_tick_expr(fs: ca.SX, gyro_radps: ca.SX, speeds_radps: ca.SX, u_nmpc: ca.SX,
                   w_dot_des: ca.SX, pc: ca.SX, n: int) -> tuple[ca.SX, ca.SX, ca.SX]:
    """One INDI tick; returns ``(u_sent (N), omega_dot_f (3), filter_state')``."""
    m = 3 + n
    b0, b1, b2, a1, a2 = (pc[i] for i in range(5))
    dt, on, k_t = pc[5], pc[6], pc[7]
    i = 8
    M_xy = ca.reshape(pc[i:i + 2 * n], 2, n)
    i += 2 * n
    M_inv = ca.reshape(pc[i:i + 3 * n], n, 3)
    i += 3 * n
    J_xy = ca.reshape(pc[i:i + 4], 2, 2)
    u_min, u_max = pc[i + 4], pc[i + 5]

    z = ca.vertcat(gyro_radps, k_t * speeds_radps**2)
    s1, s2, prev = fs[0:m], fs[m:2 * m], fs[2 * m:3 * m]
    y = b0 * z + s1
    s1n = b1 * z - a1 * y + s2
    s2n = b2 * z - a2 * y
    w_dot_f = (y[0:3] - prev[0:3]) / dt
    f_f = 0.5 * (y[3:] + prev[3:])
    tau_d = M_xy @ f_f + J_xy @ (w_dot_des[0:2] - w_dot_f[0:2])
    u_indi = M_inv @ ca.vertcat(ca.sum1(u_nmpc), tau_d)
    u = on * u_indi + (1.0 - on) * u_nmpc
    u_sent = ca.fmin(ca.fmax(u, u_min), u_max)
    return u_sent, w_dot_f, ca.vertcat(s1n, s2n, y)

