"""``spinid screen-mechanisms``: the global sensitivity screen of the registered mechanisms
(issue 21 item 2)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from spinid.cli.guard import guarded
from spinid.config import DEFAULT_AIRFRAME, HOVER_DURATION_S
from spinid.errors import DesignError


def register(app: typer.Typer) -> None:
    """Add ``screen-mechanisms`` to the root app."""
    app.command("screen-mechanisms")(screen_mechanisms)


@guarded(inputs=("airframe",), outputs=("output", "report", "points_csv"))
def screen_mechanisms(
    output: str = typer.Option(..., "-o", "--output", help="Per-mechanism table CSV to "
                               "write."),
    report: str = typer.Option(None, "--report", help="Also write an HTML report."),
    airframe: str = typer.Option(DEFAULT_AIRFRAME, "--airframe", help="Base tricopter TOML "
                                 "(or I/II/III) flown at each alpha."),
    alpha: str = typer.Option(None, "--alpha", help="Comma-separated alphas of the spin "
                              "slope [default: the measured prototypes' 0.5,0.65,0.75]."),
    speeds: str = typer.Option("2,3,4,5", "--speeds", help="Lemniscate speeds [m/s]."),
    mechanisms: str = typer.Option(None, "--mechanisms", help="Comma-separated registered "
                                   "mechanisms to screen [default: every numeric one]."),
    trajectories: int = typer.Option(4, "--trajectories", help="Morris trajectories r "
                                     "(r (k + 1) profiles, each flown at every alpha)."),
    levels: int = typer.Option(4, "--levels", help="Morris grid levels p."),
    seed: int = typer.Option(0, "--seed", help="Seed of the Morris design."),
    full_range: bool = typer.Option(False, "--full-range", help="Morris over each "
                                    "mechanism's whole physical range [default: its prior "
                                    "mean +- one prior sd, clipped to the bounds]."),
    extremes: bool = typer.Option(True, "--extremes/--no-extremes", help="Also fly each "
                                  "mechanism alone at each of its physical bounds."),
    duration: float = typer.Option(None, "--duration", help="Lemniscate run length [s] "
                                   "[default: the simulator's]."),
    hover_duration: float = typer.Option(HOVER_DURATION_S, "--hover-duration",
                                         help="Hover run length [s]."),
    jobs: int = typer.Option(None, "--jobs", help="Worker processes [default: CPU count]."),
    executor: str = typer.Option("process", "--executor", help="process or dask."),
    scheduler: str = typer.Option(None, "--scheduler", help="Dask scheduler address."),
    points_csv: str = typer.Option(None, "--points-csv", help="Also write every design "
                                   "point (factors and outputs) as CSV."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    progress: bool = typer.Option(None, "--progress/--no-progress", help="Progress bar on "
                                  "stderr [default: when stderr is a terminal]."),
) -> None:
    """Screen the registered mechanisms: which make tracking depend on spin (Morris, SALib)."""
    import pandas as pd

    from spinid.atomic import atomic_write_bytes
    from spinid.design.executor import ExecutorConfig
    from spinid.design.grid import parse_alpha_list, parse_speeds
    from spinid.design.screen import ScreenDesign, default_alphas, run_screen
    from spinid.jsonsafe import json_safe
    from spinid.model.airframe import load_airframe

    names = () if mechanisms is None else tuple(s.strip() for s in mechanisms.split(",")
                                               if s.strip())
    if mechanisms is not None and not names:
        raise DesignError("--mechanisms: give at least one registered mechanism")
    design = ScreenDesign(load_airframe(airframe),
                          parse_alpha_list(alpha) if alpha else default_alphas(),
                          parse_speeds(speeds), names, trajectories, levels, seed,
                          hover_duration_s=hover_duration, flight_duration_s=duration,
                          prior_width=None if full_range else 1.0, extremes=extremes)
    result = run_screen(design, ExecutorConfig(kind=executor, jobs=jobs, scheduler=scheduler,
                                               progress=progress))
    out = Path(output)
    atomic_write_bytes(out, result.table.to_csv().encode())
    if points_csv:
        both = pd.concat([result.points.assign(kind="morris"),
                          result.extremes.assign(kind="alone at a bound")], ignore_index=True)
        atomic_write_bytes(Path(points_csv), both.to_csv(index=False).encode())
    if report:
        from spinid.report.screen import screen_report

        screen_report(result).write(report)
    if as_json:
        typer.echo(json.dumps(json_safe({
            "verdict": result.verdict(), "measured": result.measured,
            "base_point": result.base_point,
            "mechanisms": result.table.reset_index().to_dict(orient="records"),
            "stable_profiles": int(result.points["stable"].sum()),
            "profiles": len(result.points), "runs": result.n_runs,
            "elapsed_s": result.elapsed_s})))
        return
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        typer.echo(result.table.to_string(float_format=lambda v: f"{v:.3g}"))
    typer.echo(result.verdict())
    typer.echo(f"wrote {out}" + "".join(f" and {p}" for p in (points_csv, report) if p))
