"""The right-hand side of eqs. (5)-(8) with the motor lag of eq. (11), written once in casadi.

:func:`rigid_body_rates` is the one function every backend calls: the truth plant
(:mod:`spinid.sim.plant`, compiled into the simulator's inner loop), the NMPC's prediction model
(:mod:`spinid.sim.nmpc_codegen`), the INDI's desired angular acceleration
(:mod:`spinid.sim.indi`) and, through :func:`numeric_rhs`, every numpy caller (tests,
benchmarks). State layout :mod:`spinid.model.state`; the equations:

* ``p_dot = v``; ``q_dot = 1/2 q ⊗ [0, omega]`` (eq. 6);
* ``v_dot = R (F/m e3 - (D/m) v_B - d_B + R^T F_ext / m) - g e3`` (eq. 5) with
  ``v_B = R^T (v - w)`` the air-relative body velocity (wind ``w``), ``F_ext`` a world force
  and ``d_B`` the specific force of any extra aerodynamic term;
* ``omega_dot = J^-1 (tau + tau_ip - omega x J omega - tau_aero + tau_ext)`` (eq. 7 as printed,
  full 3x3 ``J`` so products of inertia are in), ``tau_aero = c + A_v v_B + B_omega omega``
  (eq. 8) plus the moments of the extra terms; ``tau_ip = -omega x h_r - h_r_dot`` with
  ``h_r = I_r sum_i d_i varpi_i e3`` and ``varpi_i`` of
  :func:`spinid.model.dynamics.rotor_speed_from_thrust`;
* ``f_dot = (u - f) / tau_m`` (eq. 11); a rotor efficiency ``eta_i`` scales the thrust and
  drag torque a rotor delivers (``M (eta f)``), not its speed.

Adding a physical term means editing :func:`rigid_body_rates` or passing an
:data:`AeroTerm` in :attr:`ModelTerms.extra` (e.g. a rotor-level aerodynamics model).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import casadi as ca

from spinid.model import state as S
from spinid.model.dynamics import rotor_speed_from_thrust, rotor_speed_rate
from spinid.model.rotations import hamilton, rotmat_entries

E3 = ca.DM([0.0, 0.0, 1.0])

#: an extra aerodynamic term: ``term(x_rigid, f, v_air_b, terms) -> (d_b, m_b)``, the body
#: specific force [m/s^2] and moment [N m] it *resists* with (both subtracted, like the drag
#: ``(D/m) v_B`` and ``tau_aero``); either may be ``None``.
AeroTerm = Callable[..., tuple]


def rotmat(q) -> ca.SX:
    """``R(q)`` (body -> world) of a unit quaternion ``[w, x, y, z]`` (casadi)."""
    return ca.vertcat(*[ca.horzcat(*row) for row in rotmat_entries(q[0], q[1], q[2], q[3])])


def quat_rate(q, omega) -> ca.SX:
    """Quaternion kinematics of eq. (6), ``1/2 q ⊗ [0, omega]`` (casadi)."""
    return 0.5 * ca.vertcat(*hamilton((q[0], q[1], q[2], q[3]),
                                      (0.0, omega[0], omega[1], omega[2])))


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


def rotor_momentum(speeds_radps, terms: ModelTerms):
    """Rotor angular momentum ``h_r = I_r sum_i d_i varpi_i e3`` [N m s] in B (``tau_ip`` of
    eq. 7); with rotor accelerations instead of speeds, its rate ``h_r_dot``."""
    return terms.rotor_inertia * ca.dot(terms.spin_directions, speeds_radps) * E3


def rigid_body_rates(x, thrusts_n, thrust_rates_n_s, terms: ModelTerms,
                     env: Environment = NO_ENVIRONMENT):
    """``d/dt [p, q, v, omega]`` of eqs. (5)-(8) and the body specific force.

    Parameters
    ----------
    x : casadi vector
        State; only its rigid-body part (:data:`spinid.model.state.RIGID`) is read.
    thrusts_n, thrust_rates_n_s : casadi vectors (N,)
        Rotor thrusts ``f`` [N] and their rates [N/s] (eq. 11 or its exact solution).
    terms, env : :class:`ModelTerms`, :class:`Environment`

    Returns
    -------
    ``(x_rigid_dot (13,), specific_force_b (3,))``; the specific force ``R^T (v_dot + g e3)``
    is what an ideal accelerometer at the centre of mass reads.
    """
    q, v, w = x[S.Q], x[S.V], x[S.W]
    R = rotmat(q)
    v_b = R.T @ (v if env.wind_w is None else v - env.wind_w)
    f_eff = thrusts_n if env.efficiency is None else env.efficiency * thrusts_n
    wrench = terms.allocation @ f_eff
    thrust, tau = wrench[0], wrench[1:4]
    speed = rotor_speed_from_thrust(thrusts_n, terms.k_t, ca)
    h_r = rotor_momentum(speed, terms)
    h_r_dot = rotor_momentum(rotor_speed_rate(thrust_rates_n_s, speed, terms.k_t), terms)
    tau_ip = -ca.cross(w, h_r) - h_r_dot
    tau_aero = aero_residual(v_b, w, terms)
    sf_b = thrust / terms.mass_kg * E3 - terms.drag_over_mass @ v_b
    for term in terms.extra:
        d_b, m_b = term(x[S.RIGID], thrusts_n, v_b, terms)
        if d_b is not None:
            sf_b = sf_b - d_b
        if m_b is not None:
            tau_aero = tau_aero + m_b
    net = tau + tau_ip - ca.cross(w, terms.inertia @ w) - tau_aero
    if env.moment_b is not None:
        net = net + env.moment_b
    if env.force_w is not None:
        sf_b = sf_b + R.T @ env.force_w / terms.mass_kg
    w_dot = terms.inertia_inv @ net
    v_dot = R @ sf_b - terms.gravity * E3
    return ca.vertcat(v, quat_rate(q, w), v_dot, w_dot), sf_b


def motor_lag(thrusts_n, commands_n, tau_m_s):
    """First-order rotor response of eq. (11): ``f_dot = (u - f) / tau_m``."""
    return (commands_n - thrusts_n) / tau_m_s


def motor_lag_response(thrusts0_n, commands_n, t_s, tau_m_s):
    """Eq. (11) solved for a held command: ``f(t) = u + (f_0 - u) exp(-t / tau_m)`` and its
    rate ``f_dot(t)``."""
    decay = ca.exp(-t_s / tau_m_s)
    return commands_n + (thrusts0_n - commands_n) * decay, \
        (commands_n - thrusts0_n) * (decay / tau_m_s)


def rhs(x, u, terms: ModelTerms, n_rotors: int, env: Environment = NO_ENVIRONMENT):
    """``x_dot`` of the full state (eqs. 5-8, 11) for thrust commands ``u`` and the body
    specific force: ``(x_dot (13 + N,), specific_force_b (3,))``."""
    f = x[S.F(n_rotors)]
    f_dot = motor_lag(f, u, terms.tau_m_s)
    rigid, sf_b = rigid_body_rates(x, f, f_dot, terms, env)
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
