"""The truth plant: the model's right-hand side (:mod:`spinid.model.rhs`) with packed parameters.

State layout :mod:`spinid.model.state` (``[p, q, v, omega, f]``). :func:`rhs_expr` evaluates
:func:`spinid.model.rhs.rhs` (eqs. 5-8, 11) with the coefficients of a flat parameter vector
(:class:`PlantParameters`, :func:`model_terms`) and two extra terms: the yaw-damping law of
:mod:`spinid.model.yaw_damping` as a resisting yaw moment ``D(omega_z)``, and the rotor-level
aerodynamics of :func:`spinid.model.rotor_aero.rotor_level_features` with the coefficients of
an identified model (``spinid fit logs --regressors rotor-aero``; zero unless the truth flies
one); wind, an external force/moment and rotor efficiencies enter as the model's
:class:`~spinid.model.rhs.Environment`.

The same function, evaluated with the *nominal* parameters, gives the controller's model
(:mod:`spinid.sim.indi` uses it for the desired angular acceleration). Parameters are an input
vector, so one compiled library serves every airframe. :func:`truth_parameters` replaces the
yaw row of ``tau_aero`` by the calibrated damping law (see the sign-convention note of
:mod:`spinid.model.yaw_damping`); :func:`model_parameters` keeps an airframe's eq. (8) as is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from spinid.errors import AirframeError
from spinid.model import rotor_aero as ra
from spinid.model.airframe import Airframe
from spinid.model.allocation import GRAVITY_MPS2, allocation_matrix
from spinid.model.rhs import Environment, ModelTerms, numeric_rhs, rhs, rotor_speed_from_thrust
from spinid.model.state import YAW_RATE, Q, W, hover_state, state_size  # noqa: F401 - re-exported
from spinid.model.state import P as P_
from spinid.model.yaw_damping import YawDampingLaw, damping_moment

#: layout of the parameter vector (name, length as a function of the rotor count N)
_PARAM_LAYOUT = (
    ("mass", lambda n: 1), ("inertia", lambda n: 9), ("inertia_inv", lambda n: 9),
    ("allocation", lambda n: 4 * n), ("spin_dirs", lambda n: n), ("k_t", lambda n: 1),
    ("rotor_inertia", lambda n: 1), ("tau_m", lambda n: 1), ("drag", lambda n: 9),
    ("c", lambda n: 3), ("A_v", lambda n: 9), ("B_omega", lambda n: 9), ("yaw_law", lambda n: 4),
    ("gravity", lambda n: 1), ("rotor_positions", lambda n: 3 * n),
    ("rotor_aero", lambda n: len(ROTOR_AERO_TERMS) + n), ("tau_m_down", lambda n: 1),
)
#: the rotor-level coefficients of the parameter vector (then ``dk_t_1 .. dk_t_N``)
ROTOR_AERO_TERMS = ra.FORCE_TERMS + ra.MOMENT_TERMS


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


@dataclass(frozen=True)
class PlantParameters:
    """Numeric plant parameters (one side of the truth/nominal pair), packed by :meth:`vector`.

    Matrices are [row-major] numpy arrays; ``yaw_law`` is ``(a, b, k, n)`` of
    :class:`~spinid.model.yaw_damping.YawDampingLaw` (all zero: no yaw damping);
    ``rotor_positions_m`` ``(N, 3)`` the hub positions; ``rotor_aero`` the coefficients of
    :data:`ROTOR_AERO_TERMS` and ``dk_t_1 .. dk_t_N`` (``None``: all zero);
    ``tau_m_down_s`` the motor's spin-down time constant (``None``: ``tau_m_s``, symmetric).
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
    rotor_positions_m: np.ndarray
    gravity: float = GRAVITY_MPS2
    rotor_aero: np.ndarray | None = None
    tau_m_down_s: float | None = None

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
            np.asarray(self.rotor_positions_m, dtype=float).ravel("F"),
            np.zeros(len(ROTOR_AERO_TERMS) + self.n_rotors) if self.rotor_aero is None
            else self.rotor_aero,
            [self.tau_m_s if self.tau_m_down_s is None else self.tau_m_down_s],
        ]
        vec = np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts])
        assert vec.size == n_params(self.n_rotors)
        return vec


def _law_tuple(law: YawDampingLaw | None) -> tuple[float, float, float, float]:
    return (0.0, 0.0, 0.0, 1.0) if law is None else law.coefficients()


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
        rotor_positions_m=np.asarray(af.rotor_positions_m, dtype=float),
    )


def rotor_aero_vector(coefficients: Mapping[str, float], n_rotors: int) -> np.ndarray:
    """The ``rotor_aero`` block of the parameter vector from named coefficients
    (:data:`ROTOR_AERO_TERMS`, ``dk_t_i``); absent names are zero, unknown names an error."""
    names = (*ROTOR_AERO_TERMS, *(f"dk_t_{i + 1}" for i in range(n_rotors)))
    unknown = set(coefficients) - set(names)
    if unknown:
        raise AirframeError(f"rotor-level terms {', '.join(sorted(unknown))} cannot be flown "
                            f"by the truth plant (it has {', '.join(names)})")
    return np.array([float(coefficients.get(k, 0.0)) for k in names])


