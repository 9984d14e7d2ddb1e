"""Build a demonstration report with every table and plot type from synthetic data.

``python -m spinid.report.demo OUT.html [--seed N]``

The signals are synthetic (seeded noise around simple closed-form motions), not flight
results: the demo exists to show and test the report layout, and the browser test renders
it. The airframe table is computed from the shipped prototypes with eqs. (1)-(4).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from spinid.logs import schema as S
from spinid.model.airframe import load_airframe
from spinid.model.allocation import summarize
from spinid.model.rotations import quat_from_axis_angle
from spinid.report import Report, interactive, plots
from spinid.validate.spectra import flight_spectra


def _lemniscate(t: np.ndarray, speed_mps: float) -> np.ndarray:
    """A 10 m x 6 m lemniscate at 0.8-1.2 m height, traversed at roughly ``speed_mps``."""
    w = speed_mps / 8.0
    return np.column_stack([5.0 * np.sin(w * t), 3.0 * np.sin(2 * w * t),
                            1.0 + 0.2 * np.sin(w * t)])


def _spinning_hover(rng: np.random.Generator, rate_hz: float = 200.0) -> pd.DataFrame:
    """A 40 s canonical table of a level hover spinning at 7.3 rad/s: gyro noise, and an
    accelerometer with a body-fixed 0.05 m/s^2 x bias (a line at the spin frequency in the
    world frame)."""
    t = np.arange(0.0, 40.0, 1.0 / rate_hz)
    yaw = 7.3 * t
    q = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)
    gyro = np.column_stack([np.zeros_like(t), np.zeros_like(t), np.full_like(t, 7.3)])
    acc = np.column_stack([np.full_like(t, 0.05), np.zeros_like(t), np.full_like(t, 9.81)])
    cols = {S.TIME: t, **dict(zip(S.QUATERNION, q.T, strict=True)),
            **dict(zip(S.ANGULAR_RATE, (gyro + 0.01 * rng.standard_normal(gyro.shape)).T,
                       strict=True)),
            **dict(zip(S.SPECIFIC_FORCE, (acc + 0.05 * rng.standard_normal(acc.shape)).T,
                       strict=True))}
    return pd.DataFrame(cols)


def build(seed: int = 0) -> Report:
    """Assemble the demo :class:`Report` (deterministic for a given ``seed``)."""
    rng = np.random.default_rng(seed)
    rep = Report("spinid report demo — synthetic data",
                 command=["python", "-m", "spinid.report.demo"], seeds={"demo": seed})

    airframes = {name: load_airframe(name) for name in ("I", "II", "III")}
    rows = []
    for name, af in airframes.items():
        s = summarize(af)
        rows.append({"prototype": name, "alpha": af.alpha, "tau_n": s.tau_n,
                     "residual yaw torque [N m]": s.residual_yaw_torque_n_m,
                     "hover utilisation": s.hover_utilisation,
                     "swept vFoV [deg]": s.swept_vfov_deg, "hoverable": s.hoverable})
    af_table = pd.DataFrame(rows).set_index("prototype")

    t = np.arange(0.0, 30.0, 0.01)
    omega = 7.3 * (1.0 - np.exp(-t / 3.0)) + 0.15 * rng.standard_normal(t.size)
    window = (14.0, 26.0)
    inside = (t >= window[0]) & (t <= window[1])
    omega_mean = float(np.mean(omega[inside]))
    period = 2 * np.pi / omega_mean

    speeds = (2.0, 3.0, 4.0, 5.0)
    growth = {"I": 0.040, "II": 0.026, "III": 0.022}
    errors = {(p, v): np.abs(rng.normal(g * v, 0.35 * g * v, 400))
              for p, g in growth.items() for v in speeds}
    rmse5 = {p: float(np.sqrt(np.mean(errors[(p, 5.0)] ** 2))) for p in growth}
    periods = {"I": 0.57 * (1 + 0.02 * rng.standard_normal()), "II": period,
               "III": 1.34 * (1 + 0.02 * rng.standard_normal())}

    rep.summary(
        "This demo exercises every building block of a spinid report with **synthetic** "
        "signals. Real reports come from `spinid fit`, `spinid validate`, "
        "`spinid sweep-alpha` and `spinid perception` with `--report FILE.html`.",
        {"mean Ω_z (steady window)": f"{omega_mean:.2f} rad/s", "T_s": f"{period:.2f} s",
         "selected": "prototype II", "e_RMSE at 5 m/s (II)": f"{rmse5['II']:.3f} m"})
    rep.inputs([Path(__file__)])

    rep.section("Airframes", "Allocation summary of the shipped prototypes (eqs. 1–4).")
    rep.table(af_table, caption="Prototypes I–III: normalised residual torque τ_n and swept "
              "vertical FoV.", float_fmt={"alpha": "{:.2f}", "tau_n": "{:.3f}"},
              highlight_max=["tau_n"], highlight_rows=["II"])

    rep.section("Identification residuals")
    tf = t[:1500]
    res = {"translational residual a_B − (f/m − g)": 0.3 * rng.standard_normal((tf.size, 3)),
           "rotational residual ω̇ − J⁻¹(τ − ω×Jω)": np.column_stack(
               [0.8 * rng.standard_normal(tf.size), 0.8 * rng.standard_normal(tf.size),
                0.5 * np.sin(2 * tf) + 0.4 * rng.standard_normal(tf.size)])}
    rep.figure(plots.residuals_over_time(tf, res, ylabel="residual"),
               caption="Fit residuals over time (synthetic).")
    layout, note = interactive.time_panels([interactive.Panel(name, "residual", [
        interactive.Line(a, tf, r[:, j], color=plots.PALETTE[j]) for j, a in enumerate("xyz")])
        for name, r in res.items()])
    rep.interactive(layout, caption="The same residuals, interactive (linked time axes). "
                    + note)

    a_true = np.column_stack([2.0 * np.sin(1.3 * tf), 1.5 * np.cos(0.9 * tf),
                              0.4 * np.sin(3.1 * tf)])
    a_meas = a_true + 0.25 * rng.standard_normal(a_true.shape)
    tiers = {"rigid body": a_true * 0.7, "+ drag": a_true * 0.9,
             "full": a_true + 0.05 * rng.standard_normal(a_true.shape)}
    rep.figure(plots.predicted_vs_measured(tf, a_meas, tiers, units="m/s²"),
               caption="Predicted vs measured body acceleration per axis (synthetic).")
    val = pd.DataFrame({tier: [float(np.sqrt(np.mean((p[:, j] - a_meas[:, j]) ** 2)))
                               for j in range(3)] for tier, p in tiers.items()},
                       index=pd.Index(["x", "y", "z"], name="axis"))
    rep.table(val.T.rename_axis("model"), caption="Held-out acceleration RMSE [m/s²] "
              "(synthetic).", float_fmt="{:.3f}", highlight_min=["x", "y", "z"])

    rep.section("Self-rotation rate")
    rep.figure(plots.spin_window(t, omega, window), caption="Ω_z(t) with the steady window.")
    rep.section("Spectra")
    rep.interactive(interactive.spectra_grid(flight_spectra(_spinning_hover(rng), "demo")),
                    caption="PSDs of a synthetic spinning hover whose accelerometer has a "
                    "body-fixed bias: a line at the spin frequency in the world frame.")

    rep.section("Tracking")
    rep.figure(plots.tracking_error_distributions(errors),
               caption="Tracking-error distributions per speed and prototype (synthetic).")
    tl = np.arange(0.0, 40.0, 0.05)
    ref = _lemniscate(tl, 3.0)
    flown = {p: ref + g * 3 * rng.standard_normal(ref.shape).cumsum(axis=0) / 20
             for p, g in growth.items()}
    rep.figure(plots.trajectories(ref, flown, t=tl), caption="Reference vs flown (synthetic).")
    rep.interactive(interactive.top_view(ref, flown, title="top view"),
                    caption="Top view, interactive (synthetic).")

    rep.section("Configuration trade-off")
    labels = [f"{p} (α={airframes[p].alpha:.2f})" for p in growth]
    rep.figure(plots.tradeoff([periods[p] for p in growth], [rmse5[p] for p in growth],
                              labels, selected=labels[1]),
               caption="Self-rotation period vs tracking error at 5 m/s.")
    rep.interactive(interactive.scatter_labelled(
        [periods[p] for p in growth], [rmse5[p] for p in growth], labels,
        xlabel="T_s [s]", ylabel="e_RMSE at 5 m/s [m]", title="trade-off",
        extra={"alpha": [airframes[p].alpha for p in growth]}, selected=labels[1]),
        caption="The trade-off, interactive: hover a point for its values.")

    rep.section("Perception")
    lidar = airframes["II"].lidar
    lo, hi = lidar.lower_deg, lidar.upper_deg
    rep.figure(plots.fov_envelope({"horizontal mount": (lo, hi),
                                   "tilted, fixed": (lo - lidar.tilt_deg, hi - lidar.tilt_deg),
                                   "tilted, self-rotating": (lo - lidar.tilt_deg,
                                                             hi + lidar.tilt_deg)},
                                  marks={"obstacle edge": -18.4}),
               caption="Vertical coverage of the native, tilted and swept FoV (eq. 4).")
    return rep


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: write the demo report to the given path."""
    parser = argparse.ArgumentParser(prog="python -m spinid.report.demo", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", type=Path, help="output HTML file")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    args = parser.parse_args(argv)
    path = build(args.seed).write(args.out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
