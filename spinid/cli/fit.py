"""CLI: ``spinid fit logs|bench|motor`` and ``spinid validate held-out`` (issue 4).

Thin wrappers around :mod:`spinid.identify` and :mod:`spinid.validate`: read the logs
(raw logs through :func:`spinid.logs.read_log`, or canonical ``.parquet`` tables written by
``spinid ingest``), call the library, print text or one JSON object, write outputs
atomically, and optionally an HTML report (:mod:`spinid.report`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from spinid.cli.guard import guarded
from spinid.errors import IdentificationError, OptionError
from spinid.identify import options
from spinid.identify.options import DEFAULTS
from spinid.jsonsafe import json_safe

fit_app = typer.Typer(help="Identify model parameters (paper Sec. IV-B).", no_args_is_help=True)
validate_app = typer.Typer(help="Validate identified models on held-out logs (Sec. VI-C).",
                           no_args_is_help=True)

Logs = Annotated[list[Path], typer.Argument(
    help="Flight logs (any format `spinid inspect` reads) or canonical .parquet tables.")]
AirframeOpt = Annotated[str, typer.Option(
    "--airframe", help="Airframe TOML (or a prototype name I, II, III).")]
Profile = Annotated[str | None, typer.Option(
    "--profile", help="Topic profile name or .toml (default: detect).")]
Topics = Annotated[Path | None, typer.Option(
    "--topics", help="Topic-map TOML overriding the profile's topics/fields/units/frames.")]
MsgDirs = Annotated[list[Path] | None, typer.Option(
    "--msg-dir", help="Directory of extra .msg definitions (<pkg>/msg/<Name>.msg).")]
Rate = Annotated[float | None, typer.Option("--rate", help="Table rate [Hz] for raw logs.")]


def _fit_flag(name: str) -> typer.models.OptionInfo:
    """The typer option of :class:`~spinid.identify.options.FitOptions` field ``name``: its
    flag and help from the field (the default is ``DEFAULTS.<name>``)."""
    flag, text = options.flag(name)
    return typer.Option(flag, help=text)


TimeOffsetOpt = Annotated[str, _fit_flag("time_offset")]
ReportOpt = Annotated[Path | None, typer.Option("--report", help="Write an HTML report.")]
RegressorsOpt = Annotated[str, _fit_flag("regressors")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]
IfReadyOpt = Annotated[bool, typer.Option(
    "--if-ready", help="When a log lacks what this command needs (as `spinid inspect` judges "
    "it), print one line naming the log and what is missing and exit 0 without writing "
    "anything (make reproduce on your own logs).")]
#: the parameters of fit/validate that name files read (spinid.cli.guard)
_LOG_INPUTS = ("logs", "airframe", "profile", "topics", "msg_dir")


def register(app: typer.Typer) -> None:
    """Add ``fit`` and ``validate`` to the root app."""
    app.add_typer(fit_app, name="fit")
    app.add_typer(validate_app, name="validate")


# ------------------------------------------------------------------ helpers


def _read(paths: list[Path], profile, topics, msg_dirs, rate) -> list:
    from spinid.logs import read_any

    return [read_any(p, profile=profile, topic_map=topics, msg_dirs=msg_dirs or (),
                     rate_hz=rate) for p in paths]


def skipped(command: str, tables: list, paths: list[Path]) -> str | None:
    """The one line saying why ``command`` cannot run on these tables (the first log that
    lacks an input, by :func:`spinid.identify.readiness.command_readiness`), or ``None``."""
    from spinid.identify.readiness import command_readiness

    for tab, path in zip(tables, paths, strict=True):
        verdict = command_readiness(tab.columns, tab.attrs["spinid"])[command]
        if verdict.startswith("no: "):
            return f"== skipped spinid {command}: {path}: {verdict[len('no: '):]}"
    return None


def parse_window(text: str | None) -> tuple[float, float] | None:
    """``--window t0:t1`` [s] as a pair (``None`` when not given)."""
    if text is None:
        return None
    try:
        t0, t1 = (float(x) for x in text.split(":"))
    except ValueError:
        raise OptionError(f"--window {text!r}: expected t0:t1 in seconds") from None
    return t0, t1


def _parse_time_offset(text: str) -> str | float:
    if text in ("auto", "off"):
        return text
    try:
        return float(text)
    except ValueError:
        raise OptionError(f"--time-offset {text!r}: expected auto, off or seconds") from None


def _fmt(value, stderr) -> str:
    v, s = np.atleast_1d(value), np.atleast_1d(stderr)
    if v.ndim == 1:
        return "[" + ", ".join(f"{a:+.4g} ± {b:.2g}" for a, b in zip(v, s, strict=True)) + "]"
    return "\n".join("    " + _fmt(a, b) for a, b in zip(v, s, strict=True))


# ------------------------------------------------------------------ fit logs


@fit_app.command("logs")
@guarded(inputs=(*_LOG_INPUTS, "regressors"), outputs=("output", "report"), distinct=("logs",))
def fit_logs_cmd(
    logs: Logs,
    airframe: AirframeOpt,
    output: Annotated[Path, typer.Option("-o", "--output", help="Params TOML to write.")],
    profile: Profile = None,
    topics: Topics = None,
    msg_dir: MsgDirs = None,
    rate: Rate = None,
    window: Annotated[str | None, typer.Option(
        "--window", help="Spin-rate window t0:t1 [s] in the first log (default: detect a "
        f"{DEFAULTS.window_s:g} s steady hover).")] = None,
    drag: Annotated[str, _fit_flag("drag_structure")] = DEFAULTS.drag_structure,
    nonneg_drag: Annotated[bool, _fit_flag("nonnegative_drag")] = DEFAULTS.nonnegative_drag,
    loss: Annotated[str, _fit_flag("loss")] = DEFAULTS.loss,
    uncertainty: Annotated[str, _fit_flag("uncertainty")] = DEFAULTS.uncertainty,
    allocation: Annotated[str, _fit_flag("allocation")] = DEFAULTS.allocation,
    select: Annotated[str, _fit_flag("select")] = DEFAULTS.select,
    seed: Annotated[int, _fit_flag("seed")] = DEFAULTS.seed,
    time_offset: TimeOffsetOpt = DEFAULTS.time_offset,
    regressors: RegressorsOpt = DEFAULTS.regressors,
    strict: Annotated[bool, typer.Option(
        "--strict", help="Fail if any group (D/m, c, A_v, B_omega, spin) cannot be "
        "determined.")] = False,
    report: ReportOpt = None,
    as_json: JsonOpt = False,
    psd: Annotated[bool, typer.Option("--psd", help="Also list the spectral peaks of every "
                                      "flight (the hover over its steady window; spinid."
                                      "validate.spectra; --json: key psd).")] = False,
    if_ready: IfReadyOpt = False,
) -> None:
    """Fit D/m (eq. 9), c, A_v, B_omega (eqs. 8, 10) and the steady spin rate.

    --json keys: D_over_m (3 diagonal values or 3x3), c (3), A_v (3x3), B_omega (3x3), spin
    {omega_z_mean, omega_z_std, T_s, window, log}, each with *_stderr, *_ci95 and *_reason
    (null values with a reason when the logs cannot determine a group), plus uncertainty,
    identifiability, allocation, selection, input, scores_r2, notes, logs, airframe, params,
    regressors and, unless --regressors paper, aero_model {library, terms {name: value,
    stderr, ci95, unit, selected, separability, reason}, cross_validation, uncertainty}.
    """
    from spinid.identify import FitOptions, fit_logs, write_params
    from spinid.model.airframe import load_airframe

    opts = FitOptions(drag_structure=drag, nonnegative_drag=nonneg_drag, loss=loss,
                      uncertainty=uncertainty, allocation=allocation, select=select,
                      window=parse_window(window), seed=seed,
                      time_offset=_parse_time_offset(time_offset), regressors=regressors)
    af = load_airframe(airframe)
    if regressors != "paper":
        from spinid.identify.features import resolve_library

        resolve_library(regressors, drag, af.n_rotors)     # bad --regressors fails here
    tables = _read(logs, profile, topics, msg_dir, rate)
    if if_ready and (why := skipped("fit logs", tables, logs)):
        typer.echo(why)
        return
    rep = fit_logs(tables, af, opts)
    missing = [f"{k}: {g.reason}" for k, g in rep.groups.items() if not g.identified]
    if rep.spin is None:
        missing.append(f"spin: {rep.spin_reason}")
    if strict and (missing or rep.warnings):
        raise IdentificationError("--strict: " + "; ".join(missing + rep.warnings))
    write_params(rep, output)
    spectra = None
    if psd or report is not None:
        from spinid.validate.spectra import fit_log_spectra

        spectra = fit_log_spectra(rep, tables)
    if report is not None:
        from spinid.report.identification import fit_report

        fit_report(rep, tables, logs, report, spectra=spectra)
    if as_json:
        out = rep.to_json()
        out["params"] = str(output)
        if psd:
            out["psd"] = [s.as_dict() for s in spectra]
        typer.echo(json.dumps(json_safe(out)))
        return
    typer.echo(_fit_text(rep, output))
    for s in spectra if psd else ():
        typer.echo(s.text())


def _fit_text(rep, output: Path) -> str:
    lines = [f"fitted {len(rep.logs)} log(s) with airframe {rep.airframe.name}: "
             f"{rep.selection.n_selected} samples ({rep.selection.note})"]
    for name, g in rep.groups.items():
        if not g.identified:
            lines.append(f"{name:<9} not identifiable: {g.reason}")
            continue
        val, se = g.value, g.stderr
        if name == "D_over_m" and rep.options.drag_structure == "diagonal":
            val, se = np.diag(val), np.diag(se)
        body = _fmt(val, se)
        lines.append(f"{name:<9} {body}" if "\n" not in body else f"{name}\n{body}")
        if g.note:
            lines.append(f"          note: {g.note}")
    if rep.spin is not None:
        s = rep.spin
        lines.append(f"spin      Omega_z = {s.omega_z_mean_radps:.3f} ± {s.omega_z_std_radps:.3f}"
                     f" rad/s, T_s = {s.T_s_s:.3f} s, window {s.window[0]:.2f}-"
                     f"{s.window[1]:.2f} s of {rep.spin_log}")
    else:
        lines.append(f"spin      not determined: {rep.spin_reason}")
    if rep.aero_model is not None:
        lines.append(_aero_model_text(rep.aero_model))
    lines.append(f"allocation {rep.allocation_text()}")
    rows = rep.scores_rows
    if rows:
        lines.append("R^2 per row: " + "; ".join(
            f"{k} " + ", ".join(f"{a} {v:.3f}" for a, v in r.items())
            for k, r in rows.items() if r))
    lines.append(f"uncertainty: {rep.uncertainty()}")
    lines += [f"note: {n}" for n in rep.notes]
    lines += [f"warning: {w}" for w in rep.warnings]
    lines.append(f"wrote {output}")
    return "\n".join(lines)


def _aero_model_text(est) -> str:
    cv = est.cv_
    head = (f"regressors {est.library.name}: {len(est.selected())} of {len(est.terms_)} terms "
            "selected")
    if cv is not None:
        head += f" ({cv.method}, STLSQ threshold {cv.threshold:.3g})"
    lines = [head]
    for t in est.terms_:
        if t.selected:
            lines.append(f"  {t.name:<14}{t.value:+.4g} ± {t.stderr:.2g} {t.unit}")
    left = [t for t in est.terms_ if not t.selected and t.reason
            and t.reason.startswith("not identifiable")]
    lines += [f"  {t.name:<14}{t.reason}" for t in left]
    return "\n".join(lines)


# ------------------------------------------------------------------ fit bench / motor


@fit_app.command("bench")
def fit_bench_cmd(
    csv: Annotated[Path, typer.Argument(help="Bench CSV: rotor_speed_radps,thrust_n"
                                        "[,torque_n_m] (one row per operating point).")],
    as_json: JsonOpt = False,
) -> None:
    """Fit k_t (thrust = k_t w^2) and kappa_tau (torque = kappa_tau thrust) from a bench."""
    from spinid.identify import fit_bench, read_bench_csv

    res = fit_bench(read_bench_csv(csv))
    if as_json:
        typer.echo(json.dumps(json_safe(res.as_dict())))
        return
    kappa = ("n/a (no torque_n_m column)" if res.torque_coefficient_m is None else
             f"{res.torque_coefficient_m:.5g} ± {res.torque_coefficient_stderr:.2g} m")
    typer.echo(f"k_t       {res.thrust_coefficient_n_s2:.5g} ± "
               f"{res.thrust_coefficient_stderr:.2g} N s^2 (RMS {res.thrust_rms_n:.3g} N)\n"
               f"kappa_tau {kappa}\n{res.n_points} points; {res.uncertainty}")


@fit_app.command("motor")
@guarded(inputs=_LOG_INPUTS, distinct=("logs",))
def fit_motor_cmd(logs: Logs, airframe: AirframeOpt, profile: Profile = None,
                  topics: Topics = None, msg_dir: MsgDirs = None, rate: Rate = None,
                  as_json: JsonOpt = False, if_ready: IfReadyOpt = False) -> None:
    """Fit the motor time constant tau_m of eq. (11) from thrust commands vs rotor speeds."""
    from spinid.identify import MotorLagEstimator
    from spinid.model.airframe import load_airframe

    af = load_airframe(airframe)
    tables = _read(logs, profile, topics, msg_dir, rate)
    if if_ready and (why := skipped("fit motor", tables, logs)):
        typer.echo(why)
        return
    res = MotorLagEstimator(af).fit(tables).result_
    if as_json:
        typer.echo(json.dumps(json_safe(res.as_dict())))
        return
    typer.echo(f"tau_m {res.motor_time_constant_s * 1e3:.2f} ± {res.stderr_s * 1e3:.2g} ms "
               f"(thrust scale {res.thrust_scale:.4f}, RMS {res.rms_n:.3g} N); "
               f"{res.uncertainty}")


# ------------------------------------------------------------------ validate held-out


@validate_app.command("held-out")
@guarded(inputs=(*_LOG_INPUTS, "params", "regressors"), outputs=("output", "report"),
         distinct=("logs",))
def held_out_cmd(
    logs: Logs,
    airframe: AirframeOpt,
    params: Annotated[Path, typer.Option("--params", help="Params TOML from `spinid fit "
                                         "logs`.")],
    output: Annotated[Path | None, typer.Option("-o", "--output", help="Write the table as "
                                                "CSV.")] = None,
    profile: Profile = None,
    topics: Topics = None,
    msg_dir: MsgDirs = None,
    rate: Rate = None,
    time_offset: TimeOffsetOpt = DEFAULTS.time_offset,
    regressors: Annotated[str | None, typer.Option(
        "--regressors", help="Tier of a fitted regressor library: the one in --params "
        "(default), paper (leave it out), rotor-aero or FILE.toml (must be the library the "
        "params were fitted with).")] = None,
    report: ReportOpt = None,
    as_json: JsonOpt = False,
    if_ready: IfReadyOpt = False,
) -> None:
    """Held-out a_B and omega_dot RMSE (per axis and pooled vector) for the tiers rigid body,
    + translational drag, + drag + rotational residual (paper Table III), and the regressor
    library tier when the params carry one (`fit logs --regressors`).

    --json: {translational|angular: {rigid_body|drag|drag_residual[|regressors]: {x, y, z,
    vector}}, input, omega_dot_label, n_samples, logs, notes, regressors, units}.
    """
    from spinid.identify import read_allocation
    from spinid.model.airframe import load_airframe
    from spinid.validate import held_out

    offset = _parse_time_offset(time_offset)
    af = load_airframe(airframe, params)
    aero = _params_regressors(params, regressors, af.n_rotors)
    tables = _read(logs, profile, topics, msg_dir, rate)
    if if_ready and (why := skipped("validate held-out", tables, logs)):
        typer.echo(why)
        return
    with np.errstate(over="ignore", invalid="ignore"):     # overflow is reported below
        res = held_out(tables, af, read_allocation(params), time_offset=offset,
                       aero_model=aero)
    bad = res.non_finite()
    if bad:
        raise IdentificationError(f"{params}: the model's predictions overflow on the held-out "
                                  f"logs (RMSE of {', '.join(bad)} not finite); nothing written")
    if output is not None:
        res.write_csv(output)
    if report is not None:
        from spinid.report.identification import heldout_report

        heldout_report(res, logs, params, report)
    if as_json:
        typer.echo(json.dumps(json_safe(res.to_json())))
        return
    typer.echo(res.to_text() + (f"\nwrote {output}" if output is not None else ""))


def _params_regressors(params: Path, spec: str | None, n_rotors: int):
    """The fitted library of ``params`` for the ``regressors`` tier, checked against
    ``--regressors``."""
    from spinid.identify import read_aero_model
    from spinid.identify.features import resolve_library

    if spec == "paper":
        return None
    aero = read_aero_model(params)
    if spec is None:
        return aero
    if aero is None:
        raise IdentificationError(f"{params}: has no [aero_model] table; fit with "
                                  f"`spinid fit logs --regressors {spec}` first")
    wanted = resolve_library(spec, n_rotors=n_rotors).describe()
    have = aero.library.describe()
    same = ({k: v for k, v in wanted.items() if k not in ("source", "drag_structure")}
            == {k: v for k, v in have.items() if k not in ("source", "drag_structure")})
    if not same:
        raise IdentificationError(f"--regressors {spec}: differs from the library {params} was "
                                  f"fitted with ({have.get('source', have['library'])})")
    return aero
