"""``spinid simulate``: fly one closed-loop scenario, print its metrics, write the flight log;
``spinid simulate-bench``: a static thrust-stand sweep of one rotor as a bench CSV."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from spinid.cli.guard import guarded
from spinid.errors import SimulationError, SpinidError
from spinid.sim.disturbances import PRESETS
from spinid.sim.trajectories import TRAJECTORIES

_SUFFIX_FORMAT = {".mcap": "mcap", ".db3": "db3", ".bag": "ros1"}
_FORMAT_ALIASES = {"mcap": "mcap", "db3": "db3", "bag": "ros1", "ros1": "ros1"}


def register(app: typer.Typer) -> None:
    """Add ``simulate`` and ``simulate-bench`` to the root app."""
    app.command("simulate")(simulate)
    app.command("simulate-bench")(simulate_bench_cmd)


def _params_path(params: str | None) -> str | None:
    from spinid.model.airframe import PROTOTYPE_DIR, PROTOTYPES

    if params in PROTOTYPES:
        return str(PROTOTYPE_DIR / PROTOTYPES[params])
    return params


def _log_format(fmt: str | None, output: Path) -> str:
    if fmt is None:
        return _SUFFIX_FORMAT.get(output.suffix.lower(), "mcap")
    if fmt not in _FORMAT_ALIASES:
        raise SpinidError(f"--format must be mcap, db3 or bag (got {fmt!r})")
    return _FORMAT_ALIASES[fmt]


@guarded(inputs=("airframe", "params", "uncertainty"), outputs=("output",))
def simulate(
    airframe: Annotated[str, typer.Option(
        "--airframe", help="Airframe TOML or prototype I/II/III (the truth; without [aero] it "
        "flies prototype II's identified coefficients).")],
    params: Annotated[str | None, typer.Option(
        "--params", help="Fitted parameter TOML (or a prototype name) whose [aero] is merged "
        "into the airframe; with an [aero_model] (fit logs --regressors rotor-aero) the truth "
        "flies that identified model.")] = None,
    trajectory: Annotated[str, typer.Option(
        "--trajectory", help=f"One of {', '.join(TRAJECTORIES)}.")] = "lemniscate",
    speed: Annotated[float, typer.Option("--speed", help="Reference (peak) speed [m/s].")] = 2.0,
    duration: Annotated[float | None, typer.Option(
        "--duration", help="Flight time [s] (default: the trajectory's, e.g. ramp + one "
        "lap).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of every random draw.")] = 0,
    disturbance: Annotated[list[str] | None, typer.Option(
        "--disturbance", help=f"Add a disturbance: {', '.join(PRESETS)} (repeatable).")] = None,
    disturbance_at: Annotated[float, typer.Option(
        "--disturbance-at", help="Start time of the disturbances [s].")] = 5.0,
    no_indi: Annotated[bool, typer.Option(
        "--no-indi", help="Send the NMPC command to the rotors directly.")] = False,
    uncertainty: Annotated[str, typer.Option(
        "--uncertainty", help="Fly an uncertainty profile: default (the simulator's own "
        "settings), calibrated (the shipped all-prototype profile) or a profile TOML; the "
        "same mechanisms, yaw damping and random streams as sweep-alpha's run of this "
        "seed.")] = "default",
    fmt: Annotated[str | None, typer.Option(
        "--format", help="Log format mcap, db3 or bag (default from the output suffix, else "
        "mcap).")] = None,
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Flight log to write.")] = None,
    compress: Annotated[bool, typer.Option(
        "--compress", help="Compress the log's chunks (mcap: zstd, bag: bz2).")] = False,
    keep_diverged: Annotated[bool, typer.Option(
        "--keep-diverged", help="A diverged flight still writes its log and exits 0 "
        "(default: no log, exit 3).")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Simulate a closed-loop flight (truth plant, sensors, NMPC + INDI) and print its metrics.

    A flight that diverges (leaves the reference by more than 20 m) exits 3 without writing
    the log unless --keep-diverged is given.
    """
    from spinid.model.airframe import load_airframe
    from spinid.sim.disturbances import preset
    from spinid.sim.flown import load_flown_model
    from spinid.sim.logwriter import write_log
    from spinid.sim.metrics import spin_model_disagreement
    from spinid.sim.models import has_aero, truth_airframe
    from spinid.sim.runner import ScenarioSpec, run_scenario
    from spinid.sim.uncertainty import apply_uncertainty, resolve_uncertainty

    profile = resolve_uncertainty(uncertainty)
    params_path = _params_path(params)
    base = load_airframe(airframe)
    flown = None if params_path is None else load_flown_model(params_path)
    if flown is not None:           # the truth flies the identified model (spinid.sim.flown)
        base = flown.apply(base)
    truth = truth_airframe(base)
    rotor_terms = () if flown is None else flown.rotor_terms
    model = {} if flown is None else flown.coefficients     # an [aero_model]'s terms
    log_fmt = _log_format(fmt, output) if output is not None else None
    if compress and log_fmt == "db3":
        raise SpinidError("--compress is available for mcap and bag logs, not db3")
    if not (math.isfinite(disturbance_at) and disturbance_at >= 0):
        raise SpinidError(f"--disturbance-at must be a finite time >= 0 s (got {disturbance_at})")
    spec = ScenarioSpec(truth, trajectory=trajectory, speed_mps=speed, duration_s=duration,
                        seed=seed, use_indi=not no_indi,
                        disturbances=tuple(preset(d, disturbance_at) for d in disturbance or ()),
                        truth_rotor_aero=rotor_terms)
    result = run_scenario(apply_uncertainty(spec, profile))
    m = result.metrics
    if m["diverged"] and not keep_diverged:
        raise SimulationError(f"the flight diverged after {m['duration_s']:.2f} s (state "
                              "non-finite or more than "
                              "20 m off the reference); no log written. Pass --keep-diverged "
                              "to keep it")
    if output is not None:
        write_log(result, output, fmt=log_fmt, compress=compress)
    if trajectory == "hover":
        warning = spin_model_disagreement(m["omega_z_mean_radps"], m["omega_z_passive_radps"],
                                          f"{truth.name} hover")
        if warning:
            typer.echo(f"spinid: warning: {warning}", err=True)
    if as_json:
        typer.echo(json.dumps({
            "airframe": truth.name, "trajectory": trajectory, "speed_mps": speed, "seed": seed,
            "aero": ("model" if model else "file" if has_aero(base) else "prototype-II"),
            "aero_model": model or None,
            "params": None if flown is None else flown.provenance(),
            "disturbances": list(disturbance or ()), "indi": not no_indi,
            "uncertainty": {"name": profile.name, "source": profile.source,
                            **profile.values,
                            "yaw_law": profile.yaw_law.describe() if profile.yaw_law else None},
            "metrics": {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                        for k, v in m.items()},
            "log": None if output is None else str(output), "format": log_fmt,
        }))
        return
    aero_note = ("" if has_aero(base) else "  (aero: prototype-II identified coefficients)")
    if flown is not None:
        aero_note = f"  (aero: {flown.describe()})"
    lines = [f"airframe     {truth.name}" + aero_note,
             f"trajectory   {trajectory}" + ("" if trajectory == "hover" else f" at {speed:g} m/s")
             + f", {m['duration_s']:.2f} s, seed {seed}"
             + ("" if not disturbance else f", disturbances {', '.join(disturbance)}")
             + (", NMPC only" if no_indi else ", NMPC + INDI")]
    if not profile.is_default():
        lines.append(f"uncertainty  {profile.describe()}")
    if m["diverged"]:
        lines.append("DIVERGED     the vehicle left the reference by more than 20 m")
    for key, unit in (("e_rmse_m", "m"), ("df_rms_n", "N"), ("u95", ""),
                      ("omega_z_mean_radps", "rad/s"), ("omega_z_std_radps", "rad/s"),
                      ("recovery_time_s", "s"), ("max_displacement_m", "m"),
                      ("passage_mean_dev_m", "m"), ("passage_max_dev_m", "m"),
                      ("solver_ms_median", "ms"), ("solver_ms_p95", "ms"),
                      ("solver_ms_max", "ms")):
        if key in m:
            lines.append(f"{key:<22} {m[key]:10.4f} {unit}")
    if output is not None:
        lines.append(f"log          {output} ({log_fmt})")
    typer.echo("\n".join(lines))


