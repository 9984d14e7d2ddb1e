"""Static-bench simulation (``spinid simulate-bench``) and compressed simulator logs."""

import json

import numpy as np
import pandas as pd
import pytest

from spinid.cli import main
from spinid.errors import SpinidError
from spinid.identify import fit_bench, read_bench_csv
from spinid.logs.ingest import read_log
from spinid.model.airframe import load_airframe
from spinid.sim.bench import BenchConfig, bench_csv_text, simulate_bench, write_bench_csv
from spinid.sim.logwriter import write_log
from spinid.sim.models import truth_airframe
from spinid.sim.runner import ScenarioSpec, run_scenario


@pytest.mark.parametrize("rotor", [1, 2])
def test_bench_sweep_recovers_airframe_k_t_and_kappa_within_stated_tolerance(tmp_path, rotor):
    af = load_airframe("II")
    path = write_bench_csv(simulate_bench(af, BenchConfig(rotor=rotor), seed=3),
                           tmp_path / "bench.csv")
    res = fit_bench(read_bench_csv(path))
    # 96 readings, 0.5 % load-cell noise: k_t to 0.5 %, kappa_tau to 1 %, truth within 4 se
    assert res.thrust_coefficient_n_s2 == pytest.approx(af.thrust_coefficient_n_s2, rel=5e-3)
    assert res.torque_coefficient_m == pytest.approx(af.torque_coefficient_m, rel=1e-2)
    assert abs(res.thrust_coefficient_n_s2 - af.thrust_coefficient_n_s2) \
        < 4 * res.thrust_coefficient_stderr
    # noise is real: the fit residual is at the stated load-cell level, not zero
    assert 0.01 < res.thrust_rms_n < 0.06
    torque = pd.read_csv(path, comment="#")["torque_n_m"]
    d = af.rotor_spin_directions[rotor - 1]
    assert np.sign(torque.median()) == -d          # reaction -d kappa f (eq. 1)


def test_bench_sweep_is_stepped_up_and_down_and_deterministic():
    af = load_airframe("I")
    cfg = BenchConfig(n_steps=5, readings_per_step=3)
    a, b = simulate_bench(af, cfg, seed=7), simulate_bench(af, cfg, seed=7)
    assert bench_csv_text(a) == bench_csv_text(b)
    assert bench_csv_text(a) != bench_csv_text(simulate_bench(af, cfg, seed=8))
    w = a["rotor_speed_radps"].to_numpy().reshape(10, 3).mean(1)
    assert np.all(np.diff(w[:5]) > 0) and np.all(np.diff(w[5:]) < 0)
    top = np.sqrt(0.95 * af.thrust_max_n / af.thrust_coefficient_n_s2)
    assert w.max() == pytest.approx(top, abs=5.0)


def test_bench_bad_config_is_one_line():
    af = load_airframe("II")
    with pytest.raises(SpinidError, match="rotor must be 1..3"):
        simulate_bench(af, BenchConfig(rotor=4))
    with pytest.raises(SpinidError, match="thrust range"):
        simulate_bench(af, BenchConfig(thrust_range=(0.5, 0.2)))


def test_simulate_bench_cli_writes_csv_and_json(tmp_path, capsys):
    out = tmp_path / "b.csv"
    assert main(["simulate-bench", "--airframe", "III", "--rotor", "3", "--seed", "2",
                 "-o", str(out), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["truth"]["spin_direction"] == -1 and obj["rows"] == 96
    text = out.read_text()
    assert text.startswith("# spinid simulate-bench --airframe III --rotor 3")
    assert list(pd.read_csv(out, comment="#").columns) == [
        "rotor_speed_radps", "thrust_n", "torque_n_m"]


@pytest.fixture(scope="module")
def short_flight():
    return run_scenario(ScenarioSpec(truth_airframe(load_airframe("II")), "lemniscate", 3.0,
                                     duration_s=1.5, seed=5))


@pytest.mark.parametrize("fmt, suffix", [("mcap", "mcap"), ("ros1", "bag")])
def test_compressed_log_is_smaller_and_ingests_to_the_same_table(short_flight, tmp_path, fmt,
                                                                 suffix):
    plain, packed = tmp_path / f"plain.{suffix}", tmp_path / f"packed.{suffix}"
    write_log(short_flight, plain, fmt=fmt)
    write_log(short_flight, packed, fmt=fmt, compress=True)
    assert packed.stat().st_size < 0.6 * plain.stat().st_size
    pd.testing.assert_frame_equal(read_log(packed), read_log(plain), check_like=True)
    again = tmp_path / f"again.{suffix}"
    write_log(short_flight, again, fmt=fmt, compress=True)
    assert again.read_bytes() == packed.read_bytes()


def test_db3_compression_is_refused(short_flight, tmp_path):
    with pytest.raises(SpinidError, match="not db3"):
        write_log(short_flight, tmp_path / "x.db3", fmt="db3", compress=True)
