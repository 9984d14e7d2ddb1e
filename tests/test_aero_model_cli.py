"""``--regressors`` on ``spinid fit logs`` and ``spinid validate held-out`` (issue 15): the
params carry the model, the held-out table gains its tier, the report lists the terms."""

from __future__ import annotations

import json
import tomllib

from test_identify_cli import flights, run  # noqa: F401  (the module fixture)


def test_rotor_aero_fit_params_tier_and_report(flights, capsys, tmp_path):  # noqa: F811
    d, (a, b, c, hover), af = flights
    params, report = tmp_path / "params.toml", tmp_path / "fit.html"
    rc, out, err = run(capsys, "fit", "logs", a, b, "--airframe", af, "-o", params,
                       "--regressors", "rotor-aero", "--report", report, "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert res["regressors"] == "rotor-aero"
    model = res["aero_model"]
    assert model["library"]["library"] == "rotor-aero"
    assert model["cross_validation"]["method"] == "leave-one-log-out over 2 logs"
    assert len(model["cross_validation"]["folds"]) == 2
    selected = {k: t for k, t in model["terms"].items() if t["selected"]}
    assert selected and all("value" in t and t["stderr"] > 0 for t in selected.values())
    doc = tomllib.loads(params.read_text())
    assert set(doc["aero_model"]["terms"]) == set(model["terms"])
    assert "aero" in doc                                   # the paper groups stay as before
    html = report.read_text()
    assert "Regressor library: rotor-aero" in html and next(iter(selected)) in html

    rc, out, err = run(capsys, "validate", "held-out", c, "--airframe", af, "--params", params,
                       "--json")
    assert rc == 0, err
    tab = json.loads(out)
    assert tab["regressors"] == "rotor-aero"
    for q in ("translational", "angular"):
        assert set(tab[q]) == {"rigid_body", "drag", "drag_residual", "regressors"}
        assert tab[q]["regressors"]["vector"] < tab[q]["rigid_body"]["vector"]
    rc, out, _ = run(capsys, "validate", "held-out", c, "--airframe", af, "--params", params)
    assert "rotor-aero regressors" in out
    rc, out, err = run(capsys, "validate", "held-out", c, "--airframe", af, "--params", params,
                       "--regressors", "paper", "--json")
    assert rc == 0 and "regressors" not in json.loads(out)["translational"]

    user = tmp_path / "terms.toml"
    user.write_text('base = "paper"\n[[terms]]\nname = "k_x"\nforce = "-speed * v"\n')
    rc, _, err = run(capsys, "validate", "held-out", c, "--airframe", af, "--params", params,
                     "--regressors", user)
    assert rc != 0 and "differs from the library" in err and len(err.strip().splitlines()) == 1


def test_bad_regressors_are_one_line_errors(flights, capsys, tmp_path):  # noqa: F811
    d, (a, b, c, hover), af = flights
    params = tmp_path / "p.toml"
    for spec, what in (("bem", "paper, rotor-aero or a FILE.toml"),
                       (tmp_path / "missing.toml", "no such file")):
        rc, _, err = run(capsys, "fit", "logs", a, "--airframe", af, "-o", params,
                         "--regressors", spec)
        assert rc != 0 and what in err and len(err.strip().splitlines()) == 1, err
        assert not params.exists()
    bad = tmp_path / "evil.toml"
    bad.write_text("[[terms]]\nname = 'x'\nforce = '''__import__(\"os\").getcwd()'''\n")
    rc, _, err = run(capsys, "fit", "logs", a, "--airframe", af, "-o", params,
                     "--regressors", bad)
    assert rc != 0 and "evil.toml" in err and "only the functions" in err
    # a params file without [aero_model] cannot give a rotor-aero tier
    rc, _, err = run(capsys, "fit", "logs", a, b, "--airframe", af, "-o", params)
    assert rc == 0, err
    rc, _, err = run(capsys, "validate", "held-out", c, "--airframe", af, "--params", params,
                     "--regressors", "rotor-aero")
    assert rc != 0 and "has no [aero_model]" in err
