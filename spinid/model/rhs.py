"""The right-hand side of eqs. (5)-(8) with the motor lag of eq. (11), written once.

:func:`rigid_body_rates` is the one function every backend calls: the truth plant
(:mod:`spinid.sim.plant`, compiled into the simulator's inner loop), the NMPC's prediction model
(:mod:`spinid.sim.nmpc_codegen`), the INDI's desired angular acceleration
(:mod:`spinid.sim.indi`), through :func:`numeric_rhs` the numpy callers of the plant (tests,
benchmarks), and with the numpy backend (:mod:`spinid.model.backend`, one sample per column)
identification and validation (:mod:`spinid.model.dynamics`). Each equation is one function
here, in terms of a backend ``xp``: :func:`body_wrench` (eq. 1), :func:`specific_force`
(eq. 5), :func:`quat_rate` (eq. 6), :func:`net_moment` and :func:`rotor_inertia_moment`
(eq. 7), :func:`aero_residual` (eq. 8), :func:`rotational_residual` (eq. 10),
:func:`motor_lag` / :func:`motor_lag_response` (eq. 11). State layout
:mod:`spinid.model.state`; the equations:

* ``p_dot = v``; ``q_dot = 1/2 q ⊗ [0, omega]`` (eq. 6);
* ``v_dot = R (F/m e3 - (D/m) v_B - d_B + R^T F_ext / m) - g e3`` (eq. 5) with
  ``v_B = R^T (v - w)`` the air-relative body velocity (wind ``w``), ``F_ext`` a world force
  and ``d_B`` the specific force of any extra aerodynamic term;
* ``omega_dot = J^-1 (tau + tau_ip - omega x J omega - tau_aero + tau_ext)`` (eq. 7 as printed,
  full 3x3 ``J`` so products of inertia are in), ``tau_aero = c + A_v v_B + B_omega omega``
  (eq. 8) plus the moments of the extra terms; ``tau_ip = -omega x h_r - h_r_dot`` with
  ``h_r = I_r sum_i d_i varpi_i e3`` and ``varpi_i`` of :func:`rotor_speed_from_thrust`;
* ``f_dot = (u - f) / tau_m`` (eq. 11; with ``tau_m_down_s`` a falling command relaxes with
  the spin-down constant instead); a rotor efficiency ``eta_i`` scales the thrust and
  drag torque a rotor delivers (``M (eta f)``), not its speed.

Adding a physical term means editing :func:`rigid_body_rates` or passing an
:data:`AeroTerm` in :attr:`ModelTerms.extra` (e.g. a rotor-level aerodynamics model).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from spinid.model import state as S
from spinid.model.backend import CASADI, rotmat  # noqa: F401 - rotmat re-exported
from spinid.model.recursion import ar1
from spinid.model.rotations import hamilton

E3 = ca.DM([0.0, 0.0, 1.0])

#: an extra aerodynamic term: ``term(x_rigid, f, v_air_b, terms) -> (d_b, m_b)``, the body
#: specific force [m/s^2] and moment [N m] it *resists* with (both subtracted, like the drag
#: ``(D/m) v_B`` and ``tau_aero``); either may be ``None``.
AeroTerm = Callable[..., tuple]


def quat_rate(q, omega, xp=CASADI):
    """Quaternion kinematics of eq. (6), ``1/2 q ⊗ [0, omega]``."""
    return 0.5 * xp.vertcat(*hamilton((q[0], q[1], q[2], q[3]),
                                      (0.0, omega[0], omega[1], omega[2])))


#: lower limit [N] of the thrust a rotor speed is computed from (:func:`rotor_speed_from_thrust`):
#: keeps ``sqrt(f / k_t)`` and the ``1 / varpi`` of its rate finite when a thrust reaches zero.
#: 1 mN is the airframe's default ``thrust_min_n``, so inside the thrust bounds it never acts.
THRUST_FLOOR_N = 1e-3


def rotor_thrusts_from_speeds(rotor_speeds_radps: np.ndarray, k_t: float) -> np.ndarray:
    """``f_i = k_t varpi_i^2`` [N] (Sec. III-B)."""
    return k_t * np.square(rotor_speeds_radps)


def rotor_speed_from_thrust(thrust_n, k_t, xp=np):
    """``varpi_i = sqrt(max(f_i, THRUST_FLOOR_N) / k_t)`` [rad/s], the inverse of
    :func:`rotor_thrusts_from_speeds` (Sec. III-B). ``xp``: a backend of
    :mod:`spinid.model.backend` or the ``numpy`` / ``casadi`` module (all spell ``sqrt`` and
    ``fmax``), so the truth plant, the NMPC, the sensors and identification share it."""
    return xp.sqrt(xp.fmax(thrust_n, THRUST_FLOOR_N) / k_t)


def rotor_speed_rate(thrust_rate_n_s, speed_radps, k_t):
    """``varpi_dot = f_dot / (2 k_t varpi)`` [rad/s^2], the rate of
    :func:`rotor_speed_from_thrust` (numpy or casadi)."""
    return thrust_rate_n_s / (2.0 * k_t * speed_radps)


@dataclass(frozen=True)
class ModelTerms:
    """Coefficients of eqs. (1), (5)-(8), (11) as casadi expressions.

    ``inertia`` is the full 3x3 ``J`` [kg m^2] (``inertia_inv`` its inverse); ``allocation``
    ``M`` (4 x N); ``spin_directions`` ``d_i`` (N); ``rotor_inertia`` ``I_r`` [kg m^2] (zero:
    no ``tau_ip``); ``drag_over_mass`` ``D/m`` [1/s]; ``c``, ``A_v``, ``B_omega`` of eq. (8);
    ``extra`` further :data:`AeroTerm` s.
    """

    mass_kg: object
    inertia: object
    inertia_inv: object
    allocation: object
    spin_directions: object
    k_t: object
    rotor_inertia: object
    tau_m_s: object
    drag_over_mass: object
    c: object
    A_v: object
    B_omega: object
    gravity: object
    extra: tuple[AeroTerm, ...] = field(default=())
    #: spin-down time constant of eq. (11) where it differs from ``tau_m_s`` (the spin-up
    #: one): a falling command (``u < f``) relaxes with it (``None``: symmetric)
    tau_m_down_s: object = None

    def with_extra(self, *terms: AeroTerm) -> ModelTerms:
        """A copy with ``terms`` appended to :attr:`extra`."""
        return replace(self, extra=self.extra + terms)


@dataclass(frozen=True)
class Environment:
    """What acts on the vehicle besides the model (``None``: absent): world wind [m/s], world
    force [N], body moment [N m] and per-rotor efficiency in [0, 1]."""

    wind_w: object = None
    force_w: object = None
    moment_b: object = None
    efficiency: object = None


NO_ENVIRONMENT = Environment()


def aero_residual(v_body, omega_body, terms: ModelTerms):
    """Lumped rotational residual of eq. (8): ``tau_aero = c + A_v v_B + B_omega omega``."""
    return terms.c + terms.A_v @ v_body + terms.B_omega @ omega_body


def rotor_momentum(speeds_radps, terms: ModelTerms, xp=CASADI):
    """Rotor angular momentum ``h_r = I_r sum_i d_i varpi_i e3`` [N m s] in B (``tau_ip`` of
    eq. 7); with rotor accelerations instead of speeds, its rate ``h_r_dot``."""
    return terms.rotor_inertia * xp.dot(terms.spin_directions, speeds_radps) * xp.e3


def rotor_inertia_moment(omega_body, speeds_radps, accels_radps2, terms: ModelTerms,
                         xp=CASADI):
    """``tau_ip = -omega x h_r - h_r_dot`` [N m] of eq. (7): from the angular momentum of body
    plus rotors, ``d/dt(J omega + h_r) + omega x (J omega + h_r) = tau`` (gyroscopic term plus
    the reaction of rotor spin-up)."""
    h_r = rotor_momentum(speeds_radps, terms, xp)
    return -xp.cross(omega_body, h_r) - rotor_momentum(accels_radps2, terms, xp)


def rotor_speeds(thrusts_n, thrust_rates_n_s, terms: ModelTerms, xp=CASADI):
    """Rotor speeds ``varpi`` [rad/s] and accelerations [rad/s^2] of thrusts and their rates
    (:func:`rotor_speed_from_thrust`, :func:`rotor_speed_rate`), for :func:`rigid_body_rates`."""
    speed = rotor_speed_from_thrust(thrusts_n, terms.k_t, xp)
    return speed, rotor_speed_rate(thrust_rates_n_s, speed, terms.k_t)


def body_wrench(allocation, thrusts_n):
    """Collective thrust ``F`` [N] and rotor moment ``tau`` [N m] of eq. (1), ``M f``."""
    wrench = allocation @ thrusts_n
    return wrench[0], wrench[1:4]


def specific_force(thrust_n, v_body, terms: ModelTerms, xp=CASADI):
    """Body specific force of eq. (5), ``F/m e3 - (D/m) v_B`` [m/s^2] (``R^T (p_ddot + g
    e3)``, what an ideal accelerometer at the centre of mass reads)."""
    return thrust_n / terms.mass_kg * xp.e3 - terms.drag_over_mass @ v_body


def net_moment(omega_body, tau, tau_ip, tau_aero, terms: ModelTerms, xp=CASADI):
    """``tau + tau_ip - omega x J omega - tau_aero`` [N m], the moment ``J omega_dot`` of
    eq. (7) as printed."""
    return tau + tau_ip - xp.cross(omega_body, terms.inertia @ omega_body) - tau_aero


def rotational_residual(omega_body, omega_dot_body, tau, tau_ip, terms: ModelTerms,
                        xp=CASADI):
    """Identification residual of eq. (10), ``eta_omega = tau + tau_ip - J omega_dot - omega x
    J omega``: :func:`net_moment` without ``tau_aero`` minus ``J omega_dot``; equals
    ``tau_aero`` under eq. (7)."""
    return net_moment(omega_body, tau, tau_ip, 0.0, terms, xp) - terms.inertia @ omega_dot_body


def rigid_body_rates(x, thrusts_n, speeds_radps, accels_radps2, terms: ModelTerms,
                     env: Environment = NO_ENVIRONMENT, xp=CASADI):
    """``d/dt [p, q, v, omega]`` of eqs. (5)-(8) and the body specific force.

    Parameters
    ----------
    x : casadi vector, or numpy ``(>= 13, n)``
        State; only its rigid-body part (:data:`spinid.model.state.RIGID`) is read.
    thrusts_n : (N,)
        Rotor thrusts ``f`` [N].
    speeds_radps, accels_radps2 : (N,)
        Rotor speeds and accelerations for ``tau_ip`` (the simulators derive them from ``f``
        and its rate by :func:`rotor_speeds`; identification passes the measured ones).
    terms, env : :class:`ModelTerms`, :class:`Environment`
    xp : :data:`~spinid.model.backend.CASADI` or :data:`~spinid.model.backend.NUMPY`
        The array backend (numpy: one sample per column).

    Returns
    -------
    ``(x_rigid_dot (13,), specific_force_b (3,))``; the specific force ``R^T (v_dot + g e3)``
    is what an ideal accelerometer at the centre of mass reads.
    """
    q, v, w = x[S.Q], x[S.V], x[S.W]
    R = xp.rotmat(q)
    v_b = xp.rotate_t(R, v if env.wind_w is None else v - env.wind_w)
    thrust, tau = body_wrench(terms.allocation, thrusts_n if env.efficiency is None
                              else env.efficiency * thrusts_n)
    tau_ip = rotor_inertia_moment(w, speeds_radps, accels_radps2, terms, xp)
    tau_aero = aero_residual(v_b, w, terms)
    sf_b = specific_force(thrust, v_b, terms, xp)
    for term in terms.extra:
        d_b, m_b = term(x[S.RIGID], thrusts_n, v_b, terms)
        if d_b is not None:
            sf_b = sf_b - d_b
        if m_b is not None:
            tau_aero = tau_aero + m_b
    net = net_moment(w, tau, tau_ip, tau_aero, terms, xp)
    if env.moment_b is not None:
        net = net + env.moment_b
    if env.force_w is not None:
        sf_b = sf_b + xp.rotate_t(R, env.force_w) / terms.mass_kg
    w_dot = terms.inertia_inv @ net
    v_dot = xp.rotate(R, sf_b) - terms.gravity * xp.e3
    return xp.vertcat(v, quat_rate(q, w, xp), v_dot, w_dot), sf_b


def motor_lag(thrusts_n, commands_n, tau_m_s):
    """First-order rotor response of eq. (11): ``f_dot = (u - f) / tau_m``."""
    return (commands_n - thrusts_n) / tau_m_s


def motor_lag_response(thrusts0_n, commands_n, t_s, tau_m_s, xp=CASADI):
    """Eq. (11) solved for a held command: ``f(t) = u + (f_0 - u) exp(-t / tau_m)`` and its
    rate ``f_dot(t)``."""
    decay = xp.exp(-t_s / tau_m_s)
    return commands_n + (thrusts0_n - commands_n) * decay, \
        (commands_n - thrusts0_n) * (decay / tau_m_s)


def motor_lag_filter(commands_n: np.ndarray, thrusts0_n: np.ndarray, tau_m_s: float,
                     dt_s: float) -> np.ndarray:
    """Eq. (11) on a sampled command (n, N) held between samples (zero-order hold, as an ESC
    holds its setpoint): ``f[k+1] = f(dt)`` of :func:`motor_lag_response` from ``f[k]``,
    ``u[k]``, i.e. ``f[k+1] = a f[k] + (1 - a) u[k]``, run as one linear recursion; ``f[0] =
    thrusts0_n``."""
    a = motor_lag_response(1.0, 0.0, dt_s, tau_m_s, np)[0]          # d f[k+1] / d f[k]
    b = motor_lag_response(0.0, 1.0, dt_s, tau_m_s, np)[0]          # d f[k+1] / d u[k]
    # y[k] = a y[k-1] + b u[k-1] for k >= 1, y[0] = f0
    f0 = np.asarray(thrusts0_n, dtype=float)[None, :]
    commands_n = np.asarray(commands_n, dtype=float)
    return np.concatenate([f0, ar1(b * commands_n[:-1], a, f0)])[: len(commands_n)]


def rhs(x, u, terms: ModelTerms, n_rotors: int, env: Environment = NO_ENVIRONMENT):
    """``x_dot`` of the full state (eqs. 5-8, 11) for thrust commands ``u`` and the body
    specific force: ``(x_dot (13 + N,), specific_force_b (3,))``."""
    f = x[S.F(n_rotors)]
    tau = (terms.tau_m_s if terms.tau_m_down_s is None
           else ca.if_else(u < f, terms.tau_m_down_s, terms.tau_m_s))
    f_dot = motor_lag(f, u, tau)
    rigid, sf_b = rigid_body_rates(x, f, *rotor_speeds(f, f_dot, terms), terms, env)
    return ca.vertcat(rigid, f_dot), sf_b


def numeric_rhs(terms_of: Callable[[ca.SX], ModelTerms], n_params: int, n_rotors: int,
                name: str = "model_rhs") -> ca.Function:
    """The numpy evaluation of :func:`rhs`: ``fn(x, u, wind_w, force_w, moment_b, eff, p) ->
    (x_dot, specific_force_b)`` with the coefficients unpacked from ``p`` by ``terms_of``.

    Call it with numpy arrays (one state) or ``fn.map(n)`` for a batch of columns.
    """
    x, u = ca.SX.sym("x", S.state_size(n_rotors)), ca.SX.sym("u", n_rotors)
    wind, force, moment, eff = (ca.SX.sym(s, k) for s, k in
                                (("wind", 3), ("force", 3), ("moment", 3), ("eff", n_rotors)))
    p = ca.SX.sym("p", n_params)
    xd, sf = rhs(x, u, terms_of(p), n_rotors, Environment(wind, force, moment, eff))
    return ca.Function(name, [x, u, wind, force, moment, eff, p], [xd, sf])
