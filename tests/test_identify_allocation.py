"""Allocation identification when the geometry or the coefficients are unknown."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_identify_synth import PAPER_II, paper_quad_flights, random_aero, simulate

from spinid.errors import IdentificationError
from spinid.identify import FitOptions, fit_logs
from spinid.model.airframe import AeroCoefficients


def test_full_allocation_recovered_from_flight_without_geometry():
    """Quad flown with known M, k_t, I_r; the fit starts from a wrong geometry guess
    (arms 30 % short, spin directions flipped) without k_t or I_r."""
    af, tables = paper_quad_flights()
    guess = dataclasses.replace(af, thrust_coefficient_n_s2=None, rotor_inertia_kg_m2=None,
                                rotor_positions_m=0.7 * af.rotor_positions_m,
                                rotor_spin_directions=-af.rotor_spin_directions,
                                aero=AeroCoefficients())
    rep = fit_logs(list(tables), guess, FitOptions(allocation="full"))
    fit = rep.allocation_fit
    assert rep.allocation.source == "identified"
    assert rep.allocation.thrust_coefficient == pytest.approx(af.thrust_coefficient_n_s2,
                                                              rel=0.01)
    np.testing.assert_allclose(fit.positions_m, af.rotor_positions_m[:, :2], atol=0.005)  # 5 % arm
    np.testing.assert_array_equal(rep.allocation.spin_directions, af.rotor_spin_directions)
    np.testing.assert_allclose(fit.torque_coefficients_m, af.torque_coefficient_m, rtol=0.1)
    assert rep.allocation.rotor_inertia == pytest.approx(af.rotor_inertia_kg_m2, rel=0.2)
    np.testing.assert_allclose(np.diag(rep.drag.value), np.diag(af.aero.drag_over_mass),
                               rtol=0.05)
    out = rep.to_json()["allocation"]
    assert out["source"] == "identified" and len(out["matrix"]) == 4


def test_thrust_coefficient_only_keeps_the_geometry():
    """A yaw-stable truth (the bundled II coefficients have B_omega,zz < 0: this controller's
    flight would spin up without bound and kappa_tau would be a draw of a tumbling flight)."""
    truth = PAPER_II.with_aero(random_aero(np.random.default_rng(51), PAPER_II))
    (tab,) = simulate(truth, seeds=[51], duration_s=20.0, speed_mps=3.0)
    guess = dataclasses.replace(truth, thrust_coefficient_n_s2=None, aero=AeroCoefficients())
    rep = fit_logs([tab], guess, FitOptions(allocation="thrust"))
    assert rep.allocation.thrust_coefficient == pytest.approx(1.5e-6, rel=0.01)
    from spinid.model.allocation import allocation_matrix

    M = allocation_matrix(guess)
    np.testing.assert_array_equal(rep.allocation.matrix[:3], M[:3])   # geometry kept
    kappa = rep.allocation_fit.torque_coefficient     # yaw row: kappa_tau where determined
    assert kappa.determined and abs(kappa.value - guess.torque_coefficient_m) < 4 * kappa.stderr
    np.testing.assert_allclose(rep.allocation.matrix[3], M[3] / M[3, 1] * kappa.value)
    assert rep.allocation.source == "airframe geometry, identified k_t, kappa_tau"
    np.testing.assert_allclose(np.diag(rep.drag.value), np.diag(truth.aero.drag_over_mass),
                               rtol=0.05)
    with pytest.raises(IdentificationError, match="thrust_coefficient_n_s2 .* is unknown"):
        fit_logs([tab], guess, FitOptions(allocation="airframe"))
