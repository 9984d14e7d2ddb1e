"""The compiled truth plant against the foundation's numpy dynamics (eqs. 5-8, 11)."""

import casadi as ca
import numpy as np
import pytest

from spinid.model import dynamics as dyn
from spinid.model.airframe import load_airframe
from spinid.model.allocation import allocation_matrix, hover_thrusts
from spinid.model.rotations import quat_normalize, rotate_world_to_body
from spinid.model.yaw_damping import YawDampingLaw
from spinid.sim.indi import IndiConfig, control_parameters
from spinid.sim.inner import InnerLoop, LoopRates, tick_input_layout, tick_output_layout
from spinid.sim.plant import (
    hover_state,
    model_parameters,
    rhs_function,
    rk4_expr,
    truth_parameters,
    yaw_damping_expr,
)

LAW = YawDampingLaw("power", k=1.2e-3, n=1.3)


def _random_case(rng):
    q = quat_normalize(rng.normal(size=4))
    x = np.concatenate([rng.normal(size=3), q, rng.normal(size=3) * 3,
                        rng.normal(size=3) * [2, 2, 8], rng.uniform(1, 6, 3)])
    u = rng.uniform(0.5, 6.5, 3)
    wind, force, moment = rng.normal(size=3), rng.normal(size=3), 0.01 * rng.normal(size=3)
    eff = rng.uniform(0.2, 1.0, 3)
    return x, u, wind, force, moment, eff


def _numpy_rhs(af, x, u, wind, force, moment, eff, yaw_law):
    """The same right-hand side assembled from spinid.model.dynamics (the reference)."""
    q, v, w, f = x[3:7], x[7:10], x[10:13], x[13:]
    c, A_v, B_w = (np.array(a, float) for a in af.aero.residual_or_zero())
    c[2], A_v[2], B_w[2] = 0.0, 0.0, 0.0           # truth: yaw row replaced by the law
    M = allocation_matrix(af)
    F, tau = dyn.body_wrench(M, eff * f)
    acc = dyn.translational_acceleration(q, v - wind, F, af.mass_kg, af.aero.drag_or_zero())
    acc = acc + force / af.mass_kg
    k_t, I_r = af.thrust_coefficient_n_s2, af.rotor_inertia_kg_m2
    f_dot = dyn.motor_lag_derivative(f, u, af.motor_time_constant_s)
    speed = np.sqrt(f / k_t)
    tau_ip = dyn.rotor_inertia_moment(w, speed, f_dot / (2 * k_t * speed),
                                      af.rotor_spin_directions, I_r)
    v_b = rotate_world_to_body(q, v - wind)
    tau_aero = dyn.aero_residual_moment(v_b, w, c, A_v, B_w)
    tau_aero[2] += yaw_law.torque(w[2])
    w_dot = dyn.angular_acceleration(w, tau + moment, tau_ip, tau_aero, af.inertia_kg_m2)
    sf = dyn.specific_force_body(v_b, F, af.mass_kg, af.aero.drag_or_zero())
    sf = sf + rotate_world_to_body(q, force) / af.mass_kg
    return np.concatenate([v, dyn.quaternion_derivative(q, w), acc, w_dot, f_dot]), sf


def test_plant_rhs_matches_foundation_dynamics():
    af = load_airframe("II")
    p = truth_parameters(af, LAW).vector()
    fn = rhs_function(3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        case = _random_case(rng)
        xd, sf = (np.asarray(a).ravel() for a in fn(*case, p))
        xd_ref, sf_ref = _numpy_rhs(af, *case, LAW)
        np.testing.assert_allclose(xd, xd_ref, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(sf, sf_ref, rtol=1e-10, atol=1e-10)


def test_model_parameters_keep_eq8_yaw_row_but_truth_replaces_it():
    af = load_airframe("II")
    nominal, truth = model_parameters(af), truth_parameters(af, LAW)
    np.testing.assert_allclose(nominal.c, af.aero.residual_bias)
    np.testing.assert_allclose(nominal.B_omega, af.aero.residual_rate)
    assert truth.c[2] == 0.0 and not truth.A_v[2].any() and not truth.B_omega[2].any()
    np.testing.assert_allclose(truth.c[:2], af.aero.residual_bias[:2])
    assert nominal.yaw_law == (0.0, 0.0, 0.0, 1.0)


def test_yaw_expression_is_the_numpy_law():
    w = ca.SX.sym("w")
    law_p = ca.SX.sym("law", 4)
    fn = ca.Function("d", [w, law_p], [yaw_damping_expr(w, law_p)])
    for law in (LAW, YawDampingLaw("affine", a_n_m=3e-3, b_n_m_s=2e-3)):
        coeffs = [law.a_n_m, law.b_n_m_s, law.k, law.n]
        for omega in (-12.0, -0.3, 0.0, 4.0, 11.0):
            assert float(fn(omega, coeffs)) == pytest.approx(law.torque(omega), abs=1e-15)


def test_rk4_converges_at_fourth_order_and_keeps_unit_quaternion():
    af = load_airframe("II")
    p = truth_parameters(af, LAW).vector()
    x, u = ca.SX.sym("x", 16), ca.SX.sym("u", 3)
    h = ca.SX.sym("h")
    z3, one = ca.DM.zeros(3), ca.DM.ones(3)
    step = ca.Function("s", [x, u, h], [rk4_expr(x, u, (z3, z3, z3, one), p, 3, h)])
    rng = np.random.default_rng(3)
    x0, u0 = _random_case(rng)[:2]
    x0[12] = 7.0                        # spinning: away from the kink of |omega_z|^n at 0

    def run(dt, T=0.2):
        xx = x0.copy()
        for _ in range(int(round(T / dt))):
            xx = np.asarray(step(xx, u0, dt)).ravel()
        return xx

    ref = run(1.25e-4)
    e1, e2 = np.linalg.norm(run(2e-3) - ref), np.linalg.norm(run(1e-3) - ref)
    assert 10.0 < e1 / e2 < 22.0        # 2^4 = 16
    assert abs(np.linalg.norm(run(1e-3)[3:7]) - 1.0) < 1e-14


def test_compiled_inner_loop_equals_casadi_virtual_machine():
    af = load_airframe("II")
    rates = LoopRates()
    n, K = 3, rates.indi_per_nmpc
    li, lo = tick_input_layout(n), tick_output_layout(n)
    rng = np.random.default_rng(7)
    tin = rng.normal(scale=0.01, size=(3 * K, max(s.stop for s in li.values())))
    tin[:, li["efficiency"]] = 1.0
    outs = []
    for compiled in (True, False):
        tout = np.zeros((3 * K, max(s.stop for s in lo.values())))
        loop = InnerLoop(n, rates, truth_parameters(af, LAW).vector(),
                         model_parameters(af).vector(),
                         control_parameters(af, IndiConfig(), rates.indi_hz, True), tin, tout,
                         compiled=compiled)
        loop.x[:] = hover_state([0, 0, 1], hover_thrusts(af), 7.0)
        loop.fs[:] = 0.0
        loop.x_ctrl[:] = loop.x
        loop.u_nmpc[:] = hover_thrusts(af) + [0.2, -0.1, 0.0]
        for k in range(3):
            loop.advance(k)
        outs.append((loop.x.copy(), tout))
    np.testing.assert_allclose(outs[0][0], outs[1][0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(outs[0][1], outs[1][1], rtol=1e-11, atol=1e-11)
