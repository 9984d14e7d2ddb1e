"""HTML reports of ``spinid fov --report`` and ``spinid coverage --report``.

The report layer sits above :mod:`spinid.perception`; the analysis modules never import it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from spinid.model.airframe import Airframe
from spinid.perception import fov
from spinid.perception.analysis import FovAnalysis
from spinid.perception.capture import reference_mounts
from spinid.perception.coverage import (
    CoverageReport,
    Run,
    projected_cells,
    within_distance_of_path,
)
from spinid.perception.scene import Scene, scan
from spinid.perception.trajectory import hover_spin
from spinid.report import Report, interactive, plots

_SKY = fov.DirectionGrid(180, 360)


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _fmt(x: float | None, pattern: str = "{:.3f}") -> str:
    return "never" if x is None or not math.isfinite(x) else pattern.format(x)


# ------------------------------------------------------------------------------ fov


def _mount_table(res: FovAnalysis) -> pd.DataFrame:
    rows = {}
    for m in res.mounts:
        row = {"tilt [deg]": m.tilt_deg, "spin [rad/s]": m.spin_rate_radps,
               "lowest [deg]": m.lowest_deg, "highest [deg]": m.highest_deg,
               "all-around band [deg]": "none" if m.omni_band_deg is None else
               f"{m.omni_band_deg[0]:+.1f} … {m.omni_band_deg[1]:+.1f}",
               "vertical FoV [deg]": m.swept_vfov_deg, "Ω_eff [sr]": m.omega_eff_sr,
               "S_FoV": m.s_fov, "refresh [s]": _fmt(m.refresh_period_s)}
        for k, v in m.time_to_fraction_s.items():
            row[f"t to {float(k):.0%} of sphere [s]"] = _fmt(v)
        rows[m.name] = row
    return pd.DataFrame.from_dict(rows, orient="index").rename_axis("mount")


def _fraction_curves(res: FovAnalysis, af: Airframe
                     ) -> tuple[np.ndarray, dict[str, np.ndarray], float]:
    """Time [s], the fraction of the sphere each reference mount has seen by then (closed
    form), and the spinning mount's refresh period ``T_s`` (NaN when it does not spin)."""
    spin = res.mounts[0]
    T = spin.refresh_period_s if math.isfinite(spin.refresh_period_s) else 1.0
    t = np.linspace(0.0, 1.25 * T, 151)
    curves = {m.name: np.array([fov.solid_angle_after_sweep_sr(m.lidar, p) / fov.FULL_SPHERE_SR
                                for p in abs(m.spin_rate_radps) * t])
              for m in reference_mounts(af, res.spin_rate_radps)}
    return t, curves, spin.refresh_period_s


def _fraction_over_time(res: FovAnalysis, af: Airframe) -> Figure:
    t, curves, T = _fraction_curves(res, af)
    with matplotlib.rc_context(plots.STYLE):
        fig = _figure(7.5, 3.6)
        ax = fig.add_subplot()
        for i, (name, frac) in enumerate(curves.items()):
            ax.plot(t, frac, color=plots.PALETTE[i], label=name, lw=1.6 if i == 0 else 1.3,
                    ls="-" if i == 0 else (0, (4, 2 + i)))
        if math.isfinite(T):
            ax.axvline(T, color="#555555", lw=0.9, ls=":")
            ax.text(T, 0.97, " T_s = 2π/Ω", color="#555555", va="top", fontsize=9)
        ax.set_xlabel("time since start of hover [s]")
        ax.set_ylabel("fraction of the sphere seen")
        ax.set_ylim(0.0, 1.0)
        ax.legend(loc="lower right")
    return fig


def _fraction_interactive(res: FovAnalysis, af: Airframe):
    t, curves, T = _fraction_curves(res, af)
    panel = interactive.Panel("fraction of the sphere seen since the start of the hover",
                              "fraction of the sphere", [
                                  interactive.Line(name, t, frac, color=plots.PALETTE[i],
                                                   dash=interactive.DASHES[min(i, 1)])
                                  for i, (name, frac) in enumerate(curves.items())],
                              vlines=[(T, "T_s = 2 pi / Omega")] if math.isfinite(T) else [])
    return interactive.time_panels([panel], xlabel="time since start of hover [s]",
                                   height=300)[0]


