"""``spinid fov`` and ``spinid coverage``: swept-FoV figures and inspection coverage (issue 8)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from spinid.cli.guard import guarded
from spinid.errors import SpinidError


def register(app: typer.Typer) -> None:
    """Add ``fov`` and ``coverage`` to the root app."""
    app.command("fov")(fov)
    app.command("coverage")(coverage)


def _num(x, fmt: str = "{:.3f}", unit: str = "") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "never" if x is not None else "n/a"
    return fmt.format(x) + unit


@guarded(inputs=("airframe", "trajectory"), outputs=("report",))
def fov(
    airframe: Annotated[str, typer.Option("--airframe", "-a",
                                          help="Airframe TOML, or I/II/III.")],
    spin_rate: Annotated[float | None, typer.Option(
        "--spin-rate", help="Hover spin rate Omega_z [rad/s] [default: the calibrated "
        "yaw-damping law's prediction for the airframe].")] = None,
    obstacle: Annotated[list[str] | None, typer.Option(
        "--obstacle", help="Cube on the ground: 'size=0.6,distance=1.2,bearing=180[,name=N]' "
        "(m, deg from the initial heading, near-face distance) or 'paper'. Repeatable.")] = None,
    height: Annotated[float, typer.Option("--height", help="Hover height for obstacle "
                                          "capture [m].")] = 1.2,
    trajectory: Annotated[Path | None, typer.Option(
        "--trajectory", help="Flight log (any format `spinid inspect` reads) or canonical "
        "table (.parquet/.csv) whose attitudes are swept numerically.")] = None,
    start: Annotated[float, typer.Option("--start", help="Trajectory window start [s].")] = 0.0,
    turns: Annotated[float, typer.Option("--turns", help="Trajectory window length "
                                         "[turns].")] = 2.0,
    fraction: Annotated[list[float] | None, typer.Option(
        "--fraction", help="Sphere fractions to time (repeatable) "
        "[default: 0.5, 0.6, 0.7].")] = None,
    ray_step: Annotated[float, typer.Option("--ray-step", help="Ray grid and yaw step of the "
                                            "obstacle scan [deg].")] = 1.0,
    report: Annotated[Path | None, typer.Option("--report",
                                                help="Also write an HTML report.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Swept-FoV envelope, S_FoV, refresh and obstacle capture of the spinning tilted LiDAR
    vs fixed horizontal and fixed tilted references (eq. 4, Secs. VI-A, VII)."""
    from spinid.model.airframe import load_airframe
    from spinid.perception.analysis import fov_analysis
    from spinid.perception.capture import parse_obstacle
    from spinid.perception.trajectory import read_trajectory

    fractions = tuple(fraction or (0.5, 0.6, 0.7))
    if any(not 0.0 <= f <= 1.0 for f in fractions):
        raise SpinidError("--fraction values must lie in [0, 1]")
    if ray_step <= 0 or height <= 0 or turns <= 0:
        raise SpinidError("--ray-step, --height and --turns must be > 0")
    if spin_rate is not None and not math.isfinite(spin_rate):
        raise SpinidError("--spin-rate must be finite")
    af = load_airframe(airframe)
    boxes = tuple(parse_obstacle(s, i) for i, s in enumerate(obstacle or [], start=1))
    traj = read_trajectory(trajectory) if trajectory is not None else None
    res = fov_analysis(af, spin_rate, obstacles=boxes, hover_height_m=height,
                       fractions=fractions, trajectory=traj, start_s=start, turns=turns,
                       ray_step_deg=ray_step)
    if report is not None:
        from spinid.report.perception import fov_report

        fov_report(res, af, inputs=[trajectory] if trajectory else []).write(report)
    if as_json:
        typer.echo(json.dumps(res.to_dict()))
        return
    spin = res.mounts[0]
    lines = [f"airframe   {res.airframe}  ({af.source})",
             f"spin rate  {res.spin_rate_radps:.3f} rad/s ({res.spin_rate_source}), "
             f"T_s = {_num(spin.refresh_period_s, unit=' s')}",
             "",
             f"{'mount':<18}{'tilt':>6}{'lowest':>8}{'highest':>8}{'all-around band':>18}"
             f"{'vFoV':>7}{'Omega_eff':>11}{'S_FoV':>7}{'refresh':>9}  time to sphere fraction"]
    for m in res.mounts:
        band = ("none" if m.omni_band_deg is None
                else f"{m.omni_band_deg[0]:+.1f}..{m.omni_band_deg[1]:+.1f}")
        times = ", ".join(f"{k}: {_num(v, unit=' s')}" for k, v in m.time_to_fraction_s.items())
        lines.append(f"{m.name:<18}{m.tilt_deg:>5.1f}°{m.lowest_deg:>+7.1f}°"
                     f"{m.highest_deg:>+7.1f}°{band:>17}°{m.swept_vfov_deg:>6.1f}°"
                     f"{m.omega_eff_sr:>8.3f} sr"
                     f"{m.s_fov:>7.3f}{_num(m.refresh_period_s, unit=' s'):>9}  {times}")
    for o in res.obstacles:
        d = o.depression
        lines += ["", f"{o.box.name}: box {tuple(round(v, 3) for v in o.box.lo)} .. "
                  f"{tuple(round(v, 3) for v in o.box.hi)} m, bearing {d.bearing_deg:.1f}°, "
                  f"hover {res.hover_height_m:g} m",
                  f"  needs >= {d.min_deg:.2f}° depression (least-depressed point of its "
                  f"section, {tuple(round(v, 3) for v in d.min_point_w_m)} m: the far top edge "
                  f"for a cube on the bearing), up to {d.max_deg:.2f}°"]
        for c in o.captures:
            seen = (f"captured at t = {c.first_time_s:.3f} s (yaw {c.first_yaw_deg:+.1f}°), "
                    f"{c.n_returns} returns over one turn" if c.captured else "missed")
            lines.append(f"  {c.mount:<18} sees {d.min_deg:.1f}° down over "
                         f"{o.sector_deg[c.mount]:5.1f}° of azimuth: {seen}")
    if res.trajectory is not None:
        t = res.trajectory
        env = ("none" if t.envelope_deg is None
               else f"{t.envelope_deg[0]:+.1f}°..{t.envelope_deg[1]:+.1f}°")
        lines += ["", f"trajectory {t.source}: {t.duration_s:.2f} s from {t.start_s:.2f} s, "
                  f"{t.turns:.2f} turns at {t.mean_yaw_rate_radps:+.3f} rad/s",
                  f"  swept {env}, Omega = {t.omega_sr:.3f} sr, S_FoV = {t.s_fov:.3f}; first "
                  f"turn {_num(t.first_turn_s, unit=' s')} ("
                  f"{_num(t.omega_first_turn_sr, unit=' sr')})",
                  "  time to sphere fraction: " + ", ".join(
                      f"{k}: {_num(v, unit=' s')}" for k, v in t.time_to_fraction_s.items())]
    if report is not None:
        lines += ["", f"report     {report}"]
    typer.echo("\n".join(lines))


