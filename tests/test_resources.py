"""Run-time data ship inside the package; no command reads or writes the source checkout."""

from __future__ import annotations

from pathlib import Path

import spinid
from spinid.cli import main
from spinid.design.compare import PAPER_TABLE, load_paper_table
from spinid.design.sweep import calibrated_profile_path, resolve_uncertainty
from spinid.logs.profiles import PROFILE_DIR
from spinid.logs.typestore import SHIPPED_MSG_DIR
from spinid.model.airframe import PROTOTYPE_DIR
from spinid.model.yaw_damping import CALIBRATION_TABLE, load_calibration_table
from spinid.resources import data_path

PACKAGE = Path(spinid.__file__).resolve().parent


def test_every_runtime_data_location_is_inside_the_package():
    for path in (PAPER_TABLE, CALIBRATION_TABLE, calibrated_profile_path(), PROFILE_DIR,
                 SHIPPED_MSG_DIR, PROTOTYPE_DIR):
        assert path.exists(), path
        assert path.resolve().is_relative_to(PACKAGE / "data"), path
    assert data_path("reference").is_dir()


def test_shipped_tables_and_profile_load():
    assert {"II"} <= set(load_paper_table()["prototype"])
    assert len(load_calibration_table()) == 3
    shipped = resolve_uncertainty("calibrated").provenance
    assert shipped["prototypes"] == ["I", "II", "III"]
    assert [r["held_out"] for r in shipped["leave_one_out"]] == ["I", "II", "III"]


def test_calibrate_uncertainty_requires_an_output_path(capsys):
    rc = main(["calibrate-uncertainty", "--prototype", "II"])
    err = capsys.readouterr().err
    assert rc == 2 and "--output" in err