def _sky_maps(res: FovAnalysis, af: Airframe) -> Figure:
    mounts = reference_mounts(af, res.spin_rate_radps)
    with matplotlib.rc_context(plots.STYLE):
        fig = _figure(9.0, 2.9)
        axes = fig.subplots(1, len(mounts), sharey=True)
        for ax, m in zip(axes, mounts, strict=True):
            dur = 2.0 * math.pi / abs(m.spin_rate_radps) if m.spinning else 0.0
            cov = fov.swept_coverage(hover_spin(1.0, m.spin_rate_radps, dur), m.lidar, _SKY)
            e = np.degrees(_SKY.elevations_rad())
            ax.pcolormesh(np.linspace(0, 360, _SKY.n_az + 1), np.append(e, 90.0),
                          cov.seen.astype(float), cmap="Blues", vmin=-0.3, vmax=1.3,
                          shading="flat", rasterized=True)
            ax.set_title(f"{m.name}\nS_FoV = {cov.solid_angle_sr / fov.FULL_SPHERE_SR:.3f}",
                         fontsize=10)
            ax.set_xlabel("world azimuth [deg]")
            ax.set_xticks([0, 90, 180, 270, 360])
            ax.grid(False)
        axes[0].set_ylabel("elevation [deg]")
        axes[0].set_ylim(-90, 90)
    return fig


def _obstacle_views(res: FovAnalysis, af: Airframe) -> Figure:
    mounts = reference_mounts(af, res.spin_rate_radps)
    scene = Scene(tuple(o.box for o in res.obstacles))
    with matplotlib.rc_context(plots.STYLE):
        fig = _figure(9.0, 3.2)
        axes = fig.subplots(1, len(mounts), sharex=True, sharey=True)
        for ax, m in zip(axes, mounts, strict=True):
            dur = 2.0 * math.pi / abs(m.spin_rate_radps) if m.spinning else 0.0
            traj = hover_spin(res.hover_height_m, m.spin_rate_radps, dur,
                              max_yaw_step_rad=math.radians(3.0))
            pts, hits = [], []
            for _, p, h in scan(scene, traj, m.lidar, m.lidar.ray_grid(1.5, 1.5)):
                pts.append(p)
                hits.append(h)
            p, h = np.vstack(pts), np.concatenate(hits)
            near = np.linalg.norm(p[:, :2], axis=1) < 3.0
            ax.scatter(p[near & (h == 0), 0], p[near & (h == 0), 1], s=0.3, color="#b8c2cc",
                       rasterized=True)
            ax.scatter(p[h > 0, 0], p[h > 0, 1], s=0.6, color=plots.PALETTE[1],
                       rasterized=True)
            for o in res.obstacles:
                lo, hi = o.box.lo, o.box.hi
                ax.add_patch(Rectangle(lo[:2], hi[0] - lo[0], hi[1] - lo[1], fill=False,
                                       ec="#111111", lw=1.0))
            ax.plot(0, 0, marker="^", color="#111111")
            n_obs = int(np.count_nonzero(h > 0))
            ax.set_title(f"{m.name}\n{n_obs} returns on obstacles", fontsize=10)
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
        axes[0].set_ylabel("y [m]")
        axes[0].set_xlim(-3, 3)
        axes[0].set_ylim(-3, 3)
    return fig


