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
(parasitic) drag acts at the centre of mass, ``-c_b |v_B| v_B``.

Every function takes and returns vectors as ``(x, y, z)`` component tuples and uses plain
arithmetic only, so the one formula serves numpy (components are arrays over samples: the
identification's features, :mod:`spinid.identify.features`) and casadi (components are
scalar expressions: the truth plant flying an identified model, :mod:`spinid.sim.plant`).
:func:`rotor_level_features` assembles every term of the rotor-aero library for a coefficient
of one; :func:`components` / :func:`stacked` convert numpy ``(..., 3)`` arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Vec = tuple   #: ``(x, y, z)`` components: numpy arrays (broadcasting) or casadi expressions

#: names of the rotor-level terms (coefficients) :func:`rotor_level_features` returns, in order
FORCE_TERMS = ("k_d", "k_z", "k_h", "c_b")
MOMENT_TERMS = ("k_d_m", "k_z_m", "k_h_m", "k_f")


def components(a: np.ndarray) -> Vec:
    """The ``(x, y, z)`` components of a numpy array ``(..., 3)``."""
    a = np.asarray(a, dtype=float)
    return a[..., 0], a[..., 1], a[..., 2]


def stacked(v: Vec) -> np.ndarray:
    """A numpy array ``(..., 3)`` of numpy components (inverse of :func:`components`)."""
    return np.stack(np.broadcast_arrays(*v), axis=-1).astype(float)


def add(a: Vec, b: Vec) -> Vec:
    """``a + b``."""
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


def scale(s, a: Vec) -> Vec:
    """``s a`` for a scalar (or per-sample) ``s``."""
    return s * a[0], s * a[1], s * a[2]


def cross(a: Vec, b: Vec) -> Vec:
    """``a x b``."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def rotor_air_velocity(v_body: Vec, omega: Vec, position: Sequence[float]) -> Vec:
    """``v_i = v_B + omega x r_i`` [m/s] of the rotor hub at body position ``r_i`` [m]."""
    return add(v_body, cross(omega, tuple(position)))


def in_plane(v: Vec) -> Vec:
    """``v_perp = v - (v . e3) e3``: the component in the rotor disc plane."""
    return v[0], v[1], 0.0 * v[2]


def rotor_drag_force(rotor_speed, v_rotor: Vec) -> Vec:
    """Rotor drag per unit ``k_d`` [N per N s/m/rad]: ``-varpi_i v_i,perp``."""
    return scale(-rotor_speed, in_plane(v_rotor))


def inflow_thrust_force(rotor_speed, v_rotor: Vec) -> Vec:
    """Axial-inflow thrust change per unit ``k_z``: ``-varpi_i v_i,z e3``."""
    zero = 0.0 * v_rotor[2]
    return zero, zero, -rotor_speed * v_rotor[2]


def edgewise_thrust_force(v_rotor: Vec) -> Vec:
    """Translational-lift thrust change per unit ``k_h``: ``|v_i,perp|^2 e3``."""
    zero = 0.0 * v_rotor[2]
    return zero, zero, v_rotor[0] * v_rotor[0] + v_rotor[1] * v_rotor[1]


def hub_moment(rotor_speed, v_rotor: Vec) -> Vec:
    """Flapping (hub) moment per unit ``k_f``: ``-varpi_i e3 x v_i``."""
    zero = 0.0 * v_rotor[2]
    return rotor_speed * v_rotor[1], -rotor_speed * v_rotor[0], zero


def rotor_thrust_force(rotor_speed) -> Vec:
    """Static thrust per unit ``k_t`` [N per N s^2]: ``varpi^2 e3`` (Sec. III-B)."""
    zero = 0.0 * rotor_speed
    return zero, zero, rotor_speed * rotor_speed


def body_quadratic_drag(v_body: Vec) -> Vec:
    """Parasitic body drag per unit ``c_b`` [N per kg/m]: ``-|v_B| v_B``."""
    speed = (v_body[0] * v_body[0] + v_body[1] * v_body[1] + v_body[2] * v_body[2]) ** 0.5
    return scale(-speed, v_body)


def rotor_level_features(v_body: Vec, omega: Vec, rotor_speeds: Sequence,
                         positions: Sequence[Sequence[float]]) -> dict[str, tuple[Vec, Vec]]:
    """Body force [N] and moment [N m] of every rotor-level term for a coefficient of one.

    Parameters
    ----------
    v_body, omega : body air velocity [m/s] and body rate [rad/s], components.
    rotor_speeds : ``varpi_i`` [rad/s] of each rotor (one value or array per rotor).
    positions : rotor hub positions ``r_i`` [m], body frame, one 3-sequence per rotor.

    Returns
    -------
    ``{term: (force, moment)}`` for :data:`FORCE_TERMS` (forces of ``k_d, k_z, k_h`` summed
    over the rotors, ``c_b`` at the centre of mass) and :data:`MOMENT_TERMS` (the moments
    ``sum_i r_i x f_i`` of those per-rotor forces and the hub moment ``k_f``); the other half of
    each pair is zero, and ``dk_t_i`` (per-rotor thrust corrections) is
    :func:`rotor_thrust_force`.
    """
    zero = scale(0.0, v_body)
    force = {"k_d": zero, "k_z": zero, "k_h": zero}
    moment = {"k_d_m": zero, "k_z_m": zero, "k_h_m": zero, "k_f": zero}
    for speed, r in zip(rotor_speeds, positions, strict=True):
        v_i = rotor_air_velocity(v_body, omega, r)
        per_rotor = {"k_d": rotor_drag_force(speed, v_i), "k_z": inflow_thrust_force(speed, v_i),
                     "k_h": edgewise_thrust_force(v_i)}
        for name, f in per_rotor.items():
            force[name] = add(force[name], f)
            moment[f"{name}_m"] = add(moment[f"{name}_m"], cross(tuple(r), f))
        moment["k_f"] = add(moment["k_f"], hub_moment(speed, v_i))
    out = {name: (force[name], zero) for name in ("k_d", "k_z", "k_h")}
    out["c_b"] = (body_quadratic_drag(v_body), zero)
    out.update({name: (zero, moment[name]) for name in MOMENT_TERMS})
    return out
