"""The truth plant: eqs. (5)-(8) and (11) as one casadi expression, compiled for speed.

State ``x = [p (3), q (4, w first), v (3), omega (3), f (N)]``: world position [m], attitude
body -> world, world velocity [m/s], body rate [rad/s] and the rotors' thrust state [N]
(first-order lag of eq. 11 towards the saturated command ``u``). The right-hand side is

* ``p_dot = v``; ``q_dot = 1/2 q ⊗ [0, omega]`` (eq. 6);
* ``v_dot = F/m R e3 - R (D/m) R^T (v - w) - g e3 + F_ext/m`` (eq. 5, drag on the air-relative
  velocity ``v - w`` with wind ``w``; ``F_ext`` a world force such as a push);
* ``J omega_dot = tau + tau_ip - omega x J omega - tau_aero + tau_ext`` (eq. 7 as printed),
  ``tau_aero = c + A_v v_B + B_omega omega + [0, 0, D(omega_z)]`` (eq. 8 plus the yaw damping
  law of :mod:`spinid.model.yaw_damping`), ``tau_ip = -omega x h_r - h_r_dot`` with the
  rotors' angular momentum ``h_r = I_r sum d_i varpi_i e3`` and ``varpi_i = sqrt(f_i / k_t)``;
* ``f_dot = (u - f) / tau_m`` (eq. 11). A rotor efficiency ``eta_i`` in [0, 1] scales the thrust
  and drag torque a rotor actually delivers (a blade strike), not its speed.

The same function, evaluated with the *nominal* parameters, gives the controller's model
(:mod:`spinid.sim.indi` uses it for the desired angular acceleration). Parameters are an input
vector, so one compiled library serves every airframe. :func:`truth_parameters` replaces the
yaw row of ``tau_aero`` by the calibrated damping law (see the sign-convention note of
:mod:`spinid.model.yaw_damping`); :func:`model_parameters` keeps an airframe's eq. (8) as is.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from spinid.errors import AirframeError
from spinid.model.airframe import Airframe
from spinid.model.allocation import GRAVITY_MPS2, allocation_matrix
from spinid.model.yaw_damping import YawDampingLaw

#: layout of the parameter vector (name, length as a function of the rotor count N)
_PARAM_LAYOUT = (
    ("mass", lambda n: 1), ("inertia", lambda n: 9), ("inertia_inv", lambda n: 9),
    ("allocation", lambda n: 4 * n), ("spin_dirs", lambda n: n), ("k_t", lambda n: 1),
    ("rotor_inertia", lambda n: 1), ("tau_m", lambda n: 1), ("drag", lambda n: 9),
    ("c", lambda n: 3), ("A_v", lambda n: 9), ("B_omega", lambda n: 9), ("yaw_law", lambda n: 4),
    ("gravity", lambda n: 1),
)


def n_params(n_rotors: int) -> int:
    """Length of the plant parameter vector for ``n_rotors`` rotors."""
    return sum(size(n_rotors) for _, size in _PARAM_LAYOUT)


def param_slice(name: str, n_rotors: int) -> slice:
    """Where parameter ``name`` sits in the packed vector."""
    i = 0
    for key, size in _PARAM_LAYOUT:
        if key == name:
            return slice(i, i + size(n_rotors))
        i += size(n_rotors)
    raise KeyError(name)


def state_size(n_rotors: int) -> int:
    """``13 + N``: p, q, v, omega and the rotor thrusts."""
    return 13 + n_rotors


@dataclass(frozen=True)
class PlantParameters:
    """Numeric plant parameters (one side of the truth/nominal pair), packed by :meth:`vector`.

    Matrices are [row-major] numpy arrays; ``yaw_law`` is ``(a, b, k, n)`` of
    :class:`~spinid.model.yaw_damping.YawDampingLaw` (all zero: no yaw damping).
    """

    mass_kg: float
    inertia_kg_m2: np.ndarray
    allocation: np.ndarray
    spin_directions: np.ndarray
    k_t: float
    rotor_inertia_kg_m2: float
    tau_m_s: float
    drag_over_mass: np.ndarray
    c: np.ndarray
    A_v: np.ndarray
    B_omega: np.ndarray
    yaw_law: tuple[float, float, float, float]
    gravity: float = GRAVITY_MPS2

    @property
    def n_rotors(self) -> int:
        """Number of rotors N."""
        return int(self.allocation.shape[1])

    def vector(self) -> np.ndarray:
        """The flat parameter vector in :data:`_PARAM_LAYOUT` order (column-major matrices,
        as casadi reshapes)."""
        J = np.asarray(self.inertia_kg_m2, dtype=float)
        parts = [
            [self.mass_kg], J.ravel("F"), np.linalg.inv(J).ravel("F"),
            np.asarray(self.allocation, dtype=float).ravel("F"), self.spin_directions,
            [self.k_t], [self.rotor_inertia_kg_m2], [self.tau_m_s],
            np.asarray(self.drag_over_mass, dtype=float).ravel("F"), self.c,
            np.asarray(self.A_v, dtype=float).ravel("F"),
            np.asarray(self.B_omega, dtype=float).ravel("F"), self.yaw_law, [self.gravity],
        ]
        vec = np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts])
        assert vec.size == n_params(self.n_rotors)
        return vec


def _law_tuple(law: YawDampingLaw | None) -> tuple[float, float, float, float]:
    if law is None:
        return (0.0, 0.0, 0.0, 1.0)
    return (law.a_n_m, law.b_n_m_s, law.k, law.n)


def _k_t(af: Airframe) -> float:
    if af.thrust_coefficient_n_s2 is None:
        raise AirframeError(f"{af.source}: rotors.thrust_coefficient_n_s2 is needed to simulate "
                         "rotor speeds")
    return float(af.thrust_coefficient_n_s2)


def model_parameters(af: Airframe, yaw_law: YawDampingLaw | None = None) -> PlantParameters:
    """Parameters of ``af`` with its eq. (8) residual as given (missing parts zero) and an
    optional extra yaw damping law."""
    c, A_v, B_omega = af.aero.residual_or_zero()
    return PlantParameters(
        mass_kg=af.mass_kg, inertia_kg_m2=np.asarray(af.inertia_kg_m2, dtype=float),
        allocation=allocation_matrix(af), spin_directions=np.asarray(af.rotor_spin_directions),
        k_t=_k_t(af), rotor_inertia_kg_m2=float(af.rotor_inertia_kg_m2 or 0.0),
        tau_m_s=af.motor_time_constant_s, drag_over_mass=af.aero.drag_or_zero(),
        c=np.array(c, dtype=float), A_v=np.array(A_v, dtype=float),
        B_omega=np.array(B_omega, dtype=float), yaw_law=_law_tuple(yaw_law),
    )


def truth_parameters(af: Airframe, yaw_law: YawDampingLaw) -> PlantParameters:
    """Truth parameters: ``af`` with the yaw row of ``tau_aero`` (``c_z``, ``A_v[z, :]``,
    ``B_omega[z, :]``) replaced by the calibrated damping law ``D(omega_z)``."""
    p = model_parameters(af, yaw_law)
    p.c[2] = 0.0
    p.A_v[2, :] = 0.0
    p.B_omega[2, :] = 0.0
    return p


# ----------------------------------------------------------------------------- symbolic


def _unpack(p: ca.SX, n: int) -> dict[str, ca.SX]:
    shapes = {"inertia": (3, 3), "inertia_inv": (3, 3), "allocation": (4, n), "drag": (3, 3),
              "A_v": (3, 3), "B_omega": (3, 3)}
    out = {}
    for name, _ in _PARAM_LAYOUT:
        block = p[param_slice(name, n)]
        out[name] = ca.reshape(block, *shapes[name]) if name in shapes else block
    return out


def rotmat(q: ca.SX) -> ca.SX:
    """``R(q)`` (body -> world) of a unit quaternion ``[w, x, y, z]`` (casadi)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def _quat_rate(q: ca.SX, w: ca.SX) -> ca.SX:
    """``1/2 q ⊗ [0, w]`` (eq. 6)."""
    return 0.5 * ca.vertcat(
        -q[1] * w[0] - q[2] * w[1] - q[3] * w[2],
        q[0] * w[0] + q[2] * w[2] - q[3] * w[1],
        q[0] * w[1] - q[1] * w[2] + q[3] * w[0],
        q[0] * w[2] + q[1] * w[1] - q[2] * w[0],
    )