def fov_report(res: FovAnalysis, af: Airframe, inputs: Sequence[str | Path] = ()) -> Report:
    """The ``spinid fov`` report: summary, envelope, sphere coverage, obstacle capture."""
    spin = res.mounts[0]
    rep = Report(f"spinid fov: {res.airframe}")
    items = {"spin rate": f"{res.spin_rate_radps:.2f} rad/s ({res.spin_rate_source})",
             "swept vertical FoV": f"{spin.swept_vfov_deg:.0f}°",
             "S_FoV spinning / fixed": f"{spin.s_fov:.3f} / {res.mounts[1].s_fov:.3f}",
             "refresh T_s": f"{_fmt(spin.refresh_period_s)} s"}
    text = (f"The {spin.tilt_deg:g}°-tilted LiDAR of {res.airframe}, spinning at "
            f"{res.spin_rate_radps:.2f} rad/s, sweeps {spin.lowest_deg:+.0f}° to "
            f"{spin.highest_deg:+.0f}° of elevation at every azimuth within one rotation "
            f"(eq. 4), i.e. S_FoV = {spin.s_fov:.3f} of the sphere, against "
            f"{res.mounts[1].s_fov:.3f} for either fixed reference.")
    for o in res.obstacles:
        caught = [c.mount for c in o.captures if c.captured]
        items[o.box.name] = ", ".join(caught) if caught else "missed by all"
        text += (f" {o.box.name} needs ≥ {o.depression.min_deg:.1f}° of depression; "
                 f"captured by: {', '.join(caught) if caught else 'none'}.")
    rep.summary(text, items)
    if inputs:
        rep.inputs(list(inputs))
    rep.section("Swept envelope", "Closed forms for a level hover (module "
                "`spinid.perception.fov`): the sensor is pitched down by β about body y.")
    deg = "{:.1f}"
    rep.table(_mount_table(res), caption="Swept-FoV figures per mount",
              float_fmt={"tilt [deg]": deg, "spin [rad/s]": "{:.2f}", "lowest [deg]": deg,
                         "highest [deg]": deg, "vertical FoV [deg]": deg,
                         "Ω_eff [sr]": "{:.3f}", "S_FoV": "{:.3f}"}, highlight_max=["S_FoV"])
    li = reference_mounts(af, res.spin_rate_radps)[0].lidar
    env = {"spinning tilted, one turn": (spin.lowest_deg, spin.highest_deg),
           "fixed horizontal": (li.lower_deg, li.upper_deg),
           "fixed tilted, forward": (li.lower_deg - li.tilt_deg, li.upper_deg - li.tilt_deg),
           "fixed tilted, rearward": (li.lower_deg + li.tilt_deg, li.upper_deg + li.tilt_deg)}
    marks = {f"{plots.literal(o.box.name)} edge": -o.depression.min_deg for o in res.obstacles}
    rep.figure(plots.fov_envelope(env, marks), caption="Vertical coverage (elevation) of each "
               "mount; dashed: the depression an obstacle needs")
    rep.section("Sphere coverage over time")
    rep.interactive(_fraction_interactive(res, af), caption="Fraction of the full sphere seen "
                    "since the start of the hover (closed form); dotted: T_s = 2 pi / Omega",
                    fallback=_fraction_over_time(res, af))
    rep.figure(_sky_maps(res, af), caption="Directions seen within one rotation (direction "
               "grid, 1° class)")
    if res.obstacles:
        rep.section("Obstacle capture", "Ray casting over one rotation of the spinning "
                    "vehicle, line of sight included; fixed mounts are scanned once.")
        rows = []
        for o in res.obstacles:
            for c in o.captures:
                rows.append({"obstacle": o.box.name, "mount": c.mount,
                             "needs depression [deg]": o.depression.min_deg,
                             "azimuth seeing it [deg]": o.sector_deg[c.mount],
                             "captured": "yes" if c.captured else "no",
                             "first seen [s]": _fmt(c.first_time_s),
                             "at yaw [deg]": _fmt(c.first_yaw_deg, "{:+.1f}"),
                             "returns": c.n_returns})
        rep.table(pd.DataFrame(rows), caption="Obstacle capture per mount", float_fmt="{:.2f}")
        rep.figure(_obstacle_views(res, af), caption="Top view of the accumulated returns "
                   "within 3 m over one rotation (orange: obstacle returns)")
    if res.trajectory is not None:
        t = res.trajectory
        rep.section("Trajectory", f"Swept directions along {t.source} (direction grid, body "
                    "tilt included).")
        row = {"window [s]": f"{t.start_s:.2f} + {t.duration_s:.2f}",
               "mean yaw rate [rad/s]": t.mean_yaw_rate_radps, "turns": t.turns,
               "envelope [deg]": "none" if t.envelope_deg is None else
               f"{t.envelope_deg[0]:+.1f} … {t.envelope_deg[1]:+.1f}",
               "Ω [sr]": t.omega_sr, "S_FoV": t.s_fov, "first turn [s]": _fmt(t.first_turn_s)}
        row.update({f"t to {float(k):.0%} [s]": _fmt(v) for k, v in t.time_to_fraction_s.items()})
        rep.table(pd.DataFrame([row]), caption="Trajectory window", float_fmt="{:.3f}")
    return rep


# ------------------------------------------------------------------------------ coverage


_MAP_COLOURS = ("#ffffff", "#d5dbe1", "#b9e3d2", "#0072B2", "#005a4e")
_MAP_LABELS = ("", "reference, not seen by the run", "reference within radius, not seen",
               "seen by the run", "seen by the run, within radius")