@guarded(inputs=("airframe",), outputs=("output",))
def simulate_bench_cmd(
    airframe: Annotated[str, typer.Option(
        "--airframe", help="Airframe TOML or prototype I/II/III (its k_t, kappa_tau and spin "
        "directions are the truth).")],
    rotor: Annotated[int, typer.Option("--rotor", help="Rotor on the stand (1-based).")] = 1,
    steps: Annotated[int, typer.Option(
        "--steps", help="Thrust levels per sweep direction (swept up, then down).")] = 12,
    readings: Annotated[int, typer.Option(
        "--readings", help="Readings logged per level.")] = 4,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the load-cell noise.")] = 0,
    output: Annotated[Path, typer.Option(
        "-o", "--output", help="Bench CSV to write (rotor_speed_radps,thrust_n,torque_n_m).")]
        = Path("bench.csv"),
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Simulate a static thrust-stand sweep of one rotor (load-cell thrust and torque vs rotor
    speed, with load-cell noise) and write it as a bench CSV for k_t and kappa_tau."""
    from spinid.model.airframe import load_airframe
    from spinid.sim.bench import BenchConfig, bench_truth, simulate_bench, write_bench_csv

    af = load_airframe(airframe)
    cfg = BenchConfig(rotor=rotor, n_steps=steps, readings_per_step=readings)
    table = simulate_bench(af, cfg, seed=seed)
    truth = bench_truth(af, rotor)
    write_bench_csv(table, output, comments=(
        f"spinid simulate-bench --airframe {airframe} --rotor {rotor} --steps {steps} "
        f"--readings {readings} --seed {seed}",
        f"static thrust stand, {af.name} rotor {rotor} (spin direction {truth.spin_direction:+d})",
    ))
    if as_json:
        typer.echo(json.dumps({
            "airframe": af.name, "rotor": rotor, "seed": seed, "rows": len(table),
            "truth": {"thrust_coefficient_n_s2": truth.thrust_coefficient_n_s2,
                      "torque_coefficient_m": truth.torque_coefficient_m,
                      "spin_direction": truth.spin_direction},
            "csv": str(output)}))
        return
    typer.echo("\n".join([
        f"airframe     {af.name}, rotor {rotor} (d = {truth.spin_direction:+d}), seed {seed}",
        f"truth        k_t = {truth.thrust_coefficient_n_s2:.4e} N s^2, "
        f"kappa_tau = {truth.torque_coefficient_m:.4g} m",
        f"csv          {output} ({len(table)} readings)"]))
