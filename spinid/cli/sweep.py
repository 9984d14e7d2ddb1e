"""``spinid sweep-alpha``: the rear-arm parameter sweep and prototype selection (issue 6)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from spinid.cli.guard import guarded
from spinid.config import DEFAULT_AIRFRAME, HOVER_DURATION_S
from spinid.errors import DesignError


def register(app: typer.Typer) -> None:
    """Add ``sweep-alpha`` and ``calibrate-uncertainty`` to the root app."""
    app.command("sweep-alpha")(sweep_alpha)
    app.command("calibrate-uncertainty")(calibrate_uncertainty)


_PARAMS_HELP = ("Fitted params TOML (spinid fit logs -o) the truth plant flies at every "
                "alpha instead of the airframe's coefficients: [aero] or the paper terms of "
                "an [aero_model] plus its rotor-level terms (carry-over across alpha: "
                "spinid.sim.flown).")


def _flown(params: str | None):
    """The identified model of ``--params`` (:mod:`spinid.sim.flown`), or ``None``."""
    if params is None:
        return None
    from spinid.sim.flown import load_flown_model

    return load_flown_model(params)


@guarded(inputs=("airframe", "uncertainty", "params"), outputs=("output", "report"))
def sweep_alpha(
    alpha: str = typer.Option(None, "--alpha", help="Comma-separated alphas in (0, 1) "
                              "[default: the prototypes' 0.5,0.65,0.75]."),
    alpha_range: str = typer.Option(None, "--alpha-range", metavar="START:STOP:STEP",
                                    help="Alpha grid, stop included (e.g. 0.40:0.90:0.05)."),
    speeds: str = typer.Option("2,3,4,5", "--speeds", help="Reference speeds [m/s]."),
    seeds: int = typer.Option(1, "--seeds", help="Seeds per (alpha, speed) and hovers per "
                              "alpha."),
    jobs: int = typer.Option(None, "--jobs", help="Worker processes [default: CPU count]."),
    airframe: str = typer.Option(DEFAULT_AIRFRAME, "--airframe", help="Base tricopter TOML "
                                 "(or I/II/III) whose alpha is varied."),
    params: str = typer.Option(None, "--params", help=_PARAMS_HELP),
    output: str = typer.Option(None, "-o", "--output", help="Sweep table CSV to write "
                                "(required)."),
    report: str = typer.Option(None, "--report", help="Also write an HTML report."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    executor: str = typer.Option("process", "--executor", help="process or dask."),
    scheduler: str = typer.Option(None, "--scheduler", help="Dask scheduler address "
                                  "[default: a local Dask cluster of --jobs workers]."),
    rule: str = typer.Option("margin", "--rule", help="Selection rule: margin or pareto."),
    e_rmse_margin: float = typer.Option(0.10, "--e-rmse-margin", help="margin rule: allowed "
                                        "e_RMSE above the best, relative."),
    u95_margin: float = typer.Option(0.05, "--u95-margin", help="margin rule: allowed U95 "
                                     "above the best, absolute."),
    spin_calibration: str = typer.Option("all", "--spin-calibration", help="Prototype(s) of "
                                         "the paper's measured hover table the simulator's "
                                         "yaw damping is fitted to (e.g. II, or all); a "
                                         "profile with its own re-fitted law overrides it."),
    spin_law: str = typer.Option("auto", "--spin-law", help="Yaw-damping law of the spin-rate "
                                 "model (auto = smallest leave-one-out error)."),
    duration: float = typer.Option(None, "--duration", help="Lemniscate/gate run length [s] "
                                   "[default: the simulator's]."),
    hover_duration: float = typer.Option(HOVER_DURATION_S, "--hover-duration",
                                         help="Hover run length [s]."),
    base_seed: int = typer.Option(0, "--base-seed", help="Folded into every run's seed."),
    gates: bool = typer.Option(True, "--gates/--no-gates", help="Fly the gate task at the "
                               "selected alpha."),
    progress: bool = typer.Option(None, "--progress/--no-progress", help="Progress bar on "
                                  "stderr [default: when stderr is a terminal]."),
    uncertainty: str = typer.Option("calibrated", "--uncertainty", help="Simulator "
                                    "uncertainty profile: calibrated (the shipped profile "
                                    "calibrated on prototypes I, II, III of the bundled table, "
                                    "in-sample, with its leave-one-out rows), default (the "
                                    "simulator's own settings) or a profile TOML."),
    if_ready: bool = typer.Option(False, "--if-ready", help="When --airframe is not a "
                                  "tricopter (no alpha to vary), print one line saying so and "
                                  "exit 0 without writing anything (make reproduce)."),
    next_flight: bool = typer.Option(False, "--next", help="Also name the alpha whose flight "
                                     "would most reduce the uncertainty of the selection "
                                     "(expected information gain; needs an --uncertainty "
                                     "calibrated with a posterior)."),
) -> None:
    """Sweep the rear-arm parameter alpha and select it (paper Sec. VI-B, Table II)."""
    from spinid.atomic import atomic_write_bytes
    from spinid.design.executor import ExecutorConfig
    from spinid.design.grid import parse_alpha_list, parse_alpha_range, parse_speeds
    from spinid.design.plan import SweepPlan
    from spinid.design.selection import SelectionRule
    from spinid.design.spin_model import check_spin_law, parse_calibration
    from spinid.model.airframe import PROTOTYPES, load_airframe

    if alpha is not None and alpha_range is not None:
        raise DesignError("--alpha and --alpha-range are mutually exclusive")
    if alpha is not None:
        alphas = parse_alpha_list(alpha)
    elif alpha_range is not None:
        alphas = parse_alpha_range(alpha_range)
    else:
        alphas = tuple(load_airframe(p).alpha for p in PROTOTYPES)
    if output is None:
        raise DesignError("-o: missing; give the path of the sweep table CSV to write")
    output = Path(output)
    base = load_airframe(airframe)
    if if_ready and base.front_arm_m is None:
        typer.echo(f"== skipped spinid sweep-alpha: {airframe}: rotors.layout is not "
                   "'tricopter', so there is no rear-arm alpha to vary (eq. 1); give a "
                   "tricopter airframe (make reproduce SWEEP_AIRFRAME=...)")
        return
    plan = SweepPlan(base, alphas, parse_speeds(speeds), n_seeds=seeds,
                     base_seed=base_seed, hover_duration_s=hover_duration,
                     flight_duration_s=duration, flown=_flown(params))
    config = ExecutorConfig(kind=executor, jobs=jobs, scheduler=scheduler, progress=progress)
    sel_rule = SelectionRule(kind=rule, e_rmse_margin=e_rmse_margin, u95_margin=u95_margin)
    calibration = parse_calibration(spin_calibration)
    check_spin_law(spin_law)
    from spinid.design.sweep import resolve_uncertainty, run_sweep  # imports the simulator

    profile = resolve_uncertainty(uncertainty)
    calibrated_on = profile.provenance.get("params")
    if calibrated_on and calibrated_on.get("sha256") != getattr(plan.flown, "sha256", None):
        flies = "the airframe's coefficients" if plan.flown is None else plan.flown.describe()
        typer.echo(f"spinid: warning: --uncertainty {uncertainty} was calibrated flying "
                   f"{calibrated_on.get('file')} (sha256 {calibrated_on.get('sha256', '')[:12]}); "
                   f"this sweep flies {flies}", err=True)
    result = run_sweep(plan, sel_rule, config, gates=gates, spin_law=spin_law,
                       calibration=calibration, uncertainty=profile, next_flight=next_flight)
    for warning in result.spin_warnings():
        typer.echo(f"spinid: warning: {warning}", err=True)
    output.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(output, result.table.to_csv(index=False).encode())
    if report is not None:
        from spinid.report.sweep import sweep_report

        sweep_report(result).write(report)
    if as_json:
        typer.echo(json.dumps(result.to_json()))
    else:
        typer.echo(result.text())
        typer.echo(f"wrote {output}" + (f" and {report}" if report else ""))


def _assignments(items: list[str] | None, option: str) -> dict[str, str]:
    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise DesignError(f"{option}: expected NAME=VALUE (got {item!r})")
        out[key.strip()] = value.strip()
    return out


def _fixed_value(name: str, text: str):
    """``--fix NAME=VALUE``: a registered mechanism's value, checked against its bounds."""
    from spinid.sim.mechanisms import lookup

    m = lookup(name, "--fix")
    if text.lower() in ("true", "false"):
        value = text.lower() == "true"
    else:
        try:
            value = float(text)
        except ValueError:
            raise DesignError(f"--fix: {name}={text!r} is not a number or true/false") from None
    return m.validate(value, "--fix")


