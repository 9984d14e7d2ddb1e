"""The mechanism registry: one class per imperfection, the one place profiles, the calibration
and the screen read; old profile files load; bounds hold at load."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from spinid.design.calibration import FIXED, SEARCH, Parameter, SearchSpace
from spinid.errors import SpinidError
from spinid.model.airframe import load_airframe
from spinid.resources import data_path
from spinid.sim import mechanisms as mech
from spinid.sim.mechanisms import Mechanism
from spinid.sim.models import truth_airframe
from spinid.sim.noise import named_stream
from spinid.sim.plant import model_parameters
from spinid.sim.runner import ScenarioSpec, run_scenario
from spinid.sim.uncertainty import UncertaintyProfile, apply_uncertainty, load_profile, save_profile


class TruthMassRatio(Mechanism):
    """A mechanism defined in this test file alone: the truth is ``value`` times heavier than
    the controller's model (an unweighed payload); the same at every spin rate."""

    name, unit, label = "test_mass_ratio", "", "truth mass"
    default = 1.0
    bounds, prior, quantum = (0.9, 1.2), (1.05, 0.05), 0.01
    source = "a payload the controller's model lacks: a few % of the take-off mass"

    def apply(self, spec, value):
        return dataclasses.replace(spec, airframe=dataclasses.replace(
            spec.airframe, mass_kg=spec.airframe.mass_kg * value))


@pytest.fixture
def test_mechanism():
    mech.register(TruthMassRatio)
    yield mech.REGISTRY["test_mass_ratio"]
    mech.unregister("test_mass_ratio")


def spec(proto="II", traj="hover", speed=0.0, duration=2.0, seed=1):
    return ScenarioSpec(truth_airframe(load_airframe(proto)), traj, speed, duration, seed=seed)


def test_a_mechanism_in_a_test_file_reaches_profile_toml_describe_search_and_truth(
        test_mechanism, tmp_path):
    prof = UncertaintyProfile(test_mass_ratio=1.1, name="heavy")
    assert prof["test_mass_ratio"] == prof.test_mass_ratio == 1.1
    assert "truth mass 1.1" in prof.describe()
    back = load_profile(save_profile(prof, tmp_path / "p.toml"))
    assert back == prof and back.values["test_mass_ratio"] == 1.1
    s = spec()
    out = apply_uncertainty(s, prof)
    assert out.airframe.mass_kg == pytest.approx(1.1 * s.airframe.mass_kg, rel=1e-15)
    assert out.resolved_nominal().mass_kg == s.resolved_nominal().mass_kg   # truth only
    # the calibration's search space takes it from the registry
    space = SearchSpace((Parameter.of(test_mechanism),), {})
    assert space.start() == {"test_mass_ratio": 1.05}
    assert space.profile({"test_mass_ratio": 1.2})["test_mass_ratio"] == 1.2
    with pytest.raises(SpinidError, match=r"test_mass_ratio = 1\.5 .*physical bounds"):
        UncertaintyProfile(test_mass_ratio=1.5)


def test_calibration_search_and_fixed_come_from_the_registry():
    assert [p.name for p in SEARCH] == [m.name for m in mech.searched()]
    for p in SEARCH:
        m = mech.REGISTRY[p.name]
        assert (p.lower, p.upper) == m.bounds and (p.prior_mean, p.prior_sd) == m.prior
        assert p.basis == m.source
    assert FIXED == {"turbulence_mps": 0.0, "attitude_latency_s": 0.004,
                     "lever_arm_compensated": False}


