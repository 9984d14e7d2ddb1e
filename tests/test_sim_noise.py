"""Gauss-Markov noise: the AR(1) loop and banded solve equal the recursion; its law holds."""

import math

import numpy as np
import pytest
from scipy.signal import butter, lfilter

from spinid.model.recursion import ar1
from spinid.sim.indi import filter_coefficients
from spinid.sim.noise import gauss_markov


def test_ar1_equals_scipy_lfilter_recursion_with_and_without_start():
    rng = np.random.default_rng(3)
    drive, start, phi = rng.normal(size=(5000, 3)), rng.normal(size=(1, 3)), 0.995
    np.testing.assert_allclose(ar1(drive, phi, start),
                               lfilter([1.0], [1.0, -phi], drive, axis=0, zi=phi * start)[0],
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ar1(drive, phi), lfilter([1.0], [1.0, -phi], drive, axis=0),
                               rtol=1e-12, atol=1e-12)
    assert ar1(np.zeros((0, 3)), phi).shape == (0, 3)


@pytest.mark.parametrize("shape", [(7,), (300, 3), (20_000, 2)])
def test_ar1_loop_equals_the_banded_solve(shape, monkeypatch):
    """Short inputs run as a loop, long ones through LAPACK: the same numbers either way (to
    the last bit here; a LAPACK whose kernels fuse the multiply-add rounds once instead of
    twice, about 1 ulp per step, so the comparison allows rounding)."""
    from spinid.model import recursion

    rng = np.random.default_rng(11)
    drive, phi = rng.normal(size=shape), 0.98
    start = rng.normal(size=(1, *shape[1:]))
    monkeypatch.setattr(recursion, "LOOP_MAX_SAMPLES", drive.size)
    looped = ar1(drive, phi, start)
    monkeypatch.setattr(recursion, "LOOP_MAX_SAMPLES", 0)
    np.testing.assert_allclose(ar1(drive, phi, start), looped, rtol=1e-12, atol=1e-12)


def test_stationary_gauss_markov_has_its_variance_and_correlation_time():
    """Pooled over 400 independent columns of 2000 samples: std sigma and lag-k correlation
    exp(-k dt / tau). Standard errors ~1/sqrt(8e5) ~ 1e-3 for the variance ratio (inflated by
    the correlation, tau/dt = 20 -> ~0.01), tolerances 5 %."""
    sigma, tau, dt = 0.3, 0.02, 1e-3
    y = gauss_markov(np.random.default_rng(7), 2000, 400, sigma, tau, dt)
    assert y.std() == pytest.approx(sigma, rel=0.05)
    assert y[0].std() == pytest.approx(sigma, rel=0.1)              # stationary from the start
    k = 20
    corr = np.mean(y[k:] * y[:-k]) / np.mean(y * y)
    assert corr == pytest.approx(math.exp(-k * dt / tau), abs=0.05)
    cold = gauss_markov(np.random.default_rng(7), 2000, 400, sigma, tau, dt, stationary=False)
    assert cold[0].std() == pytest.approx(sigma * math.sqrt(1 - math.exp(-2 * dt / tau)),
                                          rel=0.1)                  # starts at zero


@pytest.mark.parametrize("cutoff_hz", [1.0, 12.0, 40.0, 120.0, 240.0])
def test_indi_butterworth_coefficients_equal_scipy_design(cutoff_hz):
    b, a = butter(2, cutoff_hz, fs=500.0)
    np.testing.assert_allclose(filter_coefficients(cutoff_hz, 500.0), [*b, *a[1:]],
                               rtol=1e-12, atol=1e-14)


def test_motor_lag_filter_equals_the_zero_order_hold_recursion():
    """Eq. (11) discretised: f[k+1] = a f[k] + (1 - a) u[k], f[0] = f0 (scipy lfilter as the
    reference recursion)."""
    from spinid.model.rhs import motor_lag_filter

    rng = np.random.default_rng(5)
    u, f0, tau, dt = rng.uniform(1.0, 4.0, (400, 3)), np.array([2.0, 2.5, 3.0]), 0.02, 0.002
    a = math.exp(-dt / tau)
    want = lfilter([0.0, 1.0 - a], [1.0, -a], u, axis=0, zi=f0[None, :])[0]
    np.testing.assert_allclose(motor_lag_filter(u, f0, tau, dt), want, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(motor_lag_filter(u[:1], f0, tau, dt), f0[None, :])
    assert motor_lag_filter(u[:0], f0, tau, dt).shape == (0, 3)
