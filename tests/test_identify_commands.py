"""Thrust from motor commands (logs without rotor speeds): simulate and recover, real logs."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from test_identify_synth import quad_airframe, simulate

from spinid.identify import FitOptions, fit_logs
from spinid.logs import schema as S
from spinid.model.airframe import AeroCoefficients

F_MAX_N = 6.0          #: true thrust of a full command per rotor
CURVE = 0.4            #: true thrust-curve factor (THR_MDL_FAC) of the PWM case
PERMUTATION = [2, 4, 1, 3]   #: output channel of motors 1..4 (PWM_MAIN_FUNCn = 100 + motor)


@functools.cache
def _flights():
    af = quad_airframe()
    tabs = simulate(af, seeds=[21, 22], duration_s=30.0, speed_mps=[2.0, 4.0])
    return af, tuple(tabs)


def _commands_only(tab, kind: str):
    """The simulated log with rotor speeds replaced by motor commands: the thrust set-point
    (before the motor lag) as a PX4 normalised command or as PWM through a thrust curve."""
    N = 4
    f = tab[S.thrust_command(N)].to_numpy() / F_MAX_N
    out = tab.drop(columns=S.rotor_speed(N) + S.rotor_accel(N) + S.thrust_command(N))
    out.attrs = {"spinid": dict(tab.attrs["spinid"])}
    if kind == "normalised":
        out[S.motor_command(N)] = f
        params = {"THR_MDL_FAC": 0.3}      # applied by PX4 after actuator_motors
    else:
        a = CURVE
        u = (-(1 - a) + np.sqrt((1 - a) ** 2 + 4 * a * f)) / (2 * a)
        pwm = np.zeros((len(tab), 6))
        for motor, ch in enumerate(PERMUTATION):
            pwm[:, ch - 1] = 1100.0 + 800.0 * u[:, motor]
        out[S.motor_pwm(6)] = pwm
        params = {f"PWM_MAIN_FUNC{ch}": 100 + m + 1 for m, ch in enumerate(PERMUTATION)}
        params.update({f"PWM_MAIN_MIN{c}": 1100 for c in range(1, 7)})
        params.update({f"PWM_MAIN_MAX{c}": 1900 for c in range(1, 7)})
    out.attrs["spinid"]["parameters"] = params
    return out


def _guess(af):
    return dataclasses.replace(af, thrust_coefficient_n_s2=None, aero=AeroCoefficients())


def _within(est, se, true, k=4.0):
    assert abs(est - true) <= k * se, f"{est} ± {se} vs {true}"


def test_normalised_commands_recover_thrust_scale_and_motor_lag():
    af, tabs = _flights()
    rep = fit_logs([_commands_only(t, "normalised") for t in tabs], _guess(af))
    cmd = rep.allocation.command
    assert rep.input == "motor commands" and cmd.signal == "motor_cmd"
    assert cmd.curve_factor == 0.0 and "THR_MDL_FAC = 0.3 from the log" in cmd.curve_source
    _within(cmd.max_thrust_n, cmd.max_thrust_stderr_n, F_MAX_N)
    assert cmd.max_thrust_n == pytest.approx(F_MAX_N, rel=0.02)
    _within(cmd.motor_time_constant_s, cmd.motor_time_constant_stderr_s,
            af.motor_time_constant_s)
    assert 0.8 <= cmd.dynamic_gain_ratio <= 1.25 and cmd.r2 > 0.5
    # the geometry is the airframe's, the drag is recovered through the command thrusts
    np.testing.assert_allclose(rep.allocation.matrix[:3], rep.allocation.matrix[:3])
    d, se = np.diag(rep.drag.value), np.diag(rep.drag.stderr)
    true = np.diag(af.aero.drag_over_mass)
    assert np.all(np.abs(d - true) <= 5 * se + 0.02 * np.abs(true)), (d, se, true)
    out = rep.to_json()
    assert out["input"] == "motor commands"
    assert out["allocation"]["command"]["max_thrust_n"] == pytest.approx(cmd.max_thrust_n)
    assert any("thrust from normalised motor commands" in n for n in out["notes"])
    assert any("tau_ip omitted: rotor speeds not logged" in n for n in out["notes"])


def test_pwm_outputs_identify_the_thrust_curve_without_thr_mdl_fac():
    af, tabs = _flights()
    rep = fit_logs([_commands_only(t, "pwm") for t in tabs], _guess(af))
    cmd = rep.allocation.command
    assert cmd.signal == "motor_pwm" and cmd.channels == tuple(PERMUTATION)
    assert cmd.curve_source.startswith("identified")
    _within(cmd.curve_factor, cmd.curve_factor_stderr, CURVE)
    _within(cmd.max_thrust_n, cmd.max_thrust_stderr_n, F_MAX_N)
    _within(cmd.motor_time_constant_s, cmd.motor_time_constant_stderr_s,
            af.motor_time_constant_s)


def test_command_model_round_trips_through_params(tmp_path):
    from spinid.identify import read_allocation, write_params
    from spinid.validate import held_out

    af, tabs = _flights()
    logs = [_commands_only(t, "normalised") for t in tabs]
    rep = fit_logs(logs[:1], _guess(af))
    write_params(rep, tmp_path / "p.toml")
    alloc = read_allocation(tmp_path / "p.toml")
    assert alloc.command == rep.allocation.command and alloc.thrust_coefficient is None
    res = held_out(logs[1:], af.with_aero(rep.aero()), alloc)
    assert res.input_source.startswith("motor commands")
    v = res.translational
    assert v["drag"]["vector"] < v["rigid_body"]["vector"]


def test_full_allocation_needs_rotor_speeds():
    from spinid.errors import IdentificationError

    af, tabs = _flights()
    with pytest.raises(IdentificationError, match="motor commands only"):
        fit_logs([_commands_only(tabs[0], "normalised")], _guess(af),
                 FitOptions(allocation="full"))


def test_pwm_mapped_as_normalised_command_is_an_error():
    from spinid.errors import LogError
    from spinid.logs.signals import _check_normalised

    with pytest.raises(LogError, match=r"reach 1711.*pulse widths"):
        _check_normalised(np.array([[1500.0, 1711.0]]), "x.ulg: topic actuator_outputs")


def test_fit_report_shows_allocation_notes_and_r2_per_row(tmp_path):
    import html

    from spinid.logs import write_table
    from spinid.report.identification import fit_report

    af, tabs = _flights()
    tab = _commands_only(tabs[0], "normalised")
    path = write_table(tab, tmp_path / "cmd.parquet")
    rep = fit_logs([tab], _guess(af))
    fit_report(rep, [tab], [path], tmp_path / "r.html")
    text = html.unescape((tmp_path / "r.html").read_text())
    assert "Allocation matrix M" in text and "Thrust from motor commands (motor_cmd)" in text
    assert f"{rep.allocation.command.max_thrust_n:.4g}" in text
    assert "R^2 per row" in text and "pitch" in text
    for note in rep.notes:
        assert note.split(":")[0] in text
    assert "time alignment" in text and "tau_ip omitted" in text


def test_identified_map_checks_flag_an_impossible_map():
    from spinid.identify.allocation import AllocationFit, AllocationModel, check_identified_map

    af = quad_airframe()
    N = af.n_rotors
    pos = 0.01 * af.rotor_positions_m[:, :2]                # 1.5 mm arms
    dirs = np.array([1.0, -1.0, 1.0, 1.0])                  # cannot balance yaw
    G = np.vstack([pos[:, 1], -pos[:, 0], -dirs * 0.01])
    model = AllocationModel(1e-6, np.vstack([np.ones(N), G]), dirs, None, "identified")
    fit = AllocationFit(model, 1e-8, G * 1e-6, np.zeros((3, N)), pos, np.full(N, 0.01), None,
                        "HAC", {"roll": 0.9, "pitch": 0.028, "yaw": 0.5})
    warns = check_identified_map(fit, af)
    text = " | ".join(warns)
    assert "rotor arm(s)" in text and "0.0015 m" in text
    assert "differ from the airframe's" in text and "cannot balance yaw" in text
    assert "pitch 0.028" in text
    line = np.array([[0.1, -0.1], [-0.1, 0.1], [0.1, -0.1001], [-0.1, 0.1001]])  # on a line
    G = np.vstack([line[:, 1], -line[:, 0], -af.rotor_spin_directions * 0.0125])
    flat = AllocationFit(AllocationModel(1e-6, np.vstack([np.ones(N), G]),
                                         af.rotor_spin_directions, None, "identified"),
                         1e-8, G * 1e-6, np.zeros((3, N)), line, np.full(N, 0.0125), None,
                         "HAC", {"roll": 0.9, "pitch": 0.9, "yaw": 0.9})
    (warn,) = check_identified_map(flat, af)
    assert "condition number" in warn and "nearly singular" in warn
    good = AllocationFit(AllocationModel.from_airframe(af), 1e-8, None, None,
                         af.rotor_positions_m[:, :2], np.full(N, af.torque_coefficient_m),
                         None, "HAC", {"roll": 0.9, "pitch": 0.9, "yaw": 0.9})
    assert check_identified_map(good, af) == []


def test_coarse_input_is_warned_and_strict_refuses(tmp_path, capsys):
    from spinid.cli import main
    from spinid.logs import write_table

    af, tabs = _flights()
    tab = _commands_only(tabs[0], "normalised")
    rate = 1.0 / float(np.median(np.diff(tab[S.TIME])))
    hold = np.floor(tab[S.TIME].to_numpy() * 8.0)           # commands logged at 8 Hz
    first = np.concatenate([[0], np.flatnonzero(np.diff(hold)) + 1])
    idx = first[np.searchsorted(first, np.arange(len(tab)), side="right") - 1]
    tab[S.motor_command(4)] = tab[S.motor_command(4)].to_numpy()[idx]
    tab.attrs["spinid"].update(rate_hz=rate, signals={"motor_cmd": {
        "topic": "actuator_motors", "native_rate_hz": 8.0}})
    path = write_table(tab, tmp_path / "slow.parquet")
    (tmp_path / "af.toml").write_text(_airframe_toml(af))
    args = ["fit", "logs", str(path), "--airframe", str(tmp_path / "af.toml"), "-o",
            str(tmp_path / "p.toml")]
    assert main(args + ["--json"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert any("logged at 8 Hz against the 100 Hz table" in w for w in out["warnings"])
    assert main(args + ["--strict"]) != 0
    assert "--strict:" in capsys.readouterr().err



def _airframe_toml(af) -> str:
    """The airframe as a TOML file's text (no k_t: the fit identifies the command model)."""
    import tomli_w

    return tomli_w.dumps({"body": {"mass_kg": af.mass_kg,
                                   "inertia_kg_m2": af.inertia_kg_m2.tolist()},
                          "rotors": {"layout": "custom",
                                     "positions_m": af.rotor_positions_m.tolist(),
                                     "spin_directions": af.rotor_spin_directions.tolist(),
                                     "torque_coefficient_m": af.torque_coefficient_m,
                                     "motor_time_constant_s": af.motor_time_constant_s,
                                     "thrust_min_n": af.thrust_min_n,
                                     "thrust_max_n": af.thrust_max_n}})