def test_old_profile_files_load(tmp_path):
    # the profile shipped before the Bayesian calibration (issue 22): no [posterior]
    before = tmp_path / "before.toml"
    before.write_text('[uncertainty]\nname = "calibrated on prototypes I, II, III"\n'
                      "estimator_latency_s = 0.008\nturbulence_mps = 0.0\ndrag_ratio = 2.75\n"
                      "attitude_latency_s = 0.004\nrotor_thrust_noise = 0.09\n"
                      "inertia_xz_kg_m2 = -0.0007\nimu_lever_arm_x_m = 0.015\n"
                      "lever_arm_compensated = false\n\n[yaw_law]\nkind = \"linear\"\n"
                      "a_n_m = 0.0\nb_n_m_s = 0.0033672\nk = 0.0\nn = 1.0\n")
    shipped = load_profile(before)
    assert shipped.values == {"estimator_latency_s": 0.008, "turbulence_mps": 0.0,
                              "drag_ratio": 2.75, "attitude_latency_s": 0.004,
                              "rotor_thrust_noise": 0.09, "inertia_xz_kg_m2": -0.0007,
                              "imu_lever_arm_x_m": 0.015, "lever_arm_compensated": False}
    assert shipped.yaw_law.kind == "linear" and shipped.posterior == {}
    assert load_profile(data_path("uncertainty", "prototypes_I_II_III.toml")).posterior
    three = tmp_path / "three.toml"
    three.write_text('[uncertainty]\nname = "old"\nestimator_latency_s = 0.02\n'
                     "turbulence_mps = 0.3\ndrag_ratio = 2\n")
    old = load_profile(three)
    assert old == UncertaintyProfile(0.02, 0.3, 2.0, name="old")
    assert old.command_delay_s == 0.0 and old.attitude_latency_s is None


@pytest.mark.parametrize("key, value", [("command_delay_s", 1e6), ("drag_ratio", 40.0),
                                        ("turbulence_mps", -0.1), ("rotor_thrust_noise", 0.5),
                                        ("imu_lever_arm_x_m", 1.0)])
def test_every_field_is_bounded_at_load(tmp_path, key, value):
    f = tmp_path / "bad.toml"
    base = {"estimator_latency_s": 0.004, "turbulence_mps": 0.0, "drag_ratio": 1.0}
    f.write_text("[uncertainty]\n" + "".join(f"{k} = {v!r}\n"
                                             for k, v in {**base, key: value}.items()))
    with pytest.raises(SpinidError, match=rf"bad\.toml: .*{key} = .* outside its physical "
                                          r"bounds \["):
        load_profile(f)


def test_every_registered_mechanism_states_its_physics():
    for m in mech.mechanisms():
        assert m.source and m.label and (type(m).__doc__ or "").strip(), m.name
        assert m.side in mech.SIDES
        if not m.flag:
            lo, hi = m.bounds
            assert lo <= m.prior[0] <= hi and m.prior[1] > 0


def test_named_streams_keep_the_runners_draws_and_differ_by_name():
    legacy = np.random.default_rng(np.random.SeedSequence(7).spawn(6)[5]).normal(size=4)
    np.testing.assert_array_equal(named_stream(7, "rotor_thrust").normal(size=4), legacy)
    a, b = named_stream(7, "stale_coverage").normal(size=4), named_stream(7, "x").normal(size=4)
    assert not np.allclose(a, b)
    np.testing.assert_array_equal(a, named_stream(7, "stale_coverage").normal(size=4))


def test_a_command_delay_off_the_nmpc_grid_arrives_within_the_period():
    """14 ms = 7 inner-loop ticks: the first NMPC command reaches the flight controller at
    tick 7, mid-period. Until then the flight is the 20 ms one's (hover thrust held); the
    first command is the same one the undelayed flight acts on at once."""
    s = spec(duration=1.0)

    def cmd(delay_s):
        r = run_scenario(dataclasses.replace(s, command_delay_s=delay_s))
        sent = r.truth[[c for c in r.truth.columns if c.startswith("thrust_cmd_")]].to_numpy()
        nmpc = r.streams["nmpc_command"]
        return sent, nmpc[[c for c in nmpc.columns if c.startswith("rotor_")]].to_numpy(), r

    sent14, nmpc14, late = cmd(0.014)
    sent20, nmpc20, _ = cmd(0.020)
    _, nmpc0, _ = cmd(0.0)
    np.testing.assert_allclose(sent14[:7], sent20[:7], rtol=0, atol=1e-12)
    assert np.abs(sent14[7] - sent20[7]).max() > 1e-6
    np.testing.assert_allclose(nmpc14[2], nmpc0[0], rtol=0, atol=1e-12)   # logged on arrival
    np.testing.assert_allclose(nmpc14[:2], nmpc20[:2], rtol=0, atol=1e-12)
    assert late.metrics["diverged"] == 0.0
    with pytest.raises(SpinidError, match="inner-loop period"):
        run_scenario(dataclasses.replace(s, command_delay_s=0.015))


# ------------------------------------------------------------ the candidate mechanisms


