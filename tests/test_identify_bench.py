"""Bench coefficients k_t, kappa_tau from a thrust-stand CSV; motor tau_m of eq. (11)."""

from __future__ import annotations

import numpy as np
import pytest
from test_identify_synth import PAPER_II, random_aero, simulate

from spinid.errors import IdentificationError, LogError
from spinid.identify import MotorLagEstimator, fit_bench, read_bench_csv

K_T, KAPPA = 1.5e-6, 0.0125


def write_bench(path, seed=0, n=25, sign=-1.0):
    rng = np.random.default_rng(seed)
    w = np.repeat(np.linspace(300.0, 2200.0, n // 5), 5)          # a stepped sweep
    thrust = K_T * w**2 + rng.normal(0, 0.02, w.size)               # load-cell noise
    torque = sign * KAPPA * K_T * w**2 + rng.normal(0, 3e-4, w.size)
    lines = ["# static bench, rotor 1", "rotor_speed_radps,thrust_n,torque_n_m"]
    lines += [f"{a:.3f},{b:.5f},{c:.6f}" for a, b, c in zip(w, thrust, torque, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_bench_recovers_k_t_and_kappa(tmp_path):
    res = fit_bench(read_bench_csv(write_bench(tmp_path / "bench.csv")))
    assert res.thrust_coefficient_n_s2 == pytest.approx(K_T, rel=0.01)
    assert res.torque_coefficient_m == pytest.approx(KAPPA, rel=0.02)
    assert abs(res.thrust_coefficient_n_s2 - K_T) < 4 * res.thrust_coefficient_stderr
    assert res.thrust_rms_n == pytest.approx(0.02, rel=0.4)
    assert res.n_points == 25 and "HAC" in res.uncertainty


def test_bench_without_torque_column(tmp_path):
    p = write_bench(tmp_path / "b.csv")
    text = [ln.rsplit(",", 1)[0] for ln in p.read_text().splitlines()[1:]]
    p.write_text("\n".join(text) + "\n")
    res = fit_bench(read_bench_csv(p))
    assert res.torque_coefficient_m is None and "torque_coefficient_m" not in res.as_dict()


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("thrust_n", "force"), "missing column thrust_n"),
    (lambda t: t.replace("300.000", "abc", 1), "column rotor_speed_radps row 1 is not a finite"),
])
def test_bad_bench_csv_is_one_line(tmp_path, edit, message):
    p = write_bench(tmp_path / "b.csv")
    p.write_text(edit(p.read_text()))
    with pytest.raises(LogError) as exc:
        read_bench_csv(p)
    assert message in str(exc.value) and str(p) in str(exc.value)


def test_bench_needs_distinct_speeds(tmp_path):
    p = tmp_path / "b.csv"
    p.write_text("rotor_speed_radps,thrust_n\n1000,1.5\n1000,1.5\n")
    with pytest.raises(IdentificationError, match="at least 3 bench points"):
        fit_bench(read_bench_csv(p))
    with pytest.raises(LogError, match="no such file"):
        read_bench_csv(tmp_path / "absent.csv")


def test_motor_time_constant_from_command_vs_rotor_speed():
    """Commands logged at the rate they are sent (200 Hz); tau_m = 0.02 s in the truth (a
    yaw-stable one), recovered within 4 of its own standard errors."""
    truth = PAPER_II.with_aero(random_aero(np.random.default_rng(41), PAPER_II))
    (tab,) = simulate(truth, seeds=[41], duration_s=15.0, speed_mps=4.0, rate_hz=200.0)
    est = MotorLagEstimator(PAPER_II).fit(tab)
    assert est.result_.motor_time_constant_s == pytest.approx(
        PAPER_II.motor_time_constant_s, abs=4 * est.result_.stderr_s)
    assert est.result_.thrust_scale == pytest.approx(1.0, abs=0.01)
    assert est.score(tab) > 0.99
    with pytest.raises(LogError, match="lacks thrust_cmd"):
        MotorLagEstimator(PAPER_II).fit(tab.drop(columns=[f"thrust_cmd_{i}_n" for i in (1, 2, 3)]))


def test_fit_bench_cli(tmp_path, capsys):
    import json

    from spinid.cli import main

    p = write_bench(tmp_path / "bench.csv")
    assert main(["fit", "bench", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["thrust_coefficient_n_s2"] == pytest.approx(K_T, rel=0.01)
    assert out["torque_coefficient_m"] == pytest.approx(KAPPA, rel=0.02)
    assert main(["fit", "bench", str(tmp_path / "nope.csv")]) == 2
    assert "nope.csv: no such file" in capsys.readouterr().err
