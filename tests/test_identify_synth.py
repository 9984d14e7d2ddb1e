"""Synthetic canonical flight tables from known parameters (test helper + its own checks).

:func:`simulate` flies a batch of airframes in closed loop through the truth plant's own
integration step (:func:`spinid.sim.plant.rk4_expr` of the model's eqs. (5)-(8) with motor lag,
eq. 11, and rotor inertia) under a test-stand controller (position PD, tilt PD, a yaw-rate loop
for N >= 4 rotors; the tricopter spins passively), with first-order Gauss-Markov gust
forces/moments (:func:`spinid.sim.noise.gauss_markov`) as process noise. Not the NMPC
scenario runner: that flies tricopters with the calibrated yaw-damping law in place of the yaw
row of eq. (8), while these flights need any airframe (quads with yaw control) and any
eq. (8), yaw row included. The logged signals get realistic
sensor noise (position, velocity, attitude, gyro, rotor speeds) and the derivatives are
computed from the NOISY logged signals by the ingester's own centred Savitzky-Golay
differentiator (:mod:`spinid.logs.derivatives`, default window and order). Batched over
seeds: B flights cost about as much as one.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pandas as pd

from spinid.logs import schema as S
from spinid.logs.derivatives import SavitzkyGolay
from spinid.model import dynamics as dyn
from spinid.model import state as X
from spinid.model.airframe import AeroCoefficients, Airframe, load_airframe
from spinid.model.allocation import GRAVITY_MPS2, allocation_matrix
from spinid.model.rhs import rotor_speed_from_thrust
from spinid.model.rotations import E3, quat_multiply, quat_to_rotmat
from spinid.model.state import hover_state, state_size
from spinid.sim.noise import gauss_markov
from spinid.sim.plant import model_parameters, n_params, rhs_function, rk4_expr

PAPER_II = load_airframe("II")


@dataclass(frozen=True)
class Noise:
    """Sensor noise (white, 1 sigma) and process-noise (gust) levels."""

    pos_m: float = 0.002
    vel_mps: float = 0.005
    att_rad: float = 0.002
    gyro_radps: float = 0.005
    accel_mps2: float = 0.05
    rotor_radps: float = 2.0
    gust_force_n: float = 0.05
    gust_moment_n_m: float = 5e-4
    gust_tau_s: float = 0.4


def savgol_derivative(x: np.ndarray, dt: float) -> np.ndarray:
    """The ingester's zero-lag Savitzky-Golay differentiator with its default settings."""
    return SavitzkyGolay().apply(x, 1.0 / dt)


def quad_airframe(arm_m: float = 0.15) -> Airframe:
    """Prototype-II body and rotors on an X-quad layout (yaw is controllable)."""
    a = arm_m / np.sqrt(2.0)
    pos = np.array([[a, -a, 0.0], [-a, -a, 0.0], [-a, a, 0.0], [a, a, 0.0]])
    return dataclasses.replace(PAPER_II, name="synthetic-quad", rotor_positions_m=pos,
                               rotor_spin_directions=np.array([1.0, -1.0, 1.0, -1.0]),
                               alpha=None, front_arm_m=None)


def random_aero(rng: np.random.Generator, af: Airframe, spin_radps: float = 7.0,
                scale: float = 1.0) -> AeroCoefficients:
    """Random coefficients of prototype-II magnitude; yaw-stable (B_zz > 0) for a tricopter,
    with ``c_z`` placing the hover spin equilibrium at ``spin_radps`` (eq. 3 balance)."""
    from spinid.model.allocation import residual_yaw_torque

    D = np.diag(rng.uniform(0.1, 0.5, 3))
    A = rng.normal(0.0, 8e-3, (3, 3)) * scale
    B = rng.normal(0.0, 3e-3, (3, 3)) * scale
    B[2, 2] = rng.uniform(1.5e-3, 3e-3)
    c = rng.normal(0.0, 15e-3, 3) * scale
    c[2] = residual_yaw_torque(af) - B[2, 2] * spin_radps
    return AeroCoefficients(drag_over_mass=D, residual_bias=c, residual_velocity=A,
                            residual_rate=B)


