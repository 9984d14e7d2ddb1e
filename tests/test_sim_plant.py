"""The truth plant: the model's one right-hand side with packed parameters, and its inner loop."""

import casadi as ca
import numpy as np
import pytest

from spinid.model import state as S
from spinid.model.airframe import load_airframe
from spinid.model.allocation import GRAVITY_MPS2, hover_thrusts
from spinid.model.rotations import quat_normalize, rotate_world_to_body
from spinid.model.yaw_damping import YawDampingLaw, damping_moment
from spinid.sim.indi import IndiConfig, control_parameters
from spinid.sim.inner import InnerLoop, LoopRates, tick_input_layout, tick_output_layout
from spinid.sim.plant import (
    hover_state,
    model_parameters,
    rhs_function,
    rk4_expr,
    truth_parameters,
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


def _eval(fn, *args):
    return tuple(np.asarray(a).ravel() for a in fn(*args))


def test_plant_rhs_environment_enters_as_stated():
    """Wind acts through the air-relative velocity, a world force adds F/m to v_dot, a body
    moment J^-1 tau_ext to omega_dot, the yaw law -J^-1 D(omega_z) e3; the specific force is
    R^T (v_dot + g e3); p_dot = v and f_dot = (u - f) / tau_m."""
    af = load_airframe("II")
    p = truth_parameters(af, LAW).vector()
    p_nolaw = model_parameters(af).vector()
    truth = truth_parameters(af, LAW)
    J = np.asarray(af.inertia_kg_m2)
    fn = rhs_function(3)
    rng = np.random.default_rng(0)
    z3 = np.zeros(3)
    for _ in range(10):
        x, u, wind, force, moment, eff = _random_case(rng)
        xd, sf = _eval(fn, x, u, wind, force, moment, eff, p)
        np.testing.assert_allclose(xd[S.P], x[S.V])
        np.testing.assert_allclose(xd[S.F(3)], (u - x[S.F(3)]) / af.motor_time_constant_s)
        np.testing.assert_allclose(sf, rotate_world_to_body(x[S.Q], xd[S.V] + [0, 0, GRAVITY_MPS2]),
                                   atol=1e-12)
        x_air = x.copy()
        x_air[S.V] -= wind
        xd_air, _ = _eval(fn, x_air, u, z3, force, moment, eff, p)
        np.testing.assert_allclose(xd[S.V], xd_air[S.V], atol=1e-12)
        xd0, _ = _eval(fn, x, u, wind, z3, z3, eff, p)
        np.testing.assert_allclose(xd[S.V] - xd0[S.V], force / af.mass_kg, atol=1e-12)
        np.testing.assert_allclose(xd[S.W] - xd0[S.W], np.linalg.solve(J, moment), atol=1e-12)
        # the yaw law replaces the yaw row of eq. (8): compare with an airframe whose yaw
        # row is zeroed the same way but carries no law
        p_zero_yaw = truth_parameters(af, YawDampingLaw("linear")).vector()
        xd_nl, _ = _eval(fn, x, u, wind, z3, z3, eff, p_zero_yaw)
        np.testing.assert_allclose(xd0[S.W] - xd_nl[S.W],
                                   -np.linalg.solve(J, [0, 0, LAW.torque(x[S.YAW_RATE])]),
                                   atol=1e-12)
    assert truth.yaw_law != (0.0, 0.0, 0.0, 1.0) and p_nolaw.size == p.size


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
    fn = ca.Function("d", [w, law_p], [damping_moment(w, law_p, ca)])
    for law in (LAW, YawDampingLaw("affine", a_n_m=3e-3, b_n_m_s=2e-3)):
        for omega in (-12.0, -0.3, 0.0, 4.0, 11.0):
            assert float(fn(omega, law.coefficients())) == pytest.approx(law.torque(omega),
                                                                         abs=1e-15)


def test_rk4_converges_at_fourth_order_and_keeps_unit_quaternion():
    af = load_airframe("II")
    p = truth_parameters(af, LAW).vector()
    x, u = ca.SX.sym("x", 16), ca.SX.sym("u", 3)
    h = ca.SX.sym("h")
    z3, one = ca.DM.zeros(3), ca.DM.ones(3)
    step = ca.Function("s", [x, u, h], [rk4_expr(x, u, (z3, z3, z3, one), p, 3, h)])
    rng = np.random.default_rng(3)
    x0, u0 = _random_case(rng)[:2]
    x0[S.YAW_RATE] = 7.0                        # spinning: away from the kink of |omega_z|^n at 0

    def run(dt, T=0.2):
        xx = x0.copy()
        for _ in range(int(round(T / dt))):
            xx = np.asarray(step(xx, u0, dt)).ravel()
        return xx

    ref = run(1.25e-4)
    e1, e2 = np.linalg.norm(run(2e-3) - ref), np.linalg.norm(run(1e-3) - ref)
    assert 10.0 < e1 / e2 < 22.0        # 2^4 = 16
    assert abs(np.linalg.norm(run(1e-3)[S.Q]) - 1.0) < 1e-14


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