@guarded(inputs=("runs", "trajectory"), outputs=("report",), distinct=("runs", "trajectory"))
def coverage(
    runs: Annotated[list[Path], typer.Argument(
        help="Runs: .ply/.pcd clouds or bags (.bag, .mcap, rosbag2 directory) with "
        "PointCloud2 + Odometry.")],
    trajectory: Annotated[list[Path] | None, typer.Option(
        "--trajectory", help="Canonical table per .ply/.pcd run, in order (for C_3m and "
        "rates).")] = None,
    voxel: Annotated[float, typer.Option("--voxel", help="Voxel size [m].")] = 0.1,
    radius: Annotated[float, typer.Option("--radius", help="Trajectory neighbourhood [m] "
                                          "(C_3m).")] = 3.0,
    cloud_topic: Annotated[str | None, typer.Option(
        "--cloud-topic", help="PointCloud2 topic in bags [default: the only one].")] = None,
    odom_topic: Annotated[str | None, typer.Option(
        "--odom-topic", help="Odometry topic in bags [default: the only one].")] = None,
    report: Annotated[Path | None, typer.Option("--report",
                                                help="Also write an HTML report.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Relative coverage C_3D, C_3m and time-normalised rates of runs against their union
    (Sec. VI-E)."""
    from spinid.perception.clouds import load_run
    from spinid.perception.coverage import coverage_metrics
    from spinid.perception.trajectory import read_trajectory

    if not voxel > 0 or not radius > 0:
        raise SpinidError("--voxel and --radius must be > 0")
    files = [r for r in runs if r.suffix.lower() in (".ply", ".pcd")]
    trajs = [read_trajectory(p) for p in trajectory or []]
    if trajs and len(trajs) != len(files):
        raise SpinidError(f"--trajectory given {len(trajs)} times for {len(files)} .ply/.pcd "
                          "runs: give one per point-cloud file, in order, or none")
    pairs = iter(trajs)
    loaded = [load_run(r, voxel, next(pairs) if trajs and r in files else None,
                       cloud_topic=cloud_topic, odom_topic=odom_topic) for r in runs]
    rep = coverage_metrics(loaded, voxel_m=voxel, radius_m=radius)
    if report is not None:
        from spinid.report.perception import coverage_report

        coverage_report(rep, loaded, inputs=[*runs, *(trajectory or [])]).write(report)
    if as_json:
        from dataclasses import asdict

        from spinid.jsonsafe import json_safe
        typer.echo(json.dumps(json_safe(asdict(rep))))
        return
    lines = [f"reference  {rep.n_ref_voxels} voxels of {voxel:g} m (union of {len(runs)} runs), "
             f"{rep.n_ref_cells} projected cells",
             f"{'run':<28}{'voxels':>9}{'C_3D':>9}{f'C_{radius:g}m':>9}{'time':>9}"
             f"{'C_3D rate':>12}{'C_3m rate':>12}"]
    for r in rep.runs:
        lines.append(f"{r.name:<28}{r.n_voxels:>9}{r.c3d_pct:>8.1f}%"
                     f"{_num(r.c3m_pct, '{:.1f}', '%'):>9}{_num(r.duration_s, '{:.1f}', ' s'):>9}"
                     f"{_num(r.c3d_rate_pct_per_s, '{:.3f}', ' %/s'):>12}"
                     f"{_num(r.c3m_rate_pct_per_s, '{:.3f}', ' %/s'):>12}")
    if report is not None:
        lines += ["", f"report     {report}"]
    typer.echo("\n".join(lines))