def _plant_step(n_rotors: int, batch: int) -> ca.Function:
    """The truth plant's own RK4 step (:func:`spinid.sim.plant.rk4_expr`, the model's
    right-hand side with the exact layout the simulator integrates), over ``batch`` flights."""
    n = n_rotors
    x, u, h = ca.SX.sym("x", state_size(n)), ca.SX.sym("u", n), ca.SX.sym("h")
    dist = (ca.SX.sym("wind_w", 3), ca.SX.sym("force_w", 3), ca.SX.sym("moment_b", 3),
            ca.SX.sym("efficiency", n))
    p = ca.SX.sym("p", n_params(n))
    return ca.Function("plant_step", [x, u, *dist, p, h],
                       [rk4_expr(x, u, dist, p, n, h)]).map(batch)


def simulate(af: Airframe, *, seeds, duration_s: float = 30.0, rate_hz: float = 100.0,
             dt_s: float = 0.005, speed_mps: float = 3.0, hover: bool = False,
             yaw_rate_radps: float = 7.0, noise: Noise = Noise(), aeros=None,
             log_thrust_command: bool = True, settle_s: float = 3.0,
             spin0_radps: float | None = None) -> list[pd.DataFrame]:
    """Fly ``len(seeds)`` closed-loop flights of ``af`` (its ``aero`` unless ``aeros`` gives one
    per seed) and return one canonical table per seed.

    ``hover=True`` holds a fixed point (steady hover); otherwise a lemniscate at about
    ``speed_mps`` (one value, or one per seed) with a vertical oscillation and a per-seed
    random phase/size. With N >= 4 rotors the yaw loop tracks a spin rate that varies
    +-25 % around ``yaw_rate_radps`` (the tricopter spins passively). The first ``settle_s``
    seconds (take-off transient from the hover state) are not logged. The body starts
    spinning at ``spin0_radps`` (default ``yaw_rate_radps``, near the spin equilibrium).
    """
    seeds = list(seeds)
    B = len(seeds)
    rngs = [np.random.default_rng(s) for s in seeds]
    aeros = aeros or [af.aero] * B
    m, J, N = af.mass_kg, af.inertia_kg_m2, af.n_rotors
    Jd = np.diag(J)
    M = allocation_matrix(af)
    Minv = np.linalg.pinv(M if N >= 4 else M[:3])
    g = GRAVITY_MPS2

    # reference trajectory parameters per seed
    amp = np.array([r.uniform(3.0, 5.0) for r in rngs])
    w_ref = np.broadcast_to(np.asarray(speed_mps, dtype=float), (B,)) / amp
    yaw_phase = np.array([r.uniform(0, 2 * np.pi) for r in rngs])
    phase = np.array([r.uniform(0, 2 * np.pi) for r in rngs])
    z_amp = np.array([r.uniform(0.6, 1.0) for r in rngs])
    w_z = np.array([r.uniform(0.5, 0.9) for r in rngs])

    def reference(t):
        if hover:
            z = np.zeros((B, 3))
            z[:, 2] = 2.0
            return z, np.zeros((B, 3)), np.zeros((B, 3))
        s, ws = w_ref * t + phase, w_ref
        p = np.stack([amp * np.sin(s), 0.5 * amp * np.sin(2 * s),
                      2.0 + z_amp * np.sin(w_z * t)], axis=1)
        v = np.stack([amp * ws * np.cos(s), amp * ws * np.cos(2 * s),
                      z_amp * w_z * np.cos(w_z * t)], axis=1)
        a = np.stack([-amp * ws**2 * np.sin(s), -2 * amp * ws**2 * np.sin(2 * s),
                      -z_amp * w_z**2 * np.sin(w_z * t)], axis=1)
        return p, v, a

    f0 = np.linalg.lstsq(M[:3], [m * g, 0, 0], rcond=None)[0]
    spin0 = yaw_rate_radps if spin0_radps is None else spin0_radps
    x = np.tile(hover_state(np.zeros(3), f0, spin0), (B, 1))
    x[:, X.P] = reference(0.0)[0]
    kp, kd = 4.0, 3.0
    wn, zeta = 22.0, 0.8

    step, rhs = _plant_step(N, B), rhs_function(N).map(B)
    params = np.column_stack([model_parameters(af.with_aero(a)).vector() for a in aeros])
    no_wind, full_efficiency = np.zeros((3, B)), np.ones((N, B))
    steps = int(round((duration_s + settle_s) / dt_s))
    # gusts (process noise) drawn per seed up front, so a flight does not depend on its
    # batch mates: first-order Gauss-Markov forces [N] and moments [N m], starting at zero
    gusts = np.stack([gauss_markov(np.random.default_rng([s, 1]), steps, 6, 1.0,
                                   noise.gust_tau_s, dt_s, stationary=False) for s in seeds],
                     axis=1) * np.repeat([noise.gust_force_n, noise.gust_moment_n_m], 3)
    every = int(round(1.0 / (rate_hz * dt_s)))
    rec = {k: [] for k in ("t", "x", "u", "sf")}
    for k in range(steps):
        t = k * dt_s
        p, q, v, w = x[:, X.P], x[:, X.Q], x[:, X.V], x[:, X.W]
        pr, vr, ar = reference(t)
        a_des = ar + kp * (pr - p) + kd * (vr - v) + g * E3
        R = quat_to_rotmat(q)
        zb = R[:, :, 2]
        F_des = np.einsum("bi,bi->b", a_des, zb) * m
        z_des = a_des / np.linalg.norm(a_des, axis=1, keepdims=True)
        e_b = np.einsum("bji,bj->bi", R, np.cross(zb, z_des))
        tau_des = Jd * (wn**2 * e_b - 2 * zeta * wn * w) + np.cross(w, w @ J.T)
        if N >= 4:
            yaw_ref = yaw_rate_radps * (1.0 + 0.25 * np.sin(0.35 * t + yaw_phase))
            tau_des[:, 2] = Jd[2] * 8.0 * (yaw_ref - w[:, 2])
            u = np.column_stack([F_des, tau_des]) @ Minv.T
        else:
            u = np.column_stack([F_des, tau_des[:, :2]]) @ Minv.T
        u = np.clip(u, af.thrust_min_n, af.thrust_max_n)
        dist = (no_wind, gusts[k, :, :3].T, gusts[k, :, 3:].T, full_efficiency, params)
        if k % every == 0 and t >= settle_s - 1e-9:
            rec["t"].append(t - settle_s)
            rec["x"].append(x.copy())
            rec["u"].append(u.copy())
            rec["sf"].append(np.asarray(rhs(x.T, u.T, *dist)[1]).T)
        # inputs and gusts held over the step
        x = np.asarray(step(x.T, u.T, *dist, dt_s)).T

    arr = {k: np.stack(val, axis=1) if k != "t" else np.asarray(val) for k, val in rec.items()}
    s = arr.pop("x")
    arr.update(p=s[..., X.P], q=s[..., X.Q], v=s[..., X.V], w=s[..., X.W],
               rs=rotor_speed_from_thrust(s[..., X.F(N)], af.thrust_coefficient_n_s2))
    return [_log_table(arr, b, rng, noise, N, log_thrust_command, seeds[b])
            for b, rng in enumerate(rngs)]


