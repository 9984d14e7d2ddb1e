"""Simulate-and-recover: D/m (eq. 9) and c, A_v, B_omega (eqs. 8, 10) from noisy flights.

Tolerances (issue 4): D/m within 5 % per diagonal entry; every entry of c, A_v, B_omega within
10 % of the largest entry of its group. Flights are closed-loop, with gusts (process noise),
sensor noise and Savitzky-Golay derivatives of the noisy logged signals
(:mod:`test_identify_synth`).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_identify_synth import PAPER_II, paper_quad_flights, random_aero, simulate

from spinid.identify import DragEstimator, RotationalResidualEstimator, fit_logs
from spinid.model.airframe import AeroCoefficients


def assert_recovered(rep, truth: AeroCoefficients):
    g = rep.groups
    d_hat = np.diag(g["D_over_m"].value)
    d_true = np.diag(truth.drag_over_mass)
    assert np.all(np.abs(d_hat / d_true - 1.0) < 0.05), (d_hat, d_true)
    for name, true in (("c", truth.residual_bias), ("A_v", truth.residual_velocity),
                       ("B_omega", truth.residual_rate)):
        assert g[name].identified, g[name].reason
        worst = np.max(np.abs(g[name].value - true)) / np.max(np.abs(true))
        assert worst < 0.10, (name, worst, g[name].value, true)


@pytest.fixture(scope="module")
def paper_flights():
    """Prototype-II coefficients of Sec. VI-C on a yaw-controllable quad (see
    :func:`test_identify_synth.paper_quad_flights`)."""
    af, tables = paper_quad_flights()
    return af, list(tables)


def test_recovers_the_paper_prototype_II_values(paper_flights):
    af, tables = paper_flights
    blank = af.with_aero(AeroCoefficients())       # the fit must not peek at the truth
    rep = fit_logs(tables, blank)
    assert_recovered(rep, af.aero)
    assert "HAC" in rep.uncertainty()
    assert rep.scores["residual"] > 0.5


def test_recovers_random_coefficients_on_the_passively_spinning_tricopter():
    rng = np.random.default_rng(2024)
    truth = random_aero(rng, PAPER_II)
    af = PAPER_II.with_aero(truth)
    tables = simulate(af, seeds=[11, 12, 13], duration_s=40.0, speed_mps=[2.5, 3.5, 4.5])
    rep = fit_logs(tables, PAPER_II.with_aero(AeroCoefficients()))
    assert_recovered(rep, truth)
    assert rep.allocation.source == "airframe"


def test_full_drag_matrix_and_sign_constraint(paper_flights):
    af, tables = paper_flights
    full = DragEstimator(af, structure="full").fit(tables)
    D = full.drag_.value
    np.testing.assert_allclose(np.diag(D), np.diag(af.aero.drag_over_mass), rtol=0.05)
    assert np.max(np.abs(D - np.diag(np.diag(D)))) < 0.05 * np.max(np.diag(D))
    con = DragEstimator(af, nonnegative=True).fit(tables)
    assert "sign-constrained" in con.drag_.uncertainty
    np.testing.assert_allclose(np.diag(con.drag_.value), np.diag(af.aero.drag_over_mass),
                               rtol=0.05)
    assert full.score(tables) > 0.5


def test_huber_loss_resists_outliers(paper_flights):
    af, tables = paper_flights
    bad = tables[0].copy()
    rng = np.random.default_rng(5)
    rows = rng.choice(len(bad), size=len(bad) // 50, replace=False)
    bad.loc[rows, "omega_dot_b_z_radps2"] += rng.choice([-1, 1], rows.size) * 200.0
    data = [bad, *tables[1:]]
    truth = af.aero.residual_rate
    ols = RotationalResidualEstimator(af).fit(data).groups_["B_omega"].value
    hub = RotationalResidualEstimator(af, loss="huber").fit(data).groups_["B_omega"].value
    err = [np.max(np.abs(b - truth)) / np.max(np.abs(truth)) for b in (ols, hub)]
    assert err[1] < 0.10 < err[0] or err[1] < 0.5 * err[0], err


def test_hover_only_log_cannot_determine_A_v():
    af = PAPER_II.with_aero(random_aero(np.random.default_rng(3), PAPER_II))
    (hover,) = simulate(af, seeds=[21], duration_s=20.0, hover=True)
    rep = fit_logs([hover], PAPER_II.with_aero(AeroCoefficients()))
    out = rep.to_json()
    assert out["A_v"] is None and out["A_v_stderr"] is None
    assert "A_v not identifiable" in out["A_v_reason"] and "m/s" in out["A_v_reason"]
    assert out["D_over_m"] is None and "not identifiable" in out["D_over_m_reason"]
    assert out["B_omega"] is None
    assert out["c"] is not None and "fitted without" in out["c_note"]
    assert "no 2 s block" in rep.selection.note         # the excitation selection fell back
    assert out["spin"] is not None and out["spin"]["omega_z_mean"] > 1.0


def test_ci95_coverage_near_nominal_over_repeated_seeds():
    """40 independent 20 s flights: the fixed-b HAC 95 % intervals of every identified
    coefficient (D/m diagonal, c, A_v, B_omega) cover the truth at about 95 % (measured:
    0.93 pooled; closed-loop feedback of gusts into omega biases B_omega/c slightly)."""
    truth = random_aero(np.random.default_rng(0), PAPER_II)
    af = PAPER_II.with_aero(truth)
    blank = PAPER_II.with_aero(AeroCoefficients())
    tables = simulate(af, seeds=range(100, 140), duration_s=20.0, speed_mps=3.0)
    hits = []
    for tab in tables:
        rep = fit_logs([tab], blank)
        for name, true in (("D_over_m", truth.drag_over_mass), ("c", truth.residual_bias),
                           ("A_v", truth.residual_velocity), ("B_omega", truth.residual_rate)):
            g = rep.groups[name]
            if not g.identified:
                continue
            inside = (g.ci95_low <= true) & (true <= g.ci95_high)
            hits.append(np.diag(inside) if name == "D_over_m" else inside.ravel())
    hits = np.concatenate(hits)
    assert hits.size > 600
    assert 0.88 <= hits.mean() <= 0.99, hits.mean()