def yaw_damping_expr(omega_z: ca.SX, law: ca.SX) -> ca.SX:
    """``D(omega_z) = sign (a + b |w| + k |w|^n)``, the casadi twin of
    :meth:`YawDampingLaw.torque` (equality is tested)."""
    mag = ca.fabs(omega_z)
    return ca.sign(omega_z) * (law[0] + law[1] * mag + law[2] * mag ** law[3])


def rhs_expr(x: ca.SX, u: ca.SX, wind_w: ca.SX, force_w: ca.SX, moment_b: ca.SX, eff: ca.SX,
             p: ca.SX, n: int) -> tuple[ca.SX, ca.SX]:
    """State derivative and body specific force of the plant (module docstring).

    Returns ``(x_dot, specific_force_b)``; ``specific_force_b = R^T (v_dot + g e3)``, what an
    ideal accelerometer at the centre of mass reads.
    """
    P = _unpack(p, n)
    q, v, w, f = x[3:7], x[7:10], x[10:13], x[13:13 + n]
    R = rotmat(q)
    v_b = R.T @ (v - wind_w)
    f_eff = eff * f
    wrench = P["allocation"] @ f_eff
    thrust, tau = wrench[0], wrench[1:4]
    f_dot = (u - f) / P["tau_m"]
    speed = ca.sqrt(ca.fmax(f, 1e-9) / P["k_t"])
    speed_dot = f_dot / (2.0 * P["k_t"] * speed)
    e3 = ca.DM([0.0, 0.0, 1.0])
    h_r = P["rotor_inertia"] * ca.dot(P["spin_dirs"], speed) * e3
    h_r_dot = P["rotor_inertia"] * ca.dot(P["spin_dirs"], speed_dot) * e3
    tau_ip = -ca.cross(w, h_r) - h_r_dot
    tau_aero = P["c"] + P["A_v"] @ v_b + P["B_omega"] @ w
    tau_aero[2] += yaw_damping_expr(w[2], P["yaw_law"])
    J = P["inertia"]
    w_dot = P["inertia_inv"] @ (tau + tau_ip - ca.cross(w, J @ w) - tau_aero + moment_b)
    sf_b = thrust / P["mass"] * e3 - P["drag"] @ v_b + R.T @ force_w / P["mass"]
    v_dot = R @ sf_b - P["gravity"] * e3
    return ca.vertcat(v, _quat_rate(q, w), v_dot, w_dot, f_dot), sf_b