def truth_parameters(af: Airframe, yaw_law: YawDampingLaw,
                     rotor_aero: Mapping[str, float] | None = None,
                     spin_down_ratio: float = 1.0) -> PlantParameters:
    """Truth parameters: ``af`` with the yaw row of ``tau_aero`` (``c_z``, ``A_v[z, :]``,
    ``B_omega[z, :]``) replaced by the calibrated damping law ``D(omega_z)``, plus the
    rotor-level terms ``rotor_aero`` (named coefficients, :func:`rotor_aero_vector`) and a
    spin-down time constant ``spin_down_ratio`` times the spin-up one (eq. 11)."""
    p = model_parameters(af, yaw_law)
    if rotor_aero:
        p = replace(p, rotor_aero=rotor_aero_vector(rotor_aero, af.n_rotors))
    if spin_down_ratio != 1.0:
        p = replace(p, tau_m_down_s=spin_down_ratio * p.tau_m_s)
    p.c[2] = 0.0
    p.A_v[2, :] = 0.0
    p.B_omega[2, :] = 0.0
    return p


# ----------------------------------------------------------------------------- symbolic


def _unpack(p: ca.SX, n: int) -> dict[str, ca.SX]:
    shapes = {"inertia": (3, 3), "inertia_inv": (3, 3), "allocation": (4, n), "drag": (3, 3),
              "A_v": (3, 3), "B_omega": (3, 3), "rotor_positions": (n, 3)}
    out = {}
    for name, _ in _PARAM_LAYOUT:
        block = p[param_slice(name, n)]
        out[name] = ca.reshape(block, *shapes[name]) if name in shapes else block
    return out


def model_terms(p: ca.SX, n: int) -> ModelTerms:
    """The model coefficients of a packed plant vector, with the yaw-damping law
    ``[0, 0, D(omega_z)]`` as an extra resisting moment."""
    P = _unpack(p, n)

    def yaw_damping(x_rigid, f, v_b, terms):
        return None, ca.vertcat(0, 0, damping_moment(x_rigid[YAW_RATE], P["yaw_law"], ca))

    def rotor_aero(x_rigid, f, v_b, terms):
        """The identified rotor-level wrench, resisted (subtracted) like the drag: minus the
        body force over the mass and minus the moment."""
        coef = P["rotor_aero"]
        omega = x_rigid[W]
        speeds = [rotor_speed_from_thrust(f[i], P["k_t"], ca) for i in range(n)]
        positions = [[P["rotor_positions"][i, k] for k in range(3)] for i in range(n)]
        per_term = ra.rotor_level_features(tuple(v_b[k] for k in range(3)),
                                           tuple(omega[k] for k in range(3)), speeds, positions)
        force, moment = ca.DM.zeros(3), ca.DM.zeros(3)
        for j, name in enumerate(ROTOR_AERO_TERMS):
            f_j, m_j = per_term[name]
            force += coef[j] * ca.vertcat(*f_j)
            moment += coef[j] * ca.vertcat(*m_j)
        for i in range(n):
            force += coef[len(ROTOR_AERO_TERMS) + i] * ca.vertcat(
                *ra.rotor_thrust_force(speeds[i]))
        return -force / P["mass"], -moment

    return ModelTerms(
        mass_kg=P["mass"], inertia=P["inertia"], inertia_inv=P["inertia_inv"],
        allocation=P["allocation"], spin_directions=P["spin_dirs"], k_t=P["k_t"],
        rotor_inertia=P["rotor_inertia"], tau_m_s=P["tau_m"], drag_over_mass=P["drag"],
        c=P["c"], A_v=P["A_v"], B_omega=P["B_omega"], gravity=P["gravity"],
        extra=(yaw_damping, rotor_aero), tau_m_down_s=P["tau_m_down"])


def rhs_expr(x: ca.SX, u: ca.SX, wind_w: ca.SX, force_w: ca.SX, moment_b: ca.SX, eff: ca.SX,
             p: ca.SX, n: int) -> tuple[ca.SX, ca.SX]:
    """:func:`spinid.model.rhs.rhs` with the coefficients of the packed vector ``p``;
    returns ``(x_dot, specific_force_b)``."""
    return rhs(x, u, model_terms(p, n), n, Environment(wind_w, force_w, moment_b, eff))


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
    return ca.vertcat(xn[P_], xn[Q] / ca.norm_2(xn[Q]), xn[Q.stop:])


def rhs_function(n: int) -> ca.Function:
    """``plant_rhs(x, u, wind_w, force_w, moment_b, eff, p) -> (x_dot, sf_b)``: the numpy
    evaluation of the model's right-hand side with a packed plant vector ``p``."""
    return numeric_rhs(lambda p: model_terms(p, n), n_params(n), n, "plant_rhs")