def _log_table(arr, b, rng, noise: Noise, N: int, log_cmd: bool, seed) -> pd.DataFrame:
    t = arr["t"]
    n = t.size
    dt = float(t[1] - t[0])

    def noisy(x, s):
        return x + s * rng.standard_normal(x.shape)

    p = noisy(arr["p"][b], noise.pos_m)
    v = noisy(arr["v"][b], noise.vel_mps)
    w = noisy(arr["w"][b], noise.gyro_radps)
    dtheta = noise.att_rad * rng.standard_normal((n, 3))
    dq = np.column_stack([np.ones(n), 0.5 * dtheta])
    q = quat_multiply(arr["q"][b], dq / np.linalg.norm(dq, axis=1, keepdims=True))
    q = q * np.sign(q[:, :1])
    rs = noisy(arr["rs"][b], noise.rotor_radps)
    sf = noisy(arr["sf"][b], noise.accel_mps2)
    cols = {S.TIME: t, S.SEGMENT: np.zeros(n, dtype=np.int64)}
    for names, data in ((S.POSITION, p), (S.VELOCITY, v), (S.QUATERNION, q),
                        (S.ANGULAR_RATE, w), (S.SPECIFIC_FORCE, sf),
                        (S.ACCELERATION, savgol_derivative(v, dt)),
                        (S.ANGULAR_ACCELERATION, savgol_derivative(w, dt)),
                        (S.rotor_speed(N), rs), (S.rotor_accel(N), savgol_derivative(rs, dt))):
        cols.update(dict(zip(names, data.T, strict=True)))
    if log_cmd:
        cols.update(dict(zip(S.thrust_command(N), arr["u"][b].T, strict=True)))
    df = pd.DataFrame(cols)
    df.attrs["spinid"] = {"sources": [{"path": f"<synthetic seed={seed}>"}]}
    return df


