"""End to end with the project's simulator: ``spinid simulate`` (truth plant, sensors,
NMPC + INDI, ROS 2 mcap) -> ``spinid fit logs`` -> ``spinid validate held-out``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from spinid.cli import main
from spinid.model.airframe import load_airframe

pytestmark = pytest.mark.slow


def test_simulated_logs_recover_drag_and_spin(tmp_path, capsys):
    logs = []
    for seed, (traj, speed) in enumerate((("lemniscate", 3), ("lemniscate", 4),
                                          ("lemniscate", 5), ("hover", 2))):
        path = tmp_path / f"{traj}{speed}.mcap"
        extra = ["--duration", "20"] if traj == "hover" else []
        assert main(["simulate", "--airframe", "II", "--trajectory", traj, "--speed",
                     str(speed), "--seed", str(seed), "-o", str(path), "--json", *extra]) == 0
        logs.append((path, json.loads(capsys.readouterr().out)["metrics"]))
    params = tmp_path / "p.toml"
    train = [str(p) for p, _ in logs[1:]]
    assert main(["fit", "logs", *train, "--airframe", "II", "-o", str(params), "--json"]) == 0
    fit = json.loads(capsys.readouterr().out)
    truth = load_airframe("II").aero
    np.testing.assert_allclose(fit["D_over_m"], np.diag(truth.drag_over_mass), rtol=0.05)
    hover_metrics = logs[-1][1]
    assert fit["spin"]["omega_z_mean"] == pytest.approx(hover_metrics["omega_z_mean_radps"],
                                                        abs=0.05)
    assert main(["validate", "held-out", str(logs[0][0]), "--airframe", "II", "--params",
                 str(params), "--json"]) == 0
    val = json.loads(capsys.readouterr().out)
    assert val["input"].startswith("thrust_command")
    tr, an = val["translational"], val["angular"]
    assert tr["drag"]["vector"] < tr["rigid_body"]["vector"]
    assert an["drag_residual"]["vector"] < an["rigid_body"]["vector"]
