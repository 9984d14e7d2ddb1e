import dataclasses

import casadi as ca
import numpy as np
import pytest

from spinid.model import dynamics as dyn
from spinid.model.airframe import load_airframe
from spinid.model.allocation import GRAVITY_MPS2, allocation_matrix, hover_thrusts
from spinid.model.rhs import motor_lag, quat_rate, rigid_body_rates
from spinid.model.rotations import (
    quat_from_axis_angle,
    quat_multiply,
    quat_normalize,
    quat_to_rotmat,
    rotmat_to_quat,
)


def _terms(af, **kw):
    return dyn.numeric_terms(mass_kg=af.mass_kg, inertia=af.inertia_kg_m2,
                             allocation=allocation_matrix(af),
                             spin_directions=af.rotor_spin_directions,
                             rotor_inertia=af.rotor_inertia_kg_m2, **kw)


def test_hover_wrench_gives_zero_acceleration():
    af = load_airframe("II")
    terms = _terms(af, drag_over_mass=np.diag([0.3, 0.3, 0.1]))
    acc, _, _ = dyn.rates(terms, np.array([[1.0, 0, 0, 0]]), np.zeros((1, 3)), np.zeros((1, 3)),
                          hover_thrusts(af)[None])
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)
    np.testing.assert_allclose(dyn.body_wrench(terms.allocation, hover_thrusts(af)[None])[1][0, :2],
                               0.0, atol=1e-12)


def test_drag_residual_recovers_drag_times_body_velocity():
    rng = np.random.default_rng(0)
    q = quat_normalize(rng.normal(size=(50, 4)))
    v = rng.normal(size=(50, 3)) * 3
    f = rng.uniform(2, 5, (50, 3))
    D = np.diag([0.307, 0.325, 0.145])
    af = load_airframe("II")
    terms = _terms(af, drag_over_mass=D)
    acc, _, f_b = dyn.rates(terms, q, v, np.zeros((50, 3)), f)
    F, _ = dyn.body_wrench(terms.allocation, f)
    v_b = np.einsum("nji,nj->ni", quat_to_rotmat(q), v)
    np.testing.assert_allclose(dyn.drag_residual(terms, q, acc, F), v_b @ D.T, atol=1e-12)
    # the IMU reads the body specific force
    np.testing.assert_allclose(np.einsum("nij,nj->ni", quat_to_rotmat(q), f_b),
                               acc + GRAVITY_MPS2 * np.array([0, 0, 1]), atol=1e-12)


def test_rotor_inertia_moment_hand_computed():
    # omega = (1, 2, 3) rad/s, rotors d = (+1, -1, -1), speeds (1000, 1100, 1200) rad/s,
    # accelerations (10, -20, 30) rad/s^2, I_r = 2e-5 kg m^2.
    # h_z = 2e-5 (1000 - 1100 - 1200) = -0.026 N m s; h_dot_z = 2e-5 (10 + 20 - 30) = 0
    # omega x h = (2 h_z, -1 h_z, 0) = (-0.052, 0.026, 0)  ->  tau_ip = (0.052, -0.026, 0)
    terms = dyn.numeric_terms(allocation=np.zeros((4, 3)), spin_directions=[1.0, -1, -1],
                              rotor_inertia=2e-5)
    tau_ip = dyn.rotor_inertia_moment(terms, np.array([[1.0, 2.0, 3.0]]),
                                      np.array([[1000, 1100, 1200.0]]),
                                      np.array([[10.0, -20.0, 30.0]]))
    np.testing.assert_allclose(tau_ip[0], [0.052, -0.026, 0.0], atol=1e-15)
    # spin-up reaction: accelerating rotor 1 (CCW) pushes the body clockwise (-z)
    tau_ip = dyn.rotor_inertia_moment(terms, np.zeros((1, 3)), np.zeros((1, 3)),
                                      np.array([[100.0, 0, 0]]))
    np.testing.assert_allclose(tau_ip[0], [0, 0, -2e-3], atol=1e-15)


def test_gyroscopic_term_hand_computed():
    J = np.diag([5.90e-3, 5.43e-3, 4.65e-3])
    w = np.array([[1.0, 2.0, 3.0]])
    # J w = (5.90, 10.86, 13.95) e-3; w x Jw = (2*13.95 - 3*10.86, 3*5.90 - 1*13.95,
    #        1*10.86 - 2*5.90) e-3 = (-4.68, 3.75, -0.94) e-3; eq. (10) at rest: -w x Jw
    terms = dyn.numeric_terms(inertia=J, allocation=np.zeros((4, 3)))
    np.testing.assert_allclose(dyn.rotational_residual(terms, w, np.zeros((1, 3)),
                                                       np.zeros((1, 3)))[0],
                               [4.68e-3, -3.75e-3, 0.94e-3], atol=1e-12)