def rk4_expr(x: ca.SX, u: ca.SX, dist: tuple[ca.SX, ...], p: ca.SX, n: int,
             h: ca.SX) -> ca.SX:
    """One RK4 step of :func:`rhs_expr` (inputs held) followed by quaternion renormalisation."""
    def f(xx):
        return rhs_expr(xx, u, *dist, p, n)[0]

    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    xn = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.vertcat(xn[0:3], xn[3:7] / ca.norm_2(xn[3:7]), xn[7:])


def rhs_function(n: int) -> ca.Function:
    """``plant_rhs(x, u, wind_w, force_w, moment_b, eff, p) -> (x_dot, sf_b)`` (numeric
    checks and the controller-side model)."""
    x, u = ca.SX.sym("x", state_size(n)), ca.SX.sym("u", n)
    wind, force, moment, eff = (ca.SX.sym(s, k) for s, k in
                                (("wind", 3), ("force", 3), ("moment", 3), ("eff", n)))
    p = ca.SX.sym("p", n_params(n))
    xd, sf = rhs_expr(x, u, wind, force, moment, eff, p, n)
    return ca.Function("plant_rhs", [x, u, wind, force, moment, eff, p], [xd, sf])


def hover_state(position_m, thrusts_n, spin_radps: float = 0.0) -> np.ndarray:
    """Level state at rest at ``position_m`` with rotor thrusts ``thrusts_n`` and yaw rate."""
    x = np.zeros(13 + len(thrusts_n))
    x[0:3] = position_m
    x[3] = 1.0
    x[12] = spin_radps
    x[13:] = thrusts_n
    return x
