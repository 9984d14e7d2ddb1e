"""NMPC (paper Sec. V-A) on its own: model, condensed QP, references, closed loop.

The closed-loop tests fly the NMPC against the model's right-hand side
(:mod:`spinid.model.rhs` with the nominal airframe, RK4 at 5 ms, piecewise-constant commands,
rotor lag, tau_ip) integrated here independently of the NMPC's exact-lag discretisation, plus
a linear yaw damping torque chosen so that the passive spin settles at 8 rad/s.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from spinid.errors import SpinidError
from spinid.model import state as S
from spinid.model.airframe import AeroCoefficients, airframe_from_dict, load_airframe
from spinid.model.allocation import GRAVITY_MPS2, allocation_matrix, hover_thrusts
from spinid.model.rhs import rigid_body_rates, rotor_speeds
from spinid.model.rotations import quat_from_axis_angle
from spinid.model.state import hover_state as model_hover_state
from spinid.model.yaw_damping import YawDampingLaw
from spinid.sim import nmpc_codegen as cg
from spinid.sim.flatness import model_terms
from spinid.sim.nmpc import NMPC, NMPCConfig, _shift_matrix
from spinid.sim.plant import model_parameters, rhs_function

SPIN_RADPS = 8.0
CONTROL_DT = 0.01
PLANT_DT = 0.005


def _test_airframe():
    """Prototype II with its identified drag and the roll/pitch rows of c, A_v, B_omega.

    The yaw row of the printed residual is dropped: with eq. (7) as printed its B_omega[z, z]
    < 0 destabilises the spin, which the harness instead holds with its own yaw damping.
    """
    af = load_airframe("II")
    bias, vel, rate = af.aero.residual_or_zero()
    keep_xy = np.diag([1.0, 1.0, 0.0])
    return af.with_aero(AeroCoefficients(drag_over_mass=af.aero.drag_over_mass,
                                         residual_bias=keep_xy @ bias,
                                         residual_velocity=keep_xy @ vel,
                                         residual_rate=keep_xy @ rate))


class Plant:
    """Truth for the tests: eqs. (5)-(8), (11) with tau_ip, plus yaw damping ``-k omega_z``."""

    def __init__(self, af, x0):
        self.af, self.x = af, np.array(x0, dtype=float)
        bias = af.aero.residual_or_zero()[0]
        tau_z = allocation_matrix(af)[3] @ hover_thrusts(af) - bias[2]
        self.yaw_damping = tau_z / SPIN_RADPS  # spin equilibrium at SPIN_RADPS in hover
        self._rhs = rhs_function(af.n_rotors)

    def deriv(self, x, u):
        law = YawDampingLaw("linear", b_n_m_s=self.yaw_damping)
        n = self.af.n_rotors
        return np.asarray(self._rhs(x, u, np.zeros(3), np.zeros(3), np.zeros(3), np.ones(n),
                                    model_parameters(self.af, law).vector())[0]).ravel()

    def advance(self, u, duration):
        h = PLANT_DT
        for _ in range(int(round(duration / h))):
            x = self.x
            k1 = self.deriv(x, u)
            k2 = self.deriv(x + h / 2 * k1, u)
            k3 = self.deriv(x + h / 2 * k2, u)
            k4 = self.deriv(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            x[S.Q] /= np.linalg.norm(x[S.Q])
            self.x = x
        return self.x


def hover_state(af, p=(0.0, 0.0, 1.0), spin=SPIN_RADPS):
    return model_hover_state(p, hover_thrusts(af), spin)


def fly(af, x0, reference, duration, config=None):
    """Closed loop at 100 Hz; ``reference(t) -> (p, v, a)`` arrays of shape (n, 3)."""
    config = config or NMPCConfig()
    ctrl = NMPC(af, config)
    plant = Plant(af, x0)
    nodes = np.arange(config.horizon + 1) * config.dt_s
    log_t, log_x, log_u, log_p = [], [], [], []
    for k in range(int(round(duration / CONTROL_DT))):
        t = k * CONTROL_DT
        p_ref, v_ref, a_ref = reference(t + nodes)
        u = ctrl.step(plant.x, p_ref, v_ref, a_ref)
        log_t.append(t)
        log_x.append(plant.x.copy())
        log_u.append(u)
        log_p.append(p_ref[0])
        plant.advance(u, CONTROL_DT)
    return (np.array(log_t), np.array(log_x), np.array(log_u), np.array(log_p), ctrl)


def hold(point):
    point = np.asarray(point, dtype=float)

    def ref(t):
        n = len(t)
        return np.tile(point, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))
    return ref


def circle(radius, speed, height=1.0):
    rate = speed / radius

    def ref(t):
        c, s, z = np.cos(rate * t), np.sin(rate * t), np.zeros_like(t)
        return (np.c_[radius * c, radius * s, z + height],
                np.c_[-speed * s, speed * c, z],
                np.c_[-speed * rate * c, -speed * rate * s, z])
    return ref


# --------------------------------------------------------------------------- model / QP


def test_prediction_model_rates_match_dynamics_module():
    af = load_airframe("II")  # full printed aero, tau_ip on
    cfg = NMPCConfig()
    par = cg.pack_parameters(af, cfg.dt_s, cfg.stage_weights(3), cfg.stage_weights(3),
                             np.full(3, cfg.r_u))
    xs, fs, fds = ca.SX.sym("x", 13), ca.SX.sym("f", 3), ca.SX.sym("fd", 3)
    ps = ca.SX.sym("p", par.size)
    terms = model_terms(cg.unpack_parameters(ps, 3))
    rates = ca.Function("r", [xs, fs, fds, ps],
                        [rigid_body_rates(xs, fs, *rotor_speeds(fs, fds, terms), terms)[0]])
    plant = Plant(af, hover_state(af))
    plant.yaw_damping = 0.0
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = hover_state(af)
        x[S.Q] = quat_from_axis_angle(rng.normal(size=3), rng.uniform(0, np.pi))
        x[S.V], x[S.W] = rng.normal(size=3) * 3, rng.normal(size=3) * 5
        x[S.F(3)] = rng.uniform(0.5, 6.5, 3)
        u = rng.uniform(0.001, 7.0, 3)
        want = plant.deriv(x, u)
        got = np.array(rates(x[S.RIGID], x[S.F(3)], want[S.F(3)], par)).ravel()
        np.testing.assert_allclose(got, want[S.RIGID], rtol=1e-10, atol=1e-10)


def _qp_inputs(af, rng):
    cfg = NMPCConfig()
    n = cfg.horizon
    par = cg.pack_parameters(af, cfg.dt_s, cfg.stage_weights(3), cfg.stage_weights(3),
                             np.full(3, cfg.r_u))
    x0 = hover_state(af)
    x0[S.Q] = quat_from_axis_angle(rng.normal(size=3), 0.3)
    x0[S.V], x0[S.W][:2] = rng.normal(size=3), rng.normal(size=2) * 0.5
    u_bar = hover_thrusts(af)[None] + rng.normal(size=(n, 3)) * 0.3
    p_ref, v_ref, a_ref = circle(2.0, 2.0)(np.arange(n + 1) * cfg.dt_s)
    return cfg, (x0, u_bar, p_ref, v_ref, a_ref, par)


def test_condensed_qp_is_gauss_newton_of_the_shooting_problem():
    """H = J^T J + R, g = J^T r for the residual r(U) of the rolled-out model, by casadi AD."""
    af = load_airframe("II")
    cfg, inputs = _qp_inputs(af, np.random.default_rng(5))
    qp, _ = cg.evaluators(3, cfg.horizon, cfg.substeps)
    for buf, val in zip(qp.inputs, inputs, strict=True):
        np.copyto(buf, val)
    qp()
    hess, grad, x_bar, u_ref = qp.outputs
    x0, u_bar, p_ref, v_ref, a_ref, par = inputs
    fns = cg.build_functions(3, cfg.horizon, cfg.substeps)
    refs = np.array(cg.reference_function(cfg.horizon + 1, 3)(x_bar.T, p_ref.T, v_ref.T,
                                                              a_ref.T, par))
    np.testing.assert_allclose(refs[11:, :-1].T, u_ref, rtol=1e-12)
    u_sym = ca.MX.sym("U", 3, cfg.horizon)
    traj = fns.rollout(x0, u_sym, par)
    w = np.sqrt(cfg.stage_weights(3))
    res = [w * cg.stage_error(traj[:, k], refs[:, k]) for k in range(1, cfg.horizon + 1)]
    res += [np.sqrt(cfg.r_u) * (u_sym[:, k] - refs[11:, k]) for k in range(cfg.horizon)]
    r = ca.vertcat(*res)
    fj = ca.Function("fj", [u_sym], [r, ca.jacobian(r, ca.vec(u_sym))])
    r_val, j_val = (np.array(v) for v in fj(u_bar.T))
    np.testing.assert_allclose(hess, j_val.T @ j_val, rtol=1e-9, atol=1e-9 * np.abs(hess).max())
    np.testing.assert_allclose(grad, j_val.T @ r_val.ravel(), rtol=1e-9,
                               atol=1e-9 * np.abs(grad).max())
    assert np.linalg.eigvalsh(hess).min() >= cfg.r_u * 0.999


def test_compiled_and_in_memory_qp_agree():
    af = load_airframe("II")
    cfg, inputs = _qp_inputs(af, np.random.default_rng(6))
    outs = []
    for compiled in (True, False):
        qp, _ = cg.evaluators(3, cfg.horizon, cfg.substeps, compiled=compiled)
        assert isinstance(qp, cg.NativeEvaluator if compiled else cg.InMemoryEvaluator)
        for buf, val in zip(qp.inputs, inputs, strict=True):
            np.copyto(buf, val)
        qp()
        outs.append([o.copy() for o in qp.outputs])
    for a, b in zip(*outs, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_flatness_references_hover_tilt_and_drag():
    af = load_airframe("II")
    n = 5
    refs_fn = cg.reference_function(n, 3)
    par = cg.pack_parameters(af, 0.05, np.ones(13), np.ones(13), np.ones(3))
    xs = np.tile(hover_state(af, spin=0.0), (n, 1))
    zero = np.zeros((n, 3))
    level = np.array(refs_fn(xs.T, zero.T, zero.T, zero.T, par))
    np.testing.assert_allclose(level[3:6].T, np.tile([0, 0, 1.0], (n, 1)), atol=1e-12)
    # hover with the identified residual: thrusts give mg and cancel c_xy (eq. 7, omega = 0)
    f_ref = level[11:].T
    wrench = f_ref @ allocation_matrix(af).T
    np.testing.assert_allclose(wrench[:, 0], af.mass_kg * GRAVITY_MPS2, rtol=1e-12)
    np.testing.assert_allclose(wrench[:, 1:3], np.tile(af.aero.residual_bias[:2], (n, 1)),
                               atol=1e-12)
    # constant horizontal acceleration and velocity: axis along a + g e3 + (D/m) v, no rates
    acc = np.tile([3.0, 0.0, 0.0], (n, 1))
    vel = np.tile([0.0, 2.0, 0.0], (n, 1))
    tilted = np.array(refs_fn(xs.T, zero.T, vel.T, acc.T, par))
    want = np.array([3.0, 0.325 * 2.0, GRAVITY_MPS2])
    np.testing.assert_allclose(tilted[3:6].T, np.tile(want / np.linalg.norm(want), (n, 1)),
                               atol=1e-12)
    np.testing.assert_allclose(tilted[9:11], 0.0, atol=1e-12)
    assert np.sum(tilted[11:, 0]) == pytest.approx(af.mass_kg * np.linalg.norm(want))
    # thrust axis turning at a known rate -> body roll/pitch rate of that size
    rate, g_tilt = 1.0, 3.0
    t = np.arange(n) * 0.05
    acc = np.c_[g_tilt * np.cos(rate * t), g_tilt * np.sin(rate * t), 0 * t]
    turning = np.array(refs_fn(xs.T, zero.T, zero.T, acc.T, par))
    tilt = np.arctan2(g_tilt, GRAVITY_MPS2)
    assert np.linalg.norm(turning[9:11, 2]) == pytest.approx(rate * np.sin(tilt), rel=1e-3)


def test_warm_start_shift_interpolates():
    s = _shift_matrix(20, 0.2)
    ramp = np.arange(20.0)[:, None] * np.ones((1, 3))
    shifted = s @ ramp
    np.testing.assert_allclose(shifted[:-1, 0], np.arange(19) + 0.2)
    assert shifted[-1, 0] == 19.0
    np.testing.assert_allclose(s.sum(axis=1), 1.0)
    np.testing.assert_allclose(_shift_matrix(20, 1.0) @ ramp, np.r_[np.arange(1, 20), 19][:, None]
                               * np.ones((1, 3)))


# --------------------------------------------------------------------------- closed loop


def test_hover_holds_position_while_spinning():
    af = _test_airframe()
    t, x, u, _, ctrl = fly(af, hover_state(af), hold([0.0, 0.0, 1.0]), 5.0)
    late = t >= 2.0
    err = np.linalg.norm(x[late, :3] - [0.0, 0.0, 1.0], axis=1)
    assert err.max() < 0.005, err.max()  # measured 0.7 mm
    assert np.mean(x[late, S.YAW_RATE]) == pytest.approx(SPIN_RADPS, abs=0.5)
    assert np.all(u >= af.thrust_min_n) and np.all(u <= af.thrust_max_n)
    assert ctrl.qp_failures == 0
    assert ctrl.timing_ms.shape == (len(t),)
    pred = ctrl.predicted_states()
    assert pred.shape == (21, 16)
    np.testing.assert_allclose(pred[0], x[-1])
    assert np.linalg.norm(pred[-1, :3] - [0, 0, 1]) < 0.01


def test_converges_from_half_metre_offset():
    af = _test_airframe()
    x0 = hover_state(af, p=(0.5, 0.0, 1.0))
    t, x, u, _, _ = fly(af, x0, hold([0.0, 0.0, 1.0]), 4.0)
    err = np.linalg.norm(x[:, :3] - [0.0, 0.0, 1.0], axis=1)
    assert err[0] == pytest.approx(0.5)
    assert err[t >= 1.0].max() < 0.1 and err[t >= 2.5].max() < 0.01, err[t >= 2.5].max()
    assert np.all(u >= af.thrust_min_n) and np.all(u <= af.thrust_max_n)


def test_tracks_circle_at_2mps_with_bounded_error():
    af = _test_airframe()
    ref = circle(2.0, 2.0)
    p0, _, _ = ref(np.zeros(1))
    t, x, u, p_ref, ctrl = fly(af, hover_state(af, p=p0[0]), ref, 7.0)
    err = np.linalg.norm(x[:, :3] - p_ref, axis=1)
    steady = t >= 2.5
    assert err[steady].max() < 0.015, err[steady].max()  # measured 3 mm
    assert np.sqrt(np.mean(err[steady] ** 2)) < 0.01
    assert np.all(u >= af.thrust_min_n) and np.all(u <= af.thrust_max_n)
    assert np.abs(x[:, S.YAW_RATE]).max() > 4.0  # still spinning while tracking
    assert ctrl.qp_failures == 0


def test_aggressive_reference_saturates_but_respects_bounds():
    af = _test_airframe()
    t, x, u, _, _ = fly(af, hover_state(af), hold([3.0, 0.0, 2.0]), 1.0)
    assert np.all(u >= af.thrust_min_n) and np.all(u <= af.thrust_max_n)
    assert np.isclose(u, af.thrust_max_n).any() or np.isclose(u, af.thrust_min_n).any()


def test_same_inputs_give_identical_commands():
    af = _test_airframe()
    ref = circle(2.0, 2.0)
    nodes = np.arange(21) * 0.05
    states = np.tile(hover_state(af, p=(2.0, 0.0, 1.0)), (30, 1))
    states[:, :3] += np.random.default_rng(11).normal(size=(30, 3)) * 0.02
    outs = []
    for _ in range(2):
        ctrl = NMPC(af)
        outs.append(np.array([ctrl.step(x, *ref(k * CONTROL_DT + nodes))
                              for k, x in enumerate(states)]))
    np.testing.assert_array_equal(outs[0], outs[1])
    assert np.ptp(outs[0], axis=0).max() > 0.1  # the commands do respond to the states


def test_bad_inputs_raise_one_line_errors():
    af = _test_airframe()
    ctrl = NMPC(af)
    p, v, a = hold([0.0, 0.0, 1.0])(np.zeros(21))
    with pytest.raises(SpinidError, match=r"p_ref has shape \(3,\)"):
        ctrl.step(hover_state(af), p[0], v, a)
    bad = hover_state(af)
    bad[4] = np.nan
    with pytest.raises(SpinidError, match="not finite"):
        ctrl.step(bad, p, v, a)
    with pytest.raises(SpinidError, match="step"):
        ctrl.predicted_states()
    with pytest.raises(SpinidError, match="r_u"):
        NMPC(af, NMPCConfig(r_u=0.0))


def test_quadrotor_with_two_substeps_in_casadi_vm_hovers():
    """N = 4 rotors (custom layout), RK4 sub-stepping and the no-compiler evaluation path."""
    doc = {"name": "quad", "body": {"mass_kg": 1.0, "inertia_kg_m2": [6e-3, 6e-3, 1e-2]},
           "rotors": {"layout": "custom", "positions_m": [[0.12, 0.12, 0], [-0.12, 0.12, 0],
                                                           [-0.12, -0.12, 0], [0.12, -0.12, 0]],
                      "spin_directions": [1, -1, 1, -1], "torque_coefficient_m": 0.012,
                      "motor_time_constant_s": 0.02, "thrust_min_n": 0.05,
                      "thrust_max_n": 6.0, "thrust_coefficient_n_s2": 1.5e-6,
                      "rotor_inertia_kg_m2": 2e-5}}
    af = airframe_from_dict(doc)
    cfg = NMPCConfig(substeps=2)
    ctrl = NMPC(af, cfg, compiled=False)
    plant = Plant(af, hover_state(af, p=(0.2, -0.1, 1.0), spin=0.0))
    p, v, a = hold([0.0, 0.0, 1.0])(np.zeros(21))
    for _ in range(150):
        u = ctrl.step(plant.x, p, v, a)
        assert u.shape == (4,) and np.all(u >= 0.05) and np.all(u <= 6.0)
        plant.advance(u, CONTROL_DT)
    assert np.linalg.norm(plant.x[:3] - [0.0, 0.0, 1.0]) < 0.03
    assert ctrl.predicted_states().shape == (21, 17)


def test_without_a_compiler_it_warns_and_evaluates_in_memory(monkeypatch, tmp_path):
    monkeypatch.setenv("SPINID_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(cg, "compiler", lambda: None)
    with pytest.warns(UserWarning, match="no C compiler"):
        qp, rollout = cg.evaluators(3, 5, 1)  # a size no other test loads
    assert isinstance(qp, cg.InMemoryEvaluator) and isinstance(rollout, cg.InMemoryEvaluator)


def test_failing_compiler_warns_and_falls_back(monkeypatch, tmp_path):
    monkeypatch.setenv("SPINID_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "false")  # exists, always fails
    with pytest.warns(UserWarning, match="compiling the NMPC QP builder with .*false"):
        qp, _ = cg.evaluators(3, 4, 1)
    assert isinstance(qp, cg.InMemoryEvaluator)
    assert not list(tmp_path.glob("*.so"))