def test_angular_acceleration_and_residual_are_inverse():
    rng = np.random.default_rng(1)
    af = load_airframe("II")
    J = np.array([[5.9e-3, 1e-4, 0], [1e-4, 5.43e-3, 0], [0, 0, 4.65e-3]])
    terms = dataclasses.replace(_terms(af, residual=af.aero.residual_or_zero()), inertia=J,
                                inertia_inv=np.linalg.inv(J))
    q = quat_normalize(rng.normal(size=(20, 4)))
    v, w = rng.normal(size=(20, 3)), rng.normal(size=(20, 3)) * 4
    f, rs, ra = rng.uniform(2, 5, (20, 3)), rng.uniform(900, 1200, (20, 3)), rng.normal(
        0, 100, (20, 3))
    _, wdot, _ = dyn.rates(terms, q, v, w, f, rs, ra)
    v_b = np.einsum("nji,nj->ni", quat_to_rotmat(q), v)
    np.testing.assert_allclose(dyn.rotational_residual(terms, w, wdot, f, rs, ra),
                               dyn.aero_residual_moment(terms, v_b, w), atol=1e-12)


def test_numpy_evaluation_is_the_casadi_function():
    """The identification's numpy backend and the simulators' casadi backend of
    rigid_body_rates agree sample by sample."""
    rng = np.random.default_rng(5)
    af = load_airframe("II")
    terms = _terms(af, drag_over_mass=np.diag([0.3, 0.32, 0.14]),
                   residual=af.aero.residual_or_zero())
    n = 30
    q = quat_normalize(rng.normal(size=(n, 4)))
    v, w = rng.normal(size=(n, 3)) * 3, rng.normal(size=(n, 3)) * 5
    f, rs, ra = rng.uniform(2, 5, (n, 3)), rng.uniform(900, 1200, (n, 3)), rng.normal(
        0, 100, (n, 3))
    acc, wdot, sf = dyn.rates(terms, q, v, w, f, rs, ra)
    x, fs, ss, aa = ca.SX.sym("x", 13), ca.SX.sym("f", 3), ca.SX.sym("s", 3), ca.SX.sym("a", 3)
    xd, sf_sym = rigid_body_rates(x, fs, ss, aa, terms)
    fn = ca.Function("r", [x, fs, ss, aa], [xd, sf_sym])
    for k in range(n):
        xk = np.concatenate([np.zeros(3), q[k], v[k], w[k]])
        xd_k, sf_k = (np.asarray(a).ravel() for a in fn(xk, f[k], rs[k], ra[k]))
        np.testing.assert_allclose(xd_k[7:10], acc[k], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(xd_k[10:13], wdot[k], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(sf_k, sf[k], rtol=1e-12, atol=1e-12)


def test_quaternion_kinematics_preserve_norm_and_match_exact_rotation():
    q = np.array([1.0, 0, 0, 0])
    w = np.array([0.3, -0.2, 8.2])           # spinning at the prototype-II rate
    dt = 1e-3
    for _ in range(10_000):
        q = dyn.quaternion_step(q, w, dt)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    exact = quat_from_axis_angle(w, np.linalg.norm(w) * 10.0)
    assert min(np.abs(q - exact).max(), np.abs(q + exact).max()) < 1e-9
    # the derivative of eq. (6) is tangent: d|q|^2/dt = 2 q . q_dot = 0
    qs = quat_normalize(np.random.default_rng(2).normal(size=(10, 4)))
    q_sym, w_sym = ca.SX.sym("q", 4), ca.SX.sym("w", 3)
    rate = ca.Function("q_dot", [q_sym, w_sym], [quat_rate(q_sym, w_sym)])
    for qi, wi in zip(qs, np.random.default_rng(3).normal(size=(10, 3)), strict=True):
        assert abs(qi @ np.asarray(rate(qi, wi)).ravel()) < 1e-14


def test_rotmat_quat_round_trip_and_hamilton_product():
    qs = quat_normalize(np.random.default_rng(4).normal(size=(30, 4)))
    back = rotmat_to_quat(quat_to_rotmat(qs))
    sign = np.sign(qs[:, :1])
    np.testing.assert_allclose(back, qs * sign, atol=1e-12)
    a, b = qs[:15], qs[15:]
    np.testing.assert_allclose(quat_to_rotmat(quat_multiply(a, b)),
                               quat_to_rotmat(a) @ quat_to_rotmat(b), atol=1e-12)


def test_motor_lag():
    assert motor_lag(1.0, 3.0, 0.02) == pytest.approx(100.0)
