"""Least squares core: HAC meat, fixed-b critical value, bootstrap, Huber, bounds, groups."""

from __future__ import annotations

import numpy as np
import pytest

from spinid.identify.identifiability import GroupSpec, assess_groups
from spinid.identify.regression import fit_linear, fixed_b_critical_value, hac_meat


def direct_meat(u, L):
    m = u.T @ u
    for lag in range(1, L + 1):
        g = u[lag:].T @ u[:-lag]
        m += (1 - lag / (L + 1)) * (g + g.T)
    return m


def test_fft_hac_meat_equals_the_lag_sum_per_segment():
    rng = np.random.default_rng(0)
    u = rng.standard_normal((700, 3)).cumsum(0) * 0.05 + rng.standard_normal((700, 3))
    got = hac_meat(u, [slice(0, 300), slice(300, 700)], [25, 40])
    want = direct_meat(u[:300], 25) + direct_meat(u[300:], 40)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)


def test_fixed_b_critical_value():
    assert fixed_b_critical_value(0.0) == pytest.approx(1.959964)
    assert fixed_b_critical_value(0.1) == pytest.approx(2.2611, abs=1e-3)


def ar1(rng, n, rho, size=1):
    e = rng.standard_normal((n, size))
    x = np.empty_like(e)
    x[0] = e[0] / np.sqrt(1 - rho**2)
    for k in range(1, n):
        x[k] = rho * x[k - 1] + e[k]
    return x


def test_hac_interval_covers_with_autocorrelated_errors_where_iid_does_not():
    """Mean of an AR(1) series (rho 0.9): fixed-b HAC intervals cover ~95 %, the i.i.d. ones
    (bandwidth 0) far less."""
    rng = np.random.default_rng(1)
    hits_hac, hits_iid = [], []
    for _ in range(200):
        y = ar1(rng, 600, 0.9)[:, 0]
        for frac, hits in ((0.1, hits_hac), (1e-9, hits_iid)):
            f = fit_linear(np.ones((600, 1)), y, bandwidth_fraction=frac)
            lo, hi = f.ci95()
            hits.append(lo[0, 0] <= 0.0 <= hi[0, 0])
    assert 0.90 <= np.mean(hits_hac) <= 0.99
    assert np.mean(hits_iid) < 0.7


def test_bootstrap_is_deterministic_and_close_to_hac():
    rng = np.random.default_rng(2)
    X = np.column_stack([np.ones(800), np.sin(np.arange(800) / 30.0)])
    y = X @ [0.5, -1.0] + ar1(rng, 800, 0.8)[:, 0]
    a = fit_linear(X, y, uncertainty="bootstrap", seed=4)
    b = fit_linear(X, y, uncertainty="bootstrap", seed=4)
    np.testing.assert_array_equal(a.cov, b.cov)
    assert "moving-block bootstrap" in a.uncertainty
    hac = fit_linear(X, y)
    np.testing.assert_allclose(a.stderr, hac.stderr, rtol=0.5)


def test_huber_ignores_gross_outliers_and_bounds_hold():
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, 500)
    y = 2.0 * x + 0.05 * rng.standard_normal(500)
    y[::25] += 30.0
    X = x[:, None]
    assert abs(fit_linear(X, y).coef[0, 0] - 2.0) > 0.1
    hub = fit_linear(X, y, loss="huber")
    assert hub.coef[0, 0] == pytest.approx(2.0, abs=0.02) and "Huber" in hub.uncertainty
    neg = fit_linear(X, -y, lower=np.array([[0.0]]))
    assert neg.coef[0, 0] == pytest.approx(0.0, abs=1e-6) and "sign-constrained" in \
        neg.uncertainty


def test_groups_unexcited_left_out_confounded_kept_but_flagged():
    rng = np.random.default_rng(4)
    n = 2000
    a = rng.standard_normal((n, 2))
    b = a @ [[1.0, 0.2], [0.0, 1.0]] + 0.01 * rng.standard_normal((n, 2))   # ~ collinear
    quiet = 0.01 * rng.standard_normal((n, 1))
    X = np.column_stack([np.ones(n), a, b, quiet])
    groups = [GroupSpec("A", (1, 2), 0.1, "u", ("a1", "a2")),
              GroupSpec("B", (3, 4), 0.1, "u", ("b1", "b2")),
              GroupSpec("Q", (5,), 0.1, "u", ("q",))]
    diags, cols = assess_groups(X, groups, always=(0,))
    assert not diags["Q"].identifiable and "fly segments with more excitation" in \
        diags["Q"].reason
    assert not diags["A"].identifiable and "cannot be separated from B" in diags["A"].reason
    assert not diags["B"].identifiable
    assert cols == [0, 1, 2, 3, 4]                  # A and B stay in the fit, Q is left out
    good, cols = assess_groups(np.column_stack([np.ones(n), a]), groups[:1], always=(0,))
    assert good["A"].identifiable and good["A"].excitation == pytest.approx(1.0, rel=0.1)