@guarded(inputs=("airframe", "measured", "airframe_file", "params"),
         outputs=("output", "history_csv", "report"))
def calibrate_uncertainty(
    prototype: str = typer.Option(None, "--prototype", help="Comma-separated prototypes of the "
                                  "measured table whose rows are fitted at once (e.g. "
                                  "I,II,III) [default: every lemniscate row]."),
    measured: str = typer.Option(None, "--measured", help="Measured table CSV in the paper "
                                 "Table II layout (spinid metrics -o) [default: the bundled "
                                 "paper table]."),
    airframe_file: Annotated[list[str] | None, typer.Option(
        "--airframe-file", metavar="P=TOML", help="Airframe file of prototype P (repeatable) "
        "[default: the bundled I/II/III file, else --airframe at the row's alpha].")] = None,
    airframe: str = typer.Option(DEFAULT_AIRFRAME, "--airframe", help="Base tricopter for "
                                 "rows without an airframe file."),
    params: str = typer.Option(None, "--params", help=_PARAMS_HELP.replace(
        "at every alpha", "on every row's airframe")),
    search: str = typer.Option(None, "--search", help="Comma-separated parameters to search "
                               "[default: all of spinid.design.calibration.SEARCH]."),
    fix: Annotated[list[str] | None, typer.Option(
        "--fix", metavar="NAME=VALUE", help="Hold a profile setting fixed (repeatable), e.g. "
        "imu_lever_arm_x_m=0.04 or lever_arm_compensated=true.")] = None,
    leave_one_out: bool = typer.Option(False, "--leave-one-out", help="Also predict each "
                                       "row from the posterior of the others: median, 90 % "
                                       "interval and whether the measured value is inside."),
    base_seed: int = typer.Option(0, "--base-seed", help="Folded into every run's seed."),
    hover_duration: float = typer.Option(HOVER_DURATION_S, "--hover-duration",
                                         help="Hover run length [s]."),
    design_points: int = typer.Option(96, "--design-points", help="Emulator design: Sobol "
                                      "points to fit on (5 runs each; cached by recipe)."),
    design_test: int = typer.Option(24, "--design-test", help="Emulator design: held-out "
                                    "points its error is measured on."),
    mcmc_steps: int = typer.Option(1000, "--mcmc-steps", help="emcee steps per walker (the "
                                   "first half discarded)."),
    walkers: int = typer.Option(None, "--walkers", help="emcee walkers [default: max(32, 2 x "
                                "parameters + 2)]."),
    seed: int = typer.Option(0, "--seed", help="Seed of the design, the sampler and the "
                             "predictive draws."),
    jobs: int = typer.Option(None, "--jobs", help="Worker processes [default: CPU count]."),
    executor: str = typer.Option("process", "--executor", help="process or dask (the design "
                                 "of experiments, the sampler chains and the confirmation "
                                 "runs)."),
    scheduler: str = typer.Option(None, "--scheduler", help="Dask scheduler address "
                                  "[default: a local Dask cluster of --jobs workers]."),
    output: str = typer.Option(..., "-o", "--output", help="Profile TOML to write (the "
                               "all-prototype profile; pass it to sweep-alpha as "
                               "--uncertainty PATH)."),
    history_csv: str = typer.Option(None, "--history-csv", help="Also write the posterior "
                                    "samples and their log density as CSV."),
    report: str = typer.Option(None, "--report", help="Also write an HTML report."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    note: str = typer.Option(None, "--note", help="Free text stored in the profile's "
                             "provenance."),
    progress: bool = typer.Option(None, "--progress/--no-progress", help="Progress bar on "
                                  "stderr [default: when stderr is a terminal]."),
) -> None:
    """Fit ONE uncertainty profile to several prototypes' measured Table II rows at once."""

    from spinid.atomic import atomic_write_bytes
    from spinid.design import calibration as cal
    from spinid.design.compare import PAPER_TABLE, load_measured_table
    from spinid.design.executor import ExecutorConfig
    from spinid.jsonsafe import json_safe
    from spinid.sim.uncertainty import save_profile

    table = measured or str(PAPER_TABLE)
    # provenance names the bundled table by its place in the package, not this machine's path
    source = measured or f"spinid/data/reference/{PAPER_TABLE.name}"
    if prototype is None:
        df = load_measured_table(table)
        names = [str(p) for p in df[df["task"] == "lemniscate"]["prototype"]]
    else:
        names = [p.strip() for p in prototype.split(",") if p.strip()]
    fixed = {**cal.FIXED, **{k: _fixed_value(k, v)
                             for k, v in _assignments(fix, "--fix").items()}}
    by_name = {p.name: p for p in cal.SEARCH}
    chosen = list(by_name) if search is None else [s.strip() for s in search.split(",")
                                                   if s.strip()]
    bad = [c for c in chosen if c not in by_name]
    if bad:
        raise DesignError(f"--search: unknown parameter(s) {', '.join(bad)} (choose from "
                          f"{', '.join(by_name)})")
    space = cal.SearchSpace(tuple(by_name[c] for c in chosen if c not in fixed), fixed)
    rows = cal.measured_rows(names, table, _assignments(airframe_file, "--airframe-file"),
                             base=airframe)
    flown = _flown(params)
    settings = cal.RunSettings(1, base_seed, hover_duration, None, flown=flown)
    bayes = cal.BayesSettings(design_points, design_test, walkers, mcmc_steps, seed)
    executor = ExecutorConfig(kind=executor, jobs=jobs, scheduler=scheduler, progress=progress)
    result = cal.calibrate(rows, space, settings, executor, bayes=bayes, base=airframe,
                           source=source, leave_one_out=leave_one_out)
    profile, loo = result.profile, result.loo
    if note:
        profile.provenance["note"] = note
    if flown is not None:
        profile.provenance["params"] = flown.provenance()
    target = Path(output)
    save_profile(profile, target)
    if history_csv:
        atomic_write_bytes(Path(history_csv), result.posterior.table().to_csv(index=False)
                           .encode())
    if report:
        from spinid.report.calibration import calibration_report

        calibration_report(result, loo, Path(table)).write(report)
    posterior = {k: {"mean": v["mean"], "ci90": v["ci90"]}
                 for k, v in result.posterior.summary().items()}
    if as_json:
        typer.echo(json.dumps(json_safe({
            "profile": {"name": profile.name, **profile.values,
                        "yaw_law": profile.yaw_law.describe() if profile.yaw_law else None},
            "prototypes": list(result.prototypes), "posterior": posterior,
            "fit": result.fit_table().to_dict(orient="records"),
            "explained": result.explained().to_dict(orient="records"),
            "emulator": {"held_out": result.emulator.held_out,
                         "design_points": result.design_runs,
                         "diverged": result.emulator.n_diverged},
            "leave_one_out": loo, "output": str(target),
            "timing": {"elapsed_s": result.elapsed_s, "runs": result.n_runs}})))
        return
    typer.echo(result.text())
    if loo is not None:
        from spinid.report.calibration import loo_table

        typer.echo("Leave-one-out (posterior of the others; predicted median [90 % interval] "
                   "vs measured, * = measured outside):")
        typer.echo(loo_table(loo).to_string())
    typer.echo(f"wrote {target}" + "".join(f" and {p}" for p in (history_csv, report) if p))
