"""Held-out validation aligns the odometry stream to the gyro exactly as the fit does."""

from pathlib import Path

import pytest

from spinid.cli import main
from spinid.logs import read_log
from spinid.model.airframe import load_airframe
from spinid.validate import held_out

LOG = Path(__file__).resolve().parents[1] / "datasets" / "heldout" / "II" / "lemniscate_3.5mps.mcap"


def test_held_out_compensates_the_simulated_odometry_latency():
    table = read_log(LOG)
    af = load_airframe("II")          # the paper's coefficients: a fixed model to compare with
    auto = held_out(table, af)
    off = held_out(table, af, time_offset="off")
    assert any("lags the gyro by" in n and "advanced" in n for n in auto.notes)
    assert any("disabled" in n for n in off.notes)
    # the simulator's odometry is 4 ms late: aligning it lowers the a_B prediction error
    assert auto.translational["rigid_body"]["vector"] < off.translational["rigid_body"]["vector"]


def test_time_offset_option_is_checked(capsys, tmp_path):
    rc = main(["validate", "held-out", str(LOG), "--airframe", "II", "--params",
               str(tmp_path / "p.toml"), "--time-offset", "soon"])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--time-offset" in err


@pytest.mark.parametrize("value", ["0.004", "off"])
def test_time_offset_fixed_and_off_are_accepted(value):
    res = held_out(read_log(LOG), load_airframe("II"),
                   time_offset=value if value == "off" else float(value))
    assert res.n_samples > 100
