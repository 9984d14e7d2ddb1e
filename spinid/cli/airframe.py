"""``spinid airframe show|check``: inspect an airframe file and its allocation."""

from __future__ import annotations

import json

import numpy as np
import typer

from spinid.model.airframe import load_airframe
from spinid.model.allocation import summarize

airframe_app = typer.Typer(help="Inspect and check airframe description files.",
                           no_args_is_help=True)


def register(app: typer.Typer) -> None:
    app.add_typer(airframe_app, name="airframe")


def _fmt_matrix(m: np.ndarray) -> str:
    return "\n".join("    [" + "  ".join(f"{v:+9.4f}" for v in row) + "]" for row in m)


@airframe_app.command("show")
def show(
    file: str = typer.Argument(..., help="Airframe TOML, or a prototype name I, II, III."),
    params: str = typer.Option(None, "--params", help="Fitted parameter TOML to merge."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Print M(alpha), hover thrusts, tau_n, residual yaw torque, swept FoV and conditioning."""
    af = load_airframe(file, params)
    s = summarize(af)
    if as_json:
        typer.echo(json.dumps({
            "name": af.name, "alpha": af.alpha, "allocation": s.matrix.tolist(),
            "hover_thrusts_n": s.hover_thrusts_n.tolist(), "tau_n": s.tau_n,
            "residual_yaw_torque_n_m": s.residual_yaw_torque_n_m,
            "hover_utilisation": s.hover_utilisation, "cond_M_Fxy": s.cond_m_fxy,
            "swept_vfov_deg": s.swept_vfov_deg, "hoverable": s.hoverable,
        }))
        return
    alpha = "n/a (custom layout)" if af.alpha is None else f"{af.alpha:g}"
    lines = [
        f"airframe     {af.name}  ({af.source})",
        f"rotors       {af.n_rotors}, alpha = {alpha}",
        f"mass         {af.mass_kg:g} kg",
        "M(alpha)     rows [F; tau_x; tau_y; tau_z], eq. (1):",
        _fmt_matrix(s.matrix),
        "hover f      " + ", ".join(f"{f:.4f}" for f in s.hover_thrusts_n)
        + f" N   (max utilisation {s.hover_utilisation:.3f} of u_max)",
        f"tau_n        {s.tau_n:.4f}   ((1-alpha)/(1+alpha) for the tricopter)",
        f"tau_z_res    {s.residual_yaw_torque_n_m * 1e3:.3f} mN m   (eq. 3)",
        f"cond M_Fxy   {s.cond_m_fxy:.3f}",
        f"swept vFoV   {s.swept_vfov_deg:.1f} deg   (native {af.lidar.native_vfov_deg:g} deg "
        f"+ 2 x tilt {af.lidar.tilt_deg:g} deg, eq. 4)",
        f"hoverable    {'yes' if s.hoverable else 'NO: a hover thrust leaves [u_min, u_max]'}",
    ]
    aero = af.aero
    missing = [name for name, val in (("D/m", aero.drag_over_mass), ("c", aero.residual_bias),
                                      ("A_v", aero.residual_velocity),
                                      ("B_omega", aero.residual_rate)) if val is None]
    lines.append("aero         " + ("all coefficients present" if not missing
                                    else "missing " + ", ".join(missing)
                                    + " (identify with `spinid fit logs`)"))
    typer.echo("\n".join(lines))


@airframe_app.command("check")
def check(file: str = typer.Argument(..., help="Airframe TOML to validate.")) -> None:
    """Validate an airframe file; exit 0 and print 'ok' when it is valid."""
    af = load_airframe(file)
    s = summarize(af)
    if not s.hoverable:
        typer.echo(f"{file}: warning: a hover thrust leaves [u_min, u_max]", err=True)
    typer.echo(f"{file}: ok ({af.name}, {af.n_rotors} rotors)")
