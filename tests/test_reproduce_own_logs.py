"""``make reproduce`` on your own logs (issue 24, item 2): a ROS 2 MAVROS + FAST-LIVO2 bag, a
ROS 1 bag, both written by rosbags' writers, and a real PX4 ULog with motor commands only
(``../shared/data/px4``; that part skips cleanly without it).

Each step runs when its inputs exist, else one line names what is missing; the sweep flies
the fitted params.toml; the reports link each other. The tricopter flights are closed-loop
simulations of prototype II (truth ``datasets/truth/prototype_II.toml``); the ROS 2 bag
carries what MAVROS and FAST-LIVO2 log (pose, world velocity, IMU, ESC rpm; no thrust
commands, no reference), resampled from the simulated log's canonical table.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from spinid.logs import schema

ROOT = Path(__file__).resolve().parents[1]
TRUTH_DRAG = np.diag(tomllib.loads((ROOT / "datasets/truth/prototype_II.toml").read_text())
                     ["aero"]["drag_over_mass_per_s"])
#: one alpha, one speed, short runs: the chain, not the design result, is under test here
SWEEP = ("SWEEP_ARGS=--alpha 0.65 --speeds 3 --duration 6 --hover-duration 12.5 --no-gates "
         "--jobs 1 --no-progress")
#: (trajectory, speed [m/s], duration [s], seed): fit set and held-out flight
FLIGHTS = {"hover": ("hover", 0.0, 14.0, 11), "lem_3": ("lemniscate", 3.0, 7.0, 12),
           "lem_5": ("lemniscate", 5.0, 9.0, 13), "lem_4": ("lemniscate", 4.0, 8.0, 14)}


class TableFlight:
    """The ``Flight`` interface of tests/test_logs_synth.py over a canonical table (linear
    interpolation; quaternions renormalised), so the MAVROS message builder of
    tests/test_logs_profiles.py writes a simulated flight."""

    def __init__(self, table):
        self.t = table[schema.TIME].to_numpy()
        self.table = table
        self.duration_s = float(self.t[-1] - self.t[0])

    def _at(self, cols, t):
        t = np.asarray(t, dtype=float) + self.t[0]
        return np.column_stack([np.interp(t, self.t, self.table[c].to_numpy()) for c in cols])

    def times(self, rate_hz):
        return np.arange(int(self.duration_s * rate_hz)) / rate_hz

    def position(self, t):
        return self._at(schema.POSITION, t)

    def velocity(self, t):
        return self._at(schema.VELOCITY, t)

    def quaternion(self, t):
        q = self._at(schema.QUATERNION, t)
        return q / np.linalg.norm(q, axis=1, keepdims=True)

    def omega_b(self, t):
        return self._at(schema.ANGULAR_RATE, t)

    def specific_force_b(self, t):
        return self._at(schema.SPECIFIC_FORCE, t)

    def rotor_speeds(self, t):
        return self._at(schema.rotor_speed(3), t)


@pytest.fixture(scope="module")
def flights():
    from spinid.model.airframe import load_airframe
    from spinid.sim.runner import ScenarioSpec, run_scenario

    af = load_airframe(ROOT / "datasets/truth/prototype_II.toml")
    return {name: run_scenario(ScenarioSpec(af, trajectory=task, speed_mps=v or 2.0,
                                            duration_s=d, seed=s))
            for name, (task, v, d, s) in FLIGHTS.items()}


def _make(tmp: Path, *assignments: str) -> subprocess.CompletedProcess:
    make = shutil.which("make")
    if make is None:
        pytest.skip("GNU make is not installed")
    bin_dir = Path(sys.executable).parent
    proc = subprocess.run([make, "--no-print-directory", "-o", str(bin_dir / "spinid"),
                           "reproduce", f"BIN={bin_dir}", f"REPORTS={tmp}", *assignments],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def _lines(out: str, prefix: str) -> list[str]:
    return [line for line in out.splitlines() if line.startswith(prefix)]


def _check_chain(tmp: Path, out: str, fit_motor_ran: bool) -> None:
    skipped = _lines(out, "== skipped")
    assert skipped[0].startswith("== skipped spinid fit bench: no BENCH_CSVS given")
    motor = [s for s in skipped if "fit motor" in s]
    if fit_motor_ran:
        assert not motor and "tau_m" in out
    else:     # one line naming the log and what it lacks
        assert len(motor) == 1 and "lacks thrust_cmd_<i>_n" in motor[0], motor
    params = tomllib.loads((tmp / "params.toml").read_text())
    np.testing.assert_allclose(params["aero"]["drag_over_mass_per_s"], TRUTH_DRAG, rtol=0.15)
    assert (tmp / "validate.csv").is_file() and (tmp / "validate.html").is_file()
    sweep = (tmp / "sweep.html").read_text(encoding="utf-8")
    assert f"--params {tmp}/params.toml" in out and "params.toml" in sweep
    for name, others in (("fit", ("validate", "sweep")), ("sweep", ("fit", "validate"))):
        page = (tmp / f"{name}.html").read_text(encoding="utf-8")
        assert all(f'href="{o}.html"' in page for o in others), name


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["ros2", "ros1"])
def test_reproduce_on_a_ros2_mavros_bag_and_a_ros1_bag(tmp_path, flights, fmt):
    """ROS 2 (MAVROS + FAST-LIVO2 topics, rosbags' mcap writer): no thrust commands, so fit
    motor is skipped with one line; ROS 1 (the simulator's topics, rosbags' ROS 1 writer):
    every step runs. Both fit D/m within 15 % of the truth and the sweep flies it."""
    from test_logs_profiles import mavros_messages
    from test_logs_synth import make_typestore, write_rosbag

    from spinid.sim.logwriter import write_log

    bags = tmp_path / fmt
    bags.mkdir()
    store = make_typestore(ros1=False)
    for name, result in flights.items():
        if fmt == "ros2":
            msgs = mavros_messages(TableFlight(result.table), store, esc_order=(0, 1, 2))
            msgs["/mavros/esc_status/status"] = msgs.pop("/mavros/esc_status")   # ROS 2 name
            write_rosbag(bags / name, msgs, store, storage="mcap")
        else:
            write_log(result, bags / f"{name}.bag", fmt="ros1")
    suffix = ".bag" if fmt == "ros1" else ""
    fit = " ".join(str(bags / f"{n}{suffix}") for n in ("hover", "lem_3", "lem_5"))
    out_dir = tmp_path / "out"
    proc = _make(out_dir, "AIRFRAME=II", f"FIT_LOGS={fit}",
                 f"HELDOUT_LOGS={bags / ('lem_4' + suffix)}", SWEEP)
    _check_chain(out_dir, proc.stdout, fit_motor_ran=fmt == "ros1")


@pytest.mark.slow
def test_reproduce_on_a_commands_only_px4_ulog(tmp_path, shared_data):
    """battery_brownout.ulg: motor commands only, no rotor speeds, a quadrotor. fit motor is
    skipped (it lacks thrust commands and rotor speeds), fit logs identifies the thrust curve
    from the commands, no held-out log is given, and the sweep is skipped: a quadrotor has no
    rear-arm alpha. Each skip is one line naming what is missing."""
    from spinid.identify.allocation import px4_rotor_geometry
    from spinid.logs import read_log

    log = shared_data / "px4" / "battery_brownout.ulg"
    if not log.is_file():
        pytest.skip(f"{log} absent")
    pos, dirs = px4_rotor_geometry(read_log(log).attrs["spinid"]["parameters"])
    quad = tmp_path / "quad.toml"
    quad.write_text(tomli_w.dumps({
        "name": "px4-quad", "body": {"mass_kg": 2.0, "inertia_kg_m2": [0.03, 0.03, 0.05]},
        "rotors": {"layout": "custom", "positions_m": pos.tolist(),
                   "spin_directions": dirs.tolist(), "torque_coefficient_m": 0.016,
                   "motor_time_constant_s": 0.03, "thrust_min_n": 0.0, "thrust_max_n": 30.0}}))
    out_dir = tmp_path / "out"
    proc = _make(out_dir, f"AIRFRAME={quad}", f"FIT_LOGS={log}", "HELDOUT_LOGS=", SWEEP)
    skipped = _lines(proc.stdout, "== skipped")
    assert [s.split(":")[0] for s in skipped] == [
        "== skipped spinid fit bench", "== skipped spinid fit motor",
        "== skipped spinid validate held-out", "== skipped spinid sweep-alpha"], skipped
    assert "lacks thrust_cmd_<i>_n and rotor_speed_<i>_radps" in skipped[1]
    assert "no HELDOUT_LOGS given" in skipped[2] and "not 'tricopter'" in skipped[3]
    params = tomllib.loads((out_dir / "params.toml").read_text())
    assert params["allocation"]["command"]["max_thrust_n"] > 0     # thrust curve from commands
    assert (out_dir / "fit.html").is_file() and not (out_dir / "sweep.csv").exists()
