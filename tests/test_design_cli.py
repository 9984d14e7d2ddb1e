"""``spinid sweep-alpha`` argument errors: one line on stderr, exit 2, nothing written."""

import pytest

from spinid.cli import main
from spinid.model.airframe import PROTOTYPE_DIR


@pytest.fixture
def weak_airframe(tmp_path):
    """Prototype II with 5 N rotors: alpha = 0.9 would need 5.22 N on the front rotor."""
    p = tmp_path / "weak.toml"
    text = (PROTOTYPE_DIR / "prototype_II.toml").read_text()
    p.write_text(text.replace("thrust_max_n = 7.0", "thrust_max_n = 5.0"))
    return p


BAD = [
    (["--alpha", "0.5,1.2"], "--alpha: alpha 1.2 is outside (0, 1)"),
    (["--alpha", "0"], "--alpha: alpha 0 is outside (0, 1)"),
    (["--alpha-range", "0.4:0.9"], "--alpha-range: '0.4:0.9' is not of the form start:stop:step"),
    (["--alpha-range", "0.4:0.9:0"], "--alpha-range: step must be > 0"),
    (["--alpha-range", "0.2:1.0:0.2"], "--alpha-range: alpha 1 is outside (0, 1)"),
    (["--alpha", "0.5", "--alpha-range", "0.4:0.9:0.1"], "mutually exclusive"),
    (["--speeds", ""], "--speeds: empty speed list"),
    (["--speeds", "2,-1"], "--speeds: reference speed -1 m/s must be > 0"),
    (["--seeds", "0"], "--seeds: must be >= 1"),
    (["--jobs", "0"], "--jobs: must be >= 1"),
    (["--scheduler", "tcp://127.0.0.1:8786"], "--scheduler: only valid with --executor dask"),
    (["--executor", "ray"], "--executor: must be one of process, dask"),
    (["--rule", "best"], "--rule: must be one of margin, pareto"),
    (["--u95-margin", "-1"], "--u95-margin: must be >= 0"),
    (["--hover-duration", "5"], "--hover-duration: 5 s leaves no 12 s steady-hover window"),
    (["--airframe", "nope.toml"], "nope.toml: no such file"),
]


@pytest.mark.parametrize("args,message", BAD)
def test_bad_arguments_give_one_line_and_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "sweep.csv"
    assert main(["sweep-alpha", *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("spinid: error: ") and message in err
    assert not out.exists()


def test_allocation_that_cannot_hover(tmp_path, capsys, weak_airframe):
    out = tmp_path / "sweep.csv"
    assert main(["sweep-alpha", "--airframe", str(weak_airframe), "--alpha", "0.5,0.9",
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "alpha 0.9: " in err and "cannot hover: rotor 1" in err
    assert not out.exists()


def test_output_is_required(capsys):
    assert main(["sweep-alpha", "--alpha", "0.5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "-o: missing" in err
