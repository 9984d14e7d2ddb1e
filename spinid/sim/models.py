"""Truth and nominal airframes: the model mismatch INDI exists for, set on purpose.

The **truth** is what the plant integrates: an airframe file (mass, inertia, geometry,
``kappa_tau``, ``tau_m``, bounds) plus aerodynamic coefficients, with the yaw row of
``tau_aero`` replaced by the calibrated yaw damping law (:func:`spinid.sim.plant.truth_parameters`).
:func:`truth_airframe` gives a prototype the paper's identified prototype-II coefficients
when its file has none (the paper identifies prototype II only; the three share hardware).

The **nominal** is what the controller (NMPC and INDI) believes. The documented default
mismatch (:func:`nominal_airframe`) is:

1. roll-pitch rotational residual unknown: ``c_xy``, ``A_v[x:y, :]``, ``B_omega[x:y, :]``
   are zero in the nominal (the NMPC predicts a rigid body with drag; INDI takes up the rest);
2. yaw row: the calibrated damping law linearised at the passive spin rate ``Omega_0``,
   ``tau_aero,z = D(Omega_0) - D'(Omega_0) Omega_0 + D'(Omega_0) omega_z`` (eq. 8 form);
3. inertia 10 % low, ``J_nom = 0.9 J`` (CAD models miss cables, straps, the battery);
4. everything else (mass, geometry, ``kappa_tau``, ``tau_m``, ``k_t``, ``D/m``) exact.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from spinid.config import DEFAULT_AIRFRAME
from spinid.model.airframe import AeroCoefficients, Airframe, load_airframe
from spinid.model.allocation import residual_yaw_torque
from spinid.model.yaw_damping import YawDampingLaw

NOMINAL_INERTIA_SCALE = 0.9


def has_aero(af: Airframe) -> bool:
    """True when any aerodynamic coefficient is present."""
    a = af.aero
    return any(x is not None for x in (a.drag_over_mass, a.residual_bias, a.residual_velocity,
                                       a.residual_rate))


def truth_airframe(af: Airframe, aero_source: str = DEFAULT_AIRFRAME) -> Airframe:
    """``af`` itself when it carries aero coefficients, else ``af`` with those of
    ``aero_source`` (a prototype name or airframe TOML)."""
    return af if has_aero(af) else af.with_aero(load_airframe(aero_source).aero)


def passive_rate(af: Airframe, law: YawDampingLaw) -> float:
    """Steady hover spin rate [rad/s]: ``D(Omega) = tau_z_res`` (eq. 3)."""
    return float(law.steady_rate(residual_yaw_torque(af)))


def nominal_airframe(truth: Airframe, law: YawDampingLaw,
                     inertia_scale: float = NOMINAL_INERTIA_SCALE) -> Airframe:
    """The controller's model of ``truth`` with the documented mismatch (module docstring)."""
    omega0 = passive_rate(truth, law)
    slope = law.slope(omega0) if omega0 != 0.0 else law.b_n_m_s
    bias = np.array([0.0, 0.0, float(law.torque(omega0)) - slope * omega0])
    rate = np.zeros((3, 3))
    rate[2, 2] = slope
    aero = AeroCoefficients(drag_over_mass=truth.aero.drag_over_mass, residual_bias=bias,
                            residual_velocity=np.zeros((3, 3)), residual_rate=rate)
    return dataclasses.replace(truth, inertia_kg_m2=inertia_scale * truth.inertia_kg_m2,
                               aero=aero, name=f"{truth.name} (nominal)")