def _profile_at_upper(m):
    return UncertaintyProfile(**{m.name: m.bounds[1]})


def test_estimator_side_mechanisms_leave_the_physics_unchanged():
    """Every estimator-side mechanism changes only what the controller is told: the truth
    airframe, its rotor-level terms, the disturbances, the yaw law, the flight controller's
    settings and the controller's model stay the spec's."""
    s = spec()
    for m in mech.mechanisms():
        if m.side != "estimator" or m.flag:
            continue
        out = apply_uncertainty(s, _profile_at_upper(m))
        assert out != s, m.name
        assert out.airframe is s.airframe, m.name
        for f in ("disturbances", "truth_rotor_aero", "yaw_law", "indi", "rates",
                  "rotor_thrust_noise", "command_delay_s", "use_indi", "trajectory", "seed"):
            assert getattr(out, f) == getattr(s, f), (m.name, f)
        np.testing.assert_array_equal(model_parameters(out.resolved_nominal()).vector(),
                                      model_parameters(s.resolved_nominal()).vector())
    # and a hook corrupts the controller's view only: the estimated rate, not the truth's
    prof = UncertaintyProfile(spin_rate_scale_error=0.03)
    r = run_scenario(apply_uncertainty(spec(duration=2.0), prof))
    base = run_scenario(spec(duration=2.0))
    wz_odo = r.streams["odometry"]["omega_body_z_radps"][50:]
    wz_true = np.interp(r.streams["odometry"]["t_s"][50:], r.truth["t_s"], r.truth["omega_z_radps"])
    assert np.median(wz_odo / wz_true) == pytest.approx(1.03, abs=0.003)
    assert base.metrics["omega_z_mean_radps"] == pytest.approx(r.metrics["omega_z_mean_radps"],
                                                              rel=0.01)


def _hook_output(name, value, omega, n_k=1, seed=3):
    """The hook's corruption of a perfect estimate of a level state spinning at ``omega``."""
    from spinid.model import state as S

    m = mech.REGISTRY[name]
    s = spec()
    hook = m.odometry_hook(value, s, n_k, 0.01, named_stream(seed, m.stream) if m.stream
                           else None)
    truth = np.zeros(S.N_RIGID)
    truth[S.Q] = (1.0, 0.0, 0.0, 0.0)
    truth[S.W.start + 2] = omega
    out = []
    for k in range(n_k):
        x = np.concatenate([truth, np.zeros(3)])
        hook(k, x, truth)
        out.append(x - np.concatenate([truth, np.zeros(3)]))
    return np.array(out), S


@pytest.mark.parametrize("name, power", [("spin_rate_scale_error", 1),
                                         ("lidar_imu_time_offset_s", 1)])
def test_rate_and_time_offset_errors_grow_linearly_with_the_spin(name, power):
    m = mech.REGISTRY[name]
    (d5,), S = _hook_output(name, m.bounds[1], 5.0)
    (d10,), _ = _hook_output(name, m.bounds[1], 10.0)
    if name == "spin_rate_scale_error":
        assert d5[S.W.start + 2] == pytest.approx(0.03 * 5.0, rel=1e-12)
        a5, a10 = d5[S.W.start + 2], d10[S.W.start + 2]
    else:         # yaw of the attitude error quaternion: 2 asin(q_z) = Omega dt
        a5, a10 = 2 * np.arcsin(d5[S.Q.start + 3]), 2 * np.arcsin(d10[S.Q.start + 3])
        assert a5 == pytest.approx(5.0 * m.bounds[1], rel=1e-9)
    assert a10 / a5 == pytest.approx(2.0 ** power, rel=1e-9)


def test_extrinsic_tilt_is_fixed_in_the_body_and_hurts_the_slow_spinner_more():
    """A 0.5 deg LiDAR tilt: the same attitude error at every rate (hook), and in closed-loop
    hover the position error, ~ g eps / Omega^2, is larger on prototype III (4.7 rad/s) than
    on prototype I (11 rad/s)."""
    m = mech.REGISTRY["lidar_extrinsic_tilt_rad"]
    (d5,), S = _hook_output(m.name, m.bounds[1], 5.0)
    (d10,), _ = _hook_output(m.name, m.bounds[1], 10.0)
    np.testing.assert_allclose(d5, d10, rtol=0, atol=1e-15)
    prof = _profile_at_upper(m)
    err = {}
    for proto in ("I", "III"):
        s = spec(proto, duration=6.0)
        err[proto] = (run_scenario(apply_uncertainty(s, prof)).metrics["e_rmse_truth_m"]
                      - run_scenario(s).metrics["e_rmse_truth_m"])
    assert err["III"] > 1.5 * err["I"] > 0


