"""``spinid fit logs`` / ``spinid validate held-out``: files, JSON keys, one-line errors."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from test_identify_synth import PAPER_II, random_aero, simulate

from spinid.cli import main
from spinid.logs import schema as S
from spinid.logs import write_table
from spinid.model.airframe import PROTOTYPE_DIR, load_airframe

TRUTH = random_aero(np.random.default_rng(8), PAPER_II)


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """Two lemniscate flights and one hover of the tricopter, as canonical Parquet tables,
    and an airframe file without [aero]."""
    d = tmp_path_factory.mktemp("cli")
    af = PAPER_II.with_aero(TRUTH)
    tabs = simulate(af, seeds=[61, 62, 63], duration_s=20.0, speed_mps=[3.0, 4.0, 3.5])
    (hover,) = simulate(af, seeds=[64], duration_s=16.0, hover=True)
    paths = []
    for name, tab in zip(("a", "b", "c", "hover"), [*tabs, hover], strict=True):
        tab.attrs["spinid"] = {"sources": [{"path": f"{name}.parquet"}]}
        paths.append(write_table(tab, d / f"{name}.parquet"))
    text = (PROTOTYPE_DIR / "prototype_II.toml").read_text()
    airframe = d / "af.toml"
    airframe.write_text(text[: text.index("[aero]")])
    return d, paths, airframe


def run(capsys, *args):
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_fit_then_validate_round_trip(flights, capsys, tmp_path):
    d, (a, b, c, hover), af = flights
    params = tmp_path / "params.toml"
    rc, out, err = run(capsys, "fit", "logs", a, b, hover, "--airframe", af, "-o", params,
                       "--json")
    assert rc == 0, err
    res = json.loads(out)
    for key in ("D_over_m", "c", "A_v", "B_omega", "spin"):
        assert key in res and f"{key}_stderr" in res
    assert len(res["D_over_m"]) == 3 and np.shape(res["A_v"]) == (3, 3)
    assert set(res["spin"]) >= {"omega_z_mean", "omega_z_std", "T_s", "window"}
    assert res["spin"]["log"] == str(hover)        # the table file given, not its source
    assert "HAC" in res["uncertainty"] and res["input"] == "rotor_speed"
    np.testing.assert_allclose(res["D_over_m"], np.diag(TRUTH.drag_over_mass), rtol=0.05)
    doc = tomllib.loads(params.read_text())
    assert set(doc["aero"]) == {"drag_over_mass_per_s", "residual_bias_n_m",
                                "residual_velocity_n_s", "residual_rate_n_m_s"}
    assert {"stderr", "ci95_low", "ci95_high", "spin", "diagnostics"} <= set(doc)
    merged = load_airframe(af, params=params)             # loadable as --params
    np.testing.assert_allclose(np.diag(merged.aero.drag_over_mass), res["D_over_m"])

    table = tmp_path / "table.csv"
    rc, out, err = run(capsys, "validate", "held-out", c, "--airframe", af, "--params", params,
                       "-o", table, "--json")
    assert rc == 0, err
    val = json.loads(out)
    for q in ("translational", "angular"):
        assert set(val[q]) == {"rigid_body", "drag", "drag_residual"}
        assert set(val[q]["drag"]) == {"x", "y", "z", "vector"}
    assert val["translational"]["drag"]["vector"] < val["translational"]["rigid_body"]["vector"]
    assert val["angular"]["drag_residual"]["vector"] < 0.5 * val["angular"]["rigid_body"][
        "vector"]
    assert val["input"].startswith("thrust_command")
    assert table.read_text().splitlines()[0] == "quantity,model,x,y,z,vector"
    rc, out, _ = run(capsys, "validate", "held-out", c, "--airframe", af, "--params", params)
    assert rc == 0 and "+ drag + rotational residual" in out


def test_text_output_and_hover_only_nulls(flights, capsys, tmp_path):
    d, (a, b, c, hover), af = flights
    params = tmp_path / "p.toml"
    rc, out, err = run(capsys, "fit", "logs", hover, "--airframe", af, "-o", params, "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert res["A_v"] is None and res["A_v_stderr"] is None and "not identifiable" in \
        res["A_v_reason"]
    assert "residual_velocity_n_s" not in tomllib.loads(params.read_text())["aero"]
    assert "A_v" in tomllib.loads(params.read_text())["diagnostics"]["not_identified"]
    rc, out, err = run(capsys, "fit", "logs", hover, "--airframe", af, "-o", params)
    assert rc == 0 and "A_v       not identifiable" in out and f"wrote {params}" in out
    rc, _, err = run(capsys, "fit", "logs", hover, "--airframe", af, "-o", params, "--strict")
    assert rc == 2 and err.startswith("spinid: error: --strict: D_over_m")
    assert len(err.strip().splitlines()) == 1


def one_line_error(capsys, *args) -> str:
    rc, _, err = run(capsys, *args)
    assert rc == 2 and err.startswith("spinid: error: ") and len(err.strip().splitlines()) == 1
    return err


def test_bad_inputs_are_one_line_errors(flights, capsys, tmp_path):
    d, (a, b, c, hover), af = flights
    out = tmp_path / "p.toml"
    from spinid.logs import read_table

    tab = read_table(a)
    no_rotors = write_table(tab.drop(columns=S.rotor_speed(3) + S.rotor_accel(3)),
                            tmp_path / "norotor.parquet")
    err = one_line_error(capsys, "fit", "logs", no_rotors, "--airframe", af, "-o", out)
    assert "lacks rotor speeds" in err and "rotor_speed_1_radps" in err
    short = write_table(tab[tab[S.TIME] < 2.0], tmp_path / "short.parquet")
    err = one_line_error(capsys, "fit", "logs", short, "--airframe", af, "-o", out)
    assert "too short" in err
    err = one_line_error(capsys, "fit", "logs", a, "--airframe", af, "-o", out, "--strict")
    assert "spin: " in err and "no 12 s steady-hover window" in err
    err = one_line_error(capsys, "fit", "logs", a, "--airframe", af, "-o", out,
                         "--window", "50:60")
    assert "holds 0 samples" in err
    err = one_line_error(capsys, "fit", "logs", a, "--airframe", af, "-o", out,
                         "--window", "x")
    assert "expected t0:t1" in err
    err = one_line_error(capsys, "fit", "logs", a, "--airframe", af, "-o", a)
    assert "would overwrite the input log" in err
    err = one_line_error(capsys, "fit", "logs", a, "--airframe", af, "-o", out, "--loss", "l1")
    assert "--loss must be one of ols, huber" in err
    err = one_line_error(capsys, "validate", "held-out", c, "--airframe", af, "--params",
                         tmp_path / "absent.toml")
    assert "absent.toml: no such file" in err
    assert not out.exists()


def test_report_files(flights, capsys, tmp_path):
    d, (a, b, c, hover), af = flights
    params, html, vhtml = tmp_path / "p.toml", tmp_path / "fit.html", tmp_path / "val.html"
    rc, _, err = run(capsys, "fit", "logs", a, hover, "--airframe", af, "-o", params,
                     "--report", html)
    assert rc == 0, err
    text = html.read_text()
    assert "Fit residuals" in text and "Spin rate" in text and "Spectra" in text
    # residuals, a_B, omega_dot, spin rate: interactive over their print fallbacks; the PSDs
    assert text.count('data-interactive="bokeh"') == 5 and text.count('class="print-fallback"') == 4
    rc, _, err = run(capsys, "validate", "held-out", c, "--airframe", af, "--params", params,
                     "--report", vhtml)
    assert rc == 0, err
    vtext = vhtml.read_text()
    assert "held-out" in vtext and vtext.count('class="print-fallback"') == 2


@pytest.mark.parametrize(("kw", "msg"), [
    ({"loss": "l1"}, "--loss must be one of ols, huber"),
    ({"drag_structure": "sparse"}, "--drag must be one of diagonal, full"),
    ({"allocation": "guess"}, "--allocation must be one of auto, airframe, thrust, full"),
    ({"time_offset": "soon"}, "--time-offset must be auto, off or a number"),
    ({"window": (5.0, 1.0)}, "t1 must be larger than t0"),
    ({"min_rate_radps": float("nan")}, "min_rate_radps must be a finite number"),
])
def test_fit_options_are_validated_on_construction(kw, msg):
    from spinid.errors import OptionError
    from spinid.identify import FitOptions

    with pytest.raises(OptionError, match=msg):
        FitOptions(**kw)


def test_fit_logs_flags_take_their_defaults_and_help_from_fit_options():
    import dataclasses

    import typer

    from spinid.cli.fit import fit_app
    from spinid.identify.options import DEFAULTS, FitOptions

    cmd = typer.main.get_command(fit_app).commands["logs"]
    by_flag = {o: p for p in cmd.params for o in getattr(p, "opts", ())}
    flagged = [f for f in dataclasses.fields(FitOptions) if f.metadata["flag"]]
    assert len(flagged) >= 9
    for f in flagged:
        param = by_flag[f.metadata["flag"]]
        assert param.default == getattr(DEFAULTS, f.name), f.name
        assert param.help == f.metadata["help"], f.name
