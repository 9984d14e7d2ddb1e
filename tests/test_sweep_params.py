"""``sweep-alpha --params`` / ``calibrate-uncertainty --params``: the truth plant flies the
identified model at every alpha (issue 24, item 1; spinid.sim.flown)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from spinid.cli import main
from spinid.design.plan import SweepPlan
from spinid.digest import file_sha256
from spinid.model.airframe import load_airframe
from spinid.sim.flown import load_flown_model

ROOT = Path(__file__).resolve().parents[1]
TRUTH = ROOT / "datasets" / "truth" / "prototype_II.toml"
#: one hover (the shortest the 12 s spin window allows) and one 5 m/s lemniscate per sweep
QUICK = ["--alpha", "0.65", "--speeds", "5", "--no-gates", "--duration", "6",
         "--hover-duration", "12.5", "--jobs", "1", "--no-progress"]


def _params(tmp_path: Path, name: str, drag_scale: float = 1.0, extra: dict | None = None
            ) -> Path:
    """A params file with the truth's [aero], D/m scaled by ``drag_scale``."""
    aero = dict(tomllib.loads(TRUTH.read_text())["aero"])
    aero["drag_over_mass_per_s"] = (drag_scale * np.asarray(aero["drag_over_mass_per_s"])).tolist()
    path = tmp_path / name
    path.write_text(tomli_w.dumps({"aero": aero, **(extra or {})}))
    return path


def _sweep(tmp_path: Path, params: Path, capsys) -> dict:
    out = tmp_path / f"{params.stem}.csv"
    assert main(["sweep-alpha", *QUICK, "--params", str(params), "-o", str(out),
                 "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_sweep_flies_the_params_drag(tmp_path, capsys):
    """Doubling D/m against halving it raises the simulated e_RMSE at 5 m/s. The calibrated
    profile's unmodelled drag (truth = drag_ratio x the identified D/m the NMPC knows) makes
    the truth's extra force proportional to the params' D/m, so more drag tracks worse;
    measured 0.091 m (x0.5) and 0.253 m (x2) at alpha 0.65, seed 0. The provenance names the
    file and its hash."""
    low, high = _params(tmp_path, "half.toml", 0.5), _params(tmp_path, "double.toml", 2.0)
    e_low = _sweep(tmp_path, low, capsys)
    e_high = _sweep(tmp_path, high, capsys)
    rmse = [d["rows"][0]["e_rmse"]["5"] for d in (e_low, e_high)]
    assert rmse[1] > 1.5 * rmse[0], rmse
    assert e_high["params"]["file"] == str(high)
    assert e_high["params"]["sha256"] == file_sha256(high)
    assert "alpha-independent" in e_high["params"]["carry_over"]


def test_plan_applies_the_model_at_every_alpha(tmp_path):
    """Paper terms replace the base's at every alpha (groups the file lacks keep the base's);
    an [aero_model]'s rotor-level terms ride on every run of the plan."""
    partial = tmp_path / "drag_only.toml"
    partial.write_text(tomli_w.dumps({"aero": {"drag_over_mass_per_s": [0.5, 0.6, 0.2]}}))
    base = load_airframe("II")
    plan = SweepPlan(base, (0.5, 0.75), (3.0,), flown=load_flown_model(partial))
    for a in plan.alphas:
        af = plan.airframe(a)
        np.testing.assert_allclose(np.diag(af.aero.drag_over_mass), [0.5, 0.6, 0.2])
        np.testing.assert_array_equal(af.aero.residual_rate, base.aero.residual_rate)
        assert af.alpha == pytest.approx(a)
    assert all(t.rotor_aero == () for t in plan.survey_tasks())



def test_rotor_terms_travel_with_every_task(tmp_path):
    """A model with rotor-level terms (written as `fit logs --regressors rotor-aero` writes
    them) puts its rotor terms on every run and its paper terms on every airframe."""
    from spinid.identify.features import resolve_library

    lib = resolve_library("rotor-aero", "diagonal", 3)
    coef = {"D_over_m_xx": 0.3, "D_over_m_yy": 0.31, "D_over_m_zz": 0.14, "k_d": 6.5e-5}
    assert set(coef) <= set(lib.names)
    doc = {"aero": {"drag_over_mass_per_s": [0.3, 0.31, 0.14]},
           "aero_model": {"library": lib.describe(),
                          "terms": {n: {"value": v, "selected": True}
                                    for n, v in coef.items()}}}
    path = tmp_path / "model.toml"
    path.write_text(tomli_w.dumps(doc))
    flown = load_flown_model(path)
    assert dict(flown.rotor_terms) == {"k_d": 6.5e-5}
    plan = SweepPlan(load_airframe("II"), (0.5, 0.8), (2.0,), flown=flown)
    assert {t.rotor_aero for t in plan.survey_tasks()} == {(("k_d", 6.5e-5),)}
    np.testing.assert_allclose(np.diag(plan.airframe(0.8).aero.drag_over_mass),
                               [0.3, 0.31, 0.14])
    # the yaw row of B_omega is not in the model: zero, as the truth replaces it anyway
    assert plan.airframe(0.8).aero.residual_rate[2, 2] == 0.0


def test_bad_params_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[spin]\nomega_z_mean_radps = 1.0\n")
    rc = main(["sweep-alpha", *QUICK, "--params", str(bad), "-o", str(tmp_path / "s.csv")])
    err = capsys.readouterr().err
    assert rc == 2 and "bad.toml" in err and "[aero]" in err
    assert not (tmp_path / "s.csv").exists()