@pytest.mark.parametrize("name, omega_power", [("stale_coverage_m_per_s", -1),
                                               ("motion_distortion_m_per_radps", 1)])
def test_perception_coupled_odometry_error_scales_with_the_spin(name, omega_power):
    """The position error's standard deviation (20 000 ticks, 3 axes) follows Omega^power."""
    m = mech.REGISTRY[name]
    sd = {}
    for omega in (4.0, 8.0):
        d, S = _hook_output(name, m.bounds[1], omega, n_k=20000)
        sd[omega] = float(np.std(d[:, S.P]))
        np.testing.assert_array_equal(d[:, S.Q.start:], 0.0)        # position only
    assert sd[8.0] / sd[4.0] == pytest.approx(2.0 ** omega_power, rel=0.15)
    if name == "stale_coverage_m_per_s":
        assert sd[4.0] == pytest.approx(0.02 * 2 * np.pi / 4.0, rel=0.25)


def _angular_acceleration(spec_, omega_z, v_body=(0.0, 0.0, 0.0)):
    """The truth plant's ``(omega_dot, v_dot)`` at a level state with hover thrusts."""
    from spinid.model.allocation import hover_thrusts
    from spinid.model.state import W, hover_state
    from spinid.sim.plant import rhs_function, truth_parameters

    af = spec_.airframe
    f0 = hover_thrusts(af)
    x = hover_state(np.zeros(3), f0, omega_z)
    x[W.start - 3:W.start] = v_body                       # world = body at level, yaw 0
    p = truth_parameters(af, spec_.resolved_yaw_law(), dict(spec_.truth_rotor_aero)).vector()
    fn = rhs_function(af.n_rotors)
    xd = np.asarray(fn(x, f0, np.zeros(3), np.zeros(3), np.zeros(3), np.ones(af.n_rotors),
                       p)[0]).ravel()
    return xd[W], xd[W.start - 3:W.start]


def test_rotor_drag_adds_yaw_damping_linear_in_the_spin():
    s = spec()
    heavy = apply_uncertainty(s, UncertaintyProfile(rotor_drag_k_d=8e-5))
    dyaw = {w: _angular_acceleration(heavy, w)[0][2] - _angular_acceleration(s, w)[0][2]
            for w in (5.0, 10.0)}
    assert dyaw[5.0] < 0                                   # it resists the spin
    assert dyaw[10.0] / dyaw[5.0] == pytest.approx(2.0, rel=1e-6)


