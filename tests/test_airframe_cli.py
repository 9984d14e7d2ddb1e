"""Airframe files: valid prototypes load; each invalid value gives its one-line error."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spinid.cli import main
from spinid.errors import AirframeError
from spinid.model.airframe import PROTOTYPE_DIR, load_airframe

GOOD = (PROTOTYPE_DIR / "prototype_II.toml").read_text()


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "af.toml"
    p.write_text(text)
    return p


def test_prototype_values_from_the_paper():
    af = load_airframe("II")
    assert af.mass_kg == 1.1245 and af.front_arm_m == 0.125 and af.alpha == 0.65
    np.testing.assert_allclose(np.diag(af.inertia_kg_m2), [5.90e-3, 5.43e-3, 4.65e-3])
    np.testing.assert_allclose(np.diag(af.aero.drag_over_mass), [0.307, 0.325, 0.145])
    assert af.aero.residual_rate[2, 2] == pytest.approx(-1.31e-3)
    assert load_airframe("I").aero.drag_over_mass is None     # identified for II only


BAD = [
    ("mass_kg = 1.1245", "mass_kg = -1.0", "body.mass_kg must be > 0"),
    ("inertia_kg_m2 = [5.90e-3, 5.43e-3, 4.65e-3]", "inertia_kg_m2 = [5.90e-3, -5.43e-3, 4.65e-3]",
     "body.inertia_kg_m2 must be positive definite"),
    ("inertia_kg_m2 = [5.90e-3, 5.43e-3, 4.65e-3]", "inertia_kg_m2 = [5.90e-3, 5.43e-3]",
     "body.inertia_kg_m2 has shape (2,)"),
    ("alpha = 0.65", "alpha = 1.5", "rotors.alpha must lie in (0, 1)"),
    ("thrust_max_n = 7.0", "thrust_max_n = 0.0005",
     "rotors.thrust_min_n must be below rotors.thrust_max_n"),
    ("drag_over_mass_per_s = [0.307, 0.325, 0.145]", "drag_over_mass_per_s = [0.3, 0.3]",
     "aero.drag_over_mass_per_s has shape (2,)"),
    ("torque_coefficient_m = 0.0125", "", "rotors.torque_coefficient_m is missing"),
    ('layout = "tricopter"', 'layout = "hexacopter"', "rotors.layout must be"),
]


@pytest.mark.parametrize("old,new,message", BAD)
def test_bad_airframe_values_give_one_line_error(tmp_path, old, new, message, capsys):
    p = write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(AirframeError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_airframe(p)
    assert main(["airframe", "check", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and str(p) in err


def test_singular_custom_allocation_is_refused(tmp_path):
    text = GOOD.replace('layout = "tricopter"', 'layout = "custom"\n'
                        'positions_m = [[0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0]]\n'
                        'spin_directions = [1, -1, 1]')
    with pytest.raises(AirframeError, match="singular allocation"):
        load_airframe(write(tmp_path, text))


def test_custom_quadrotor_layout_loads(tmp_path):
    text = GOOD.replace('layout = "tricopter"', 'layout = "custom"\n'
                        'positions_m = [[0.1, 0.1, 0], [-0.1, -0.1, 0], [0.1, -0.1, 0], '
                        '[-0.1, 0.1, 0]]\nspin_directions = [1, 1, -1, -1]')
    af = load_airframe(write(tmp_path, text))
    assert af.n_rotors == 4 and af.alpha is None


def test_not_toml_and_missing_file(tmp_path, capsys):
    p = write(tmp_path, "this is = = not toml")
    assert main(["airframe", "check", str(p)]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["airframe", "show", str(tmp_path / "nope.toml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_show_prints_allocation_and_json(capsys):
    assert main(["airframe", "show", "II"]) == 0
    out = capsys.readouterr().out
    assert "tau_n        0.2121" in out and "109.0 deg" in out and "29.250 mN m" in out
    assert main(["airframe", "show", "I", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["tau_n"] == pytest.approx(1 / 3) and doc["hoverable"]


def test_console_script_version_and_debug_traceback(tmp_path):
    exe = Path(sys.executable).parent / "spinid"
    out = subprocess.run([exe, "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("spinid ")
    bad = write(tmp_path, GOOD.replace("mass_kg = 1.1245", "mass_kg = -1.0"))
    plain = subprocess.run([exe, "airframe", "check", str(bad)], capture_output=True, text=True)
    assert plain.returncode == 2 and "Traceback" not in plain.stderr
    debug = subprocess.run([exe, "--debug", "airframe", "check", str(bad)], capture_output=True,
                           text=True)
    assert debug.returncode != 0 and "Traceback" in debug.stderr


def test_usage_errors_are_plain_and_exit_2(capsys):
    assert main(["airframe", "show"]) == 2
    err = capsys.readouterr().err
    assert "Missing argument" in err and "Traceback" not in err and "internal error" not in err