def _coverage_maps(rep: CoverageReport, runs: Sequence[Run]) -> Figure:
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    ref = np.unique(np.concatenate([r.voxels for r in runs]))
    cells = projected_cells(ref)
    centres = (cells + 0.5) * rep.voxel_m
    lo = cells.min(axis=0)
    shape = tuple(cells.max(axis=0) - lo + 1)
    extent = (lo[0] * rep.voxel_m, (lo[0] + shape[0]) * rep.voxel_m,
              lo[1] * rep.voxel_m, (lo[1] + shape[1]) * rep.voxel_m)
    n = len(runs)
    with matplotlib.rc_context(plots.STYLE):
        fig = _figure(min(4.2 * n, 12.6), 4.4)
        axes = np.atleast_1d(fig.subplots(1, n, sharex=True, sharey=True))
        for ax, run in zip(axes, runs, strict=True):
            own = {tuple(c) for c in projected_cells(run.voxels)}
            seen = np.array([tuple(c) in own for c in cells])
            near = (np.zeros(len(cells), bool) if run.path_xy_m is None
                    else within_distance_of_path(centres, run.path_xy_m, rep.radius_m))
            img = np.zeros(shape, dtype=int)
            img[cells[:, 0] - lo[0], cells[:, 1] - lo[1]] = 1 + near + 2 * seen
            ax.imshow(img.T, origin="lower", extent=extent, interpolation="nearest",
                      cmap=ListedColormap(_MAP_COLOURS), vmin=0, vmax=4)
            if run.path_xy_m is not None:
                ax.plot(run.path_xy_m[:, 0], run.path_xy_m[:, 1], color=plots.PALETTE[1],
                        lw=1.4)
            ax.set_title(plots.literal(run.name), fontsize=10)
            ax.set_xlabel("x [m]")
            ax.grid(False)
        axes[0].set_ylabel("y [m]")
        handles = [Patch(facecolor=c, edgecolor="#999999", label=lab)
                   for c, lab in zip(_MAP_COLOURS[1:], _MAP_LABELS[1:], strict=True)]
        handles.append(matplotlib.lines.Line2D([], [], color=plots.PALETTE[1],
                                               label="trajectory"))
        fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=8)
    return fig


def coverage_report(rep: CoverageReport, runs: Sequence[Run],
                    inputs: Sequence[str | Path] = ()) -> Report:
    """The ``spinid coverage`` report: table of C_3D, C_3m, rates and the projected maps."""
    out = Report("spinid coverage")
    best = max(rep.runs, key=lambda r: r.c3d_pct)
    out.summary(
        f"{len(rep.runs)} runs voxelised at {rep.voxel_m:g} m; their union ({rep.n_ref_voxels} "
        f"voxels, {rep.n_ref_cells} projected cells) is the reference (Sec. VI-E). Highest "
        f"relative 3-D coverage: {best.name} ({best.c3d_pct:.1f} %).",
        {r.name: f"C_3D {r.c3d_pct:.1f} %, C_{rep.radius_m:g}m "
                 f"{_fmt(r.c3m_pct, '{:.1f}')} %" for r in rep.runs})
    if inputs:
        out.inputs(list(inputs))
    out.section("Coverage", "C_3D = |V_run| / |V_ref|; C_3m = share of the projected "
                f"reference map within {rep.radius_m:g} m of the run's trajectory; rates = "
                "coverage / run duration.")
    df = pd.DataFrame([{"voxels": r.n_voxels, "C_3D [%]": r.c3d_pct,
                        f"C_{rep.radius_m:g}m [%]": r.c3m_pct, "duration [s]": r.duration_s,
                        "C_3D rate [%/s]": r.c3d_rate_pct_per_s,
                        "C_3m rate [%/s]": r.c3m_rate_pct_per_s} for r in rep.runs],
                      index=pd.Index([r.name for r in rep.runs], name="run")).astype(float)
    out.table(df, caption="Relative coverage per run",
              float_fmt={"voxels": "{:.0f}", "C_3D [%]": "{:.1f}",
                         f"C_{rep.radius_m:g}m [%]": "{:.1f}", "duration [s]": "{:.1f}",
                         "C_3D rate [%/s]": "{:.3f}", "C_3m rate [%/s]": "{:.3f}"},
              highlight_max=["C_3D [%]"])
    out.figure(_coverage_maps(rep, runs), caption="Projected reference map C_ref per run: "
               f"cells the run saw, and cells within {rep.radius_m:g} m of its trajectory "
               "(the C_3m numerator)")
    return out