@functools.cache
def paper_quad_flights() -> tuple[Airframe, tuple[pd.DataFrame, ...]]:
    """Prototype-II coefficients (Sec. VI-C) on a yaw-controllable quad with the prototype-II
    body: lemniscates at 2, 3.5 and 5 m/s (like the paper's multi-speed logs). Cached per
    process; callers must not modify the tables."""
    af = quad_airframe()
    return af, tuple(simulate(af, seeds=[7, 8, 9], duration_s=40.0, speed_mps=[2.0, 3.5, 5.0]))


# ------------------------------------------------------------------ checks of the generator


AERO = random_aero(np.random.default_rng(0), PAPER_II)
M3 = allocation_matrix(PAPER_II)


def test_generator_is_consistent_with_the_model():
    """The noise-free part of the logged derivatives obeys eqs. (5) and (7) to filter accuracy."""
    quiet = Noise(0, 0, 0, 0, 0, 0, 0.0, 0.0)
    (df,) = simulate(PAPER_II.with_aero(AERO), seeds=[1], duration_s=6.0, noise=quiet)
    w = df[S.ANGULAR_RATE].to_numpy()
    rs = df[S.rotor_speed(3)].to_numpy()
    terms = dyn.numeric_terms(
        mass_kg=PAPER_II.mass_kg, inertia=PAPER_II.inertia_kg_m2, allocation=M3,
        spin_directions=PAPER_II.rotor_spin_directions,
        rotor_inertia=PAPER_II.rotor_inertia_kg_m2, drag_over_mass=AERO.drag_over_mass,
        residual=AERO.residual_or_zero())
    pred, w_dot, _ = dyn.rates(terms, df[S.QUATERNION].to_numpy(), df[S.VELOCITY].to_numpy(), w,
                               PAPER_II.thrust_coefficient_n_s2 * rs**2, rs,
                               df[S.rotor_accel(3)].to_numpy())
    err = pred - df[S.ACCELERATION].to_numpy()
    assert np.sqrt(np.mean(err[20:-20] ** 2)) < 0.03
    err = w_dot - df[S.ANGULAR_ACCELERATION].to_numpy()
    scale = np.sqrt(np.mean(df[S.ANGULAR_ACCELERATION].to_numpy() ** 2))
    assert np.sqrt(np.mean(err[20:-20] ** 2)) < 0.05 * scale
    assert abs(w[-1, 2]) > 1.0                          # the tricopter keeps spinning


def test_seeds_are_deterministic_and_distinct():
    a = simulate(PAPER_II, seeds=[3, 4], duration_s=2.0)
    b = simulate(PAPER_II, seeds=[3], duration_s=2.0)
    pd.testing.assert_frame_equal(a[0], b[0], check_exact=False, rtol=1e-9)
    assert not np.allclose(a[0][S.VELOCITY].to_numpy(), a[1][S.VELOCITY].to_numpy())