def test_translational_lift_moment_of_advancing_rotors_is_linear_in_spin_and_speed():
    """The advancing/retreating part of the k_h moment, M(v, W) - M(v, 0) - M(0, W) + M(0, 0),
    doubles with the spin and with the speed."""
    s = spec()
    lift = apply_uncertainty(s, UncertaintyProfile(rotor_translational_lift_k_h=1e-3))

    def cross(w, v):
        def acc(sp, ww, vv):
            return _angular_acceleration(sp, ww, (vv, 0.0, 0.0))[0]
        return ((acc(lift, w, v) - acc(s, w, v)) - (acc(lift, 0.0, v) - acc(s, 0.0, v))
                - (acc(lift, w, 0.0) - acc(s, w, 0.0)))

    c = cross(5.0, 3.0)[:2]
    assert np.linalg.norm(c) > 1e-3
    np.testing.assert_allclose(cross(10.0, 3.0)[:2], 2 * c, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(cross(5.0, 6.0)[:2], 2 * c, rtol=1e-6, atol=1e-9)


def test_indi_filter_phase_lag_at_the_spin_frequency_grows_linearly_with_the_spin():
    from spinid.sim.indi import filter_coefficients

    m = mech.REGISTRY["indi_cutoff_hz"]
    b0, b1, b2, a1, a2 = filter_coefficients(m.bounds[0], 500.0)

    def lag(omega):
        z = np.exp(-1j * omega / 500.0)
        return -np.angle((b0 + b1 * z + b2 * z * z) / (1 + a1 * z + a2 * z * z))

    assert lag(10.0) / lag(5.0) == pytest.approx(2.0, rel=0.02)
    out = apply_uncertainty(spec(), UncertaintyProfile(indi_cutoff_hz=20.0))
    assert out.indi.cutoff_hz == 20.0 and out.airframe is out.airframe


def test_simulate_flies_a_profile_like_the_sweep(tmp_path, capsys):
    """`spinid simulate --uncertainty P` is the sweep's run of that seed under P."""
    import json

    from spinid.cli import main
    from spinid.design.plan import SweepPlan
    from spinid.design.runs import run_task

    prof = load_profile(data_path("uncertainty", "prototypes_I_II_III.toml"))
    path = save_profile(dataclasses.replace(prof, provenance={}), tmp_path / "p.toml")
    plan = SweepPlan(load_airframe("II"), (0.65,), (2.0,), flight_duration_s=6.0,
                     yaw_law=prof.yaw_law)
    task = next(t for t in plan.survey_tasks() if t.key.task == "lemniscate")
    swept = run_task(task, prof).metrics
    assert main(["simulate", "--airframe", "II", "--speed", "2", "--duration", "6",
                 "--seed", str(task.seed), "--uncertainty", str(path), "--json"]) == 0
    flown = json.loads(capsys.readouterr().out)
    assert flown["uncertainty"]["drag_ratio"] == 2.75
    for k in ("e_rmse_m", "df_rms_n", "u95", "omega_z_mean_radps"):
        assert flown["metrics"][k] == pytest.approx(swept[k], rel=1e-12), k


# ------------------------------------------------------------------------------ the screen


def test_a_mechanism_defined_here_is_screened(test_mechanism, tmp_path):
    """The registry is the one place: a mechanism of this file alone goes through the screen
    (table row, verdict, report) and the calibration's search, with no other edit."""
    from spinid.design.executor import ExecutorConfig
    from spinid.design.screen import ScreenDesign, run_screen
    from spinid.report.check import parse
    from spinid.report.screen import screen_report

    design = ScreenDesign(load_airframe("II"), (0.5, 0.75), (5.0,),
                          ("test_mass_ratio", "drag_ratio"), trajectories=2,
                          hover_duration_s=5.0, spin_window_s=3.0, flight_duration_s=7.0)
    result = run_screen(design, ExecutorConfig(jobs=1))
    table = result.table
    assert list(table.index) == ["test_mass_ratio", "drag_ratio"]
    assert table.loc["test_mass_ratio", "stable steps"] == 2
    assert np.isfinite(table.loc["test_mass_ratio", "mu* ln e5"])
    assert table.loc["drag_ratio", "mu ln e5"] > 0.5          # more drag, more error
    # 6 Morris profiles, the all-defaults one and each mechanism alone at its two bounds
    assert result.n_runs == (2 * 3 + 1 + 4) * 2 * 2
    assert set(result.extremes["mechanism"]) == {"test_mass_ratio", "drag_ratio"}
    assert table.loc["drag_ratio", "d ln e5 at upper"] > 0.5  # drag x 4 alone
    assert result.verdict().startswith("measured at 5 m/s: e_RMSE ratio alpha 0.5 / 0.75")
    html = screen_report(result).write(tmp_path / "screen.html").read_text()
    page = parse(html)
    assert "test_mass_ratio" in html and len(page.images) == 2 and not page.errors


@pytest.mark.parametrize("argv, message", [
    (["--mechanisms", "bogus"], r"--mechanisms: unknown mechanism 'bogus'"),
    (["--mechanisms", "lever_arm_compensated"], r"lever_arm_compensated is a flag"),
    (["--alpha", "0.5"], r"--alphas: the spin slope needs at least two"),
    (["--trajectories", "0"], r"--trajectories must be in \[1, 100\]"),
])
def test_screen_command_refuses_bad_requests_in_one_line(argv, message, tmp_path, capsys):
    import re

    from spinid.cli import main

    assert main(["screen-mechanisms", *argv, "-o", str(tmp_path / "s.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]), err
    assert not (tmp_path / "s.csv").exists()


def test_a_mechanism_defined_here_enters_the_calibrations_design(test_mechanism):
    """... and the calibration's emulator design takes it from the registry's entry (its
    bounds, grid and prior), with no other edit."""
    from spinid.design.calibration import BayesSettings, RunSettings, design_spec

    spec = design_spec(SearchSpace((Parameter.of(test_mechanism),), FIXED), RunSettings(),
                       BayesSettings(design_points=8, design_test=0))
    (inp,) = spec.mechanisms
    assert (inp.name, inp.lower, inp.upper, inp.quantum) == ("test_mass_ratio", 0.9, 1.2, 0.01)
    assert (inp.prior_mean, inp.prior_sd) == test_mechanism.prior


def test_morris_statistics_are_salibs_on_a_complete_design():
    from SALib.analyze import morris as morris_analyze

    from spinid.design.screen import ScreenDesign, elementary_effects, morris_statistics

    d = ScreenDesign(load_airframe("II"), (0.5, 0.75),
                     mechanisms=("drag_ratio", "turbulence_mps", "rotor_drag_k_d"),
                     trajectories=6)
    X = d.sample()
    lo, hi = np.array(d.problem()["bounds"]).T
    u = (X - lo) / (hi - lo)
    y = 2.0 * u[:, 0] - u[:, 1] ** 2 + 3.0 * u[:, 0] * u[:, 2]
    ours = morris_statistics(elementary_effects(d, X, y))
    ref = morris_analyze.analyze(d.problem(), X, y, num_levels=d.levels, seed=0)
    for k in ("mu", "mu_star", "sigma"):
        np.testing.assert_allclose(ours[k], ref[k], rtol=1e-10, atol=1e-12)
    y[1] = np.nan                                  # an unstable point drops its two steps
    assert ours["n"].sum() - morris_statistics(elementary_effects(d, X, y))["n"].sum() == 2


def test_stability_losses_name_the_value_on_the_unstable_side():
    from spinid.design.screen import ScreenDesign, stability_steps

    d = ScreenDesign(load_airframe("II"), (0.5, 0.75),
                     mechanisms=("estimator_latency_s", "drag_ratio"), trajectories=1)
    X = np.array([[0.01, 1.0], [0.05, 1.0], [0.05, 2.0]])
    steps = stability_steps(d, X, np.array([True, False, False]))
    assert steps == {"estimator_latency_s": [(0.05, True)], "drag_ratio": []}


def test_motor_spin_down_lag_rectifies_a_once_per_revolution_command_linearly_in_spin():
    """Eq. (11) with a 3x slower spin-down: a command modulated at the spin rate leaves the
    delivered thrust above the command on average by ~ (tau_down - tau_up) A Omega / pi,
    almost twice as much at twice the spin (exactly while Omega tau_down << 1: 0.3 and 0.6
    here); symmetric motors leave no offset."""
    from spinid.model.allocation import hover_thrusts
    from spinid.model.state import F, hover_state
    from spinid.sim.plant import rhs_function, truth_parameters

    af = spec().airframe
    n, f0 = af.n_rotors, hover_thrusts(af)
    fn = rhs_function(n)
    law = spec().resolved_yaw_law()

    def offset(ratio, omega, amplitude=0.5, dt=1e-3):
        p = truth_parameters(af, law, None, ratio).vector()
        x = hover_state(np.zeros(3), f0, 0.0)
        t_end = 4 * 2 * np.pi / omega
        diffs = []
        for t in np.arange(0.0, t_end, dt):
            u = f0 + amplitude * np.sin(omega * t)
            fd = np.asarray(fn(x, u, np.zeros(3), np.zeros(3), np.zeros(3), np.ones(n),
                               p)[0]).ravel()[F(n)]
            x[F(n)] += dt * fd
            if t > 2 * 2 * np.pi / omega:
                diffs.append(x[F(n)][0] - u[0])
        return float(np.mean(diffs))

    tau = af.motor_time_constant_s
    slow, fast = offset(3.0, 5.0), offset(3.0, 10.0)
    assert slow == pytest.approx(2 * tau * 0.5 * 5.0 / np.pi, rel=0.1)
    assert 1.75 < fast / slow < 2.0
    assert abs(offset(1.0, 10.0)) < 0.02 * fast
    s = apply_uncertainty(spec(), UncertaintyProfile(motor_spin_down_ratio=2.0))
    assert s.motor_spin_down_ratio == 2.0 and s.airframe is s.airframe
