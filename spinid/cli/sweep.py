"""``spinid sweep-alpha``: the rear-arm parameter sweep and prototype selection (issue 6)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from spinid.cli.guard import guarded
from spinid.errors import DesignError


def register(app: typer.Typer) -> None:
    """Add ``sweep-alpha`` and ``calibrate-uncertainty`` to the root app."""
    app.command("sweep-alpha")(sweep_alpha)
    app.command("calibrate-uncertainty")(calibrate_uncertainty)


def _floats(text: str, option: str, scale: float = 1.0) -> tuple[float, ...]:
    try:
        values = tuple(round(scale * float(v), 12) for v in text.split(",") if v.strip())
    except ValueError:
        raise DesignError(f"{option}: expected comma-separated numbers (got {text!r})") from None
    if not values:
        raise DesignError(f"{option}: empty list")
    return values


@guarded(inputs=("airframe", "uncertainty"), outputs=("output", "report"))
def sweep_alpha(
    alpha: str = typer.Option(None, "--alpha", help="Comma-separated alphas in (0, 1) "
                              "[default: the prototypes' 0.5,0.65,0.75]."),
    alpha_range: str = typer.Option(None, "--alpha-range", metavar="START:STOP:STEP",
                                    help="Alpha grid, stop included (e.g. 0.40:0.90:0.05)."),
    speeds: str = typer.Option("2,3,4,5", "--speeds", help="Reference speeds [m/s]."),
    seeds: int = typer.Option(1, "--seeds", help="Seeds per (alpha, speed) and hovers per "
                              "alpha."),
    jobs: int = typer.Option(None, "--jobs", help="Worker processes [default: CPU count]."),
    airframe: str = typer.Option("II", "--airframe", help="Base tricopter TOML (or I/II/III) "
                                 "whose alpha is varied."),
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
    spin_calibration: str = typer.Option("II", "--spin-calibration", help="Prototype(s) of "
                                         "the paper's measured hover table the simulator's "
                                         "yaw damping is fitted to (e.g. II, or all)."),
    spin_law: str = typer.Option("auto", "--spin-law", help="Yaw-damping law of the spin-rate "
                                 "model (auto = smallest leave-one-out error)."),
    duration: float = typer.Option(None, "--duration", help="Lemniscate/gate run length [s] "
                                   "[default: the simulator's]."),
    hover_duration: float = typer.Option(20.0, "--hover-duration", help="Hover run length [s]."),
    base_seed: int = typer.Option(0, "--base-seed", help="Folded into every run's seed."),
    gates: bool = typer.Option(True, "--gates/--no-gates", help="Fly the gate task at the "
                               "selected alpha."),
    progress: bool = typer.Option(None, "--progress/--no-progress", help="Progress bar on "
                                  "stderr [default: when stderr is a terminal]."),
    uncertainty: str = typer.Option("default", "--uncertainty", help="Simulator uncertainty "
                                    "profile: default (the simulator's own settings), "
                                    "calibrated (the shipped profile fitted to prototype II's "
                                    "row) or a profile TOML (e.g. from calibrate-uncertainty)."),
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
    plan = SweepPlan(load_airframe(airframe), alphas, parse_speeds(speeds), n_seeds=seeds,
                     base_seed=base_seed, hover_duration_s=hover_duration,
                     flight_duration_s=duration)
    config = ExecutorConfig(kind=executor, jobs=jobs, scheduler=scheduler, progress=progress)
    sel_rule = SelectionRule(kind=rule, e_rmse_margin=e_rmse_margin, u95_margin=u95_margin)
    calibration = parse_calibration(spin_calibration)
    check_spin_law(spin_law)
    from spinid.design.sweep import resolve_uncertainty, run_sweep  # imports the simulator

    profile = resolve_uncertainty(uncertainty)
    result = run_sweep(plan, sel_rule, config, gates=gates, spin_law=spin_law,
                       calibration=calibration, uncertainty=profile)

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


@guarded(inputs=("airframe",), outputs=("output", "grid_csv"))
def calibrate_uncertainty(
    prototype: str = typer.Option("II", "--prototype", help="The ONE prototype of the paper's "
                                  "measured Table II whose row is the calibration target."),
    latency_ms: str = typer.Option("4,12,20,26,30,34", "--latency-ms", help="Estimator "
                                   "latencies to try [ms, multiples of 2]."),
    turbulence: str = typer.Option("0,0.5,1", "--turbulence", help="Turbulence intensities "
                                   "to try [m/s]."),
    drag_ratio: str = typer.Option("1,2,3,4", "--drag-ratio", help="Truth/nominal drag ratios "
                                   "to try."),
    attitude_latency_ms: str = typer.Option(None, "--attitude-latency-ms", help="Attitude / "
                                            "body-rate latencies to try [ms, multiples of 2] "
                                            "[default: as the estimator latency]."),
    rotor_noise: str = typer.Option("0", "--rotor-thrust-noise", help="Relative rotor-thrust "
                                    "fluctuations to try (0.1 = 10 %)."),
    seeds: int = typer.Option(1, "--seeds", help="Seeds per run (as in sweep-alpha)."),
    base_seed: int = typer.Option(0, "--base-seed", help="Folded into every run's seed."),
    airframe: str = typer.Option("II", "--airframe", help="Base tricopter (as in sweep-alpha)."),
    duration: float = typer.Option(None, "--duration", help="Lemniscate run length [s] "
                                   "[default: the simulator's]."),
    hover_duration: float = typer.Option(20.0, "--hover-duration", help="Hover run length [s]."),
    jobs: int = typer.Option(None, "--jobs", help="Worker processes [default: CPU count]."),
    output: str = typer.Option(..., "-o", "--output", help="Profile TOML to write (pass it "
                               "to sweep-alpha as --uncertainty PATH)."),
    grid_csv: str = typer.Option(None, "--grid-csv", help="Also write every grid point's "
                                 "metrics and loss as CSV."),
    note: str = typer.Option(None, "--note", help="Free text stored in the profile's "
                             "provenance (e.g. how this grid was chosen)."),
    progress: bool = typer.Option(None, "--progress/--no-progress", help="Progress bar on "
                                  "stderr [default: when stderr is a terminal]."),
) -> None:
    """Fit the simulator's uncertainty profile to one prototype's measured Table II row."""
    from spinid.atomic import atomic_write_bytes
    from spinid.design.calibration import CalibrationGrid
    from spinid.design.calibration import calibrate_uncertainty as calibrate
    from spinid.design.executor import ExecutorConfig
    from spinid.model.airframe import load_airframe
    from spinid.sim.uncertainty import save_profile

    grid = CalibrationGrid(_floats(latency_ms, "--latency-ms", 1e-3),
                           _floats(turbulence, "--turbulence"),
                           _floats(drag_ratio, "--drag-ratio"),
                           (None,) if attitude_latency_ms is None
                           else _floats(attitude_latency_ms, "--attitude-latency-ms", 1e-3),
                           _floats(rotor_noise, "--rotor-thrust-noise"))
    grid.profiles()                                  # validate every point before simulating
    target = Path(output)
    result = calibrate(prototype, grid, base=load_airframe(airframe), n_seeds=seeds,
                       base_seed=base_seed, flight_duration_s=duration,
                       hover_duration_s=hover_duration,
                       executor=ExecutorConfig(jobs=jobs, progress=progress))
    profile = result.profile
    if note:
        profile.provenance["note"] = note
    save_profile(profile, target)
    if grid_csv:
        atomic_write_bytes(Path(grid_csv), result.grid.to_csv(index=False).encode())
    typer.echo(result.text())
    typer.echo(f"wrote {target}" + (f" and {grid_csv}" if grid_csv else ""))
