"""Standard spinid figures, drawn with Matplotlib's Agg canvas and a fixed style.

Every function returns a :class:`matplotlib.figure.Figure` made without pyplot (no global
figure registry, no GUI backend), ready for :meth:`spinid.report.Report.figure`. Styling
is fixed here (font sizes, colours, grid), so the same data give the same image.
Units are part of the axis labels; frames follow the package conventions (world z up,
body FLU).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from spinid.report.style import MEASURED_COLOR, PALETTE

STYLE = {
    "font.size": 10,
    "font.family": "DejaVu Sans",
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "axes.grid": True,
    "axes.axisbelow": True,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.prop_cycle": matplotlib.cycler(color=PALETTE),
    "grid.color": "#dfe3e8",
    "grid.linewidth": 0.7,
    "legend.fontsize": 9,
    "legend.frameon": False,
    "lines.linewidth": 1.3,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "figure.facecolor": "white",
    "figure.dpi": 100,
    "path.simplify": True,
}


def literal(text: object) -> str:
    """User text (file names, obstacle names, airframe names) shown verbatim in a figure:
    ``$`` is escaped so matplotlib never parses it as mathtext (``$\\bad{$`` would raise)."""
    return str(text).replace("$", r"\$")


def _figure(width_in: float, height_in: float) -> Figure:
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _legend_above(ax, ncols: int, **kwargs) -> None:
    """Legend in one row above the axes, right-aligned (keeps the data unobstructed)."""
    ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=ncols, borderaxespad=0.2,
              handlelength=1.6, columnspacing=1.2, **kwargs)


def rms(x: np.ndarray) -> float:
    """RMS of the finite samples (rows of a 2-D array: of their Euclidean norm); NaN if none."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)] if x.ndim == 1 else x[np.all(np.isfinite(x), axis=1)]
    if x.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean(x**2 if x.ndim == 1 else np.sum(x**2, axis=1))))


def _as_1d(name: str, t: np.ndarray, y) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    if y.shape[0] != t.shape[0]:
        raise ValueError(f"{name}: {y.shape[0]} samples but t has {t.shape[0]}")
    return y


def residuals_over_time(t, residuals: Mapping[str, np.ndarray], ylabel: str,
                        axis_labels: Sequence[str] = ("x", "y", "z"),
                        title: str | None = None) -> Figure:
    """Fit residuals against time, one panel per entry (shared time axis).

    Parameters
    ----------
    t : array_like, shape (n,)
        Time [s].
    residuals : mapping of str to array
        Name → residual, shape ``(n,)`` or ``(n, k)`` (one line per column, labelled with
        ``axis_labels``), e.g. the drag residual of eq. (9) or the rotational residual of
        eq. (10).
    ylabel : str
        Residual label with unit, e.g. ``"a_B residual [m/s²]"``.
    axis_labels : sequence of str
        Column labels for 2-D residuals.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(t, dtype=float)
    with matplotlib.rc_context(STYLE):
        n = max(len(residuals), 1)
        fig = _figure(10.0, 1.9 + 1.6 * n)
        axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
        for ax, (name, r) in zip(axes, residuals.items(), strict=False):
            r = _as_1d(name, t, r)
            cols = r[:, None] if r.ndim == 1 else r
            for j in range(cols.shape[1]):
                lab = axis_labels[j] if r.ndim == 2 else name
                ax.plot(t, cols[:, j], color=PALETTE[j % len(PALETTE)], lw=0.9,
                        label=f"{lab} (RMS {rms(cols[:, j]):.3g})")
            ax.axhline(0.0, color="#888888", lw=0.8)
            ax.set_title(name, loc="left")
            ax.set_ylabel(ylabel)
            _legend_above(ax, ncols=min(cols.shape[1], 4))
        axes[-1].set_xlabel("time [s]")
        if title:
            fig.suptitle(title)
    return fig


def predicted_vs_measured(t, measured, predicted: Mapping[str, np.ndarray],
                          axis_labels: Sequence[str] = ("x", "y", "z"), units: str = "m/s²",
                          quantity: str = r"a_B", title: str | None = None) -> Figure:
    """Measured vs model-predicted 3-axis signal, one panel per axis, RMSE in the legend.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time [s].
    measured : array_like, shape (n, 3)
        Measured signal (e.g. body acceleration labels, Sec. VI-C).
    predicted : mapping of str to array_like, shape (n, 3)
        Model tier (e.g. ``"rigid body"``, ``"+ drag"``, ``"full"``) → prediction.
    axis_labels : sequence of str
        Names of the three axes.
    units : str
        Unit of the signal, shown on the y axes.
    quantity : str
        Mathtext symbol of the signal (e.g. ``"a_B"``, ``r"\\dot\\omega"``); the axis
        label is ``$<quantity>$ (<axis>) [<units>]``.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(t, dtype=float)
    y = _as_1d("measured", t, measured)
    if y.ndim != 2 or y.shape[1] != len(axis_labels):
        raise ValueError(f"measured must have shape (n, {len(axis_labels)}), got {y.shape}")
    with matplotlib.rc_context(STYLE):
        k = y.shape[1]
        fig = _figure(10.0, 1.4 + 2.0 * k)
        axes = fig.subplots(k, 1, sharex=True, squeeze=False)[:, 0]
        for j, ax in enumerate(axes):
            ax.plot(t, y[:, j], color=MEASURED_COLOR, lw=0.8, alpha=0.55, label="measured")
            for i, (tier, p) in enumerate(predicted.items()):
                p = _as_1d(tier, t, p)
                ax.plot(t, p[:, j], color=PALETTE[i % len(PALETTE)], lw=1.1, alpha=0.9,
                        label=f"{tier} (RMSE {rms(p[:, j] - y[:, j]):.3g})")
            ax.set_ylabel(f"${quantity}$ ({axis_labels[j]}) [{units}]")
            _legend_above(ax, ncols=min(len(predicted) + 1, 4))
        axes[-1].set_xlabel("time [s]")
        if title:
            fig.suptitle(title)
    return fig


def spin_window(t, omega_z, window: tuple[float, float], mean: float | None = None,
                std: float | None = None, title: str | None = None) -> Figure:
    """Self-rotation rate Ω_z(t) with the steady-hover averaging window (Sec. VI-B).

    Parameters
    ----------
    t : array_like, shape (n,)
        Time [s].
    omega_z : array_like, shape (n,)
        Body yaw rate [rad/s].
    window : (float, float)
        Start and end of the steady window [s].
    mean, std : float, optional
        Window mean and standard deviation [rad/s]; computed from the samples in the
        window when omitted.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Annotated with ``Ω̄_z ± σ`` and the rotation period ``T_s = 2π / Ω̄_z``.
    """
    t = np.asarray(t, dtype=float)
    w = _as_1d("omega_z", t, omega_z)
    t0, t1 = float(window[0]), float(window[1])
    if not t1 > t0:
        raise ValueError(f"spin window must have t1 > t0, got ({t0}, {t1})")
    inside = (t >= t0) & (t <= t1)
    if mean is None or std is None:
        if not inside.any():
            raise ValueError(f"no samples inside the spin window ({t0}, {t1}) s")
        mean = float(np.mean(w[inside])) if mean is None else mean
        std = float(np.std(w[inside])) if std is None else std
    with matplotlib.rc_context(STYLE):
        fig = _figure(10.0, 3.6)
        ax = fig.add_subplot()
        ax.axvspan(t0, t1, color=PALETTE[5], alpha=0.15, lw=0, label="steady window")
        ax.plot(t, w, color=PALETTE[0], lw=1.0, label=r"$\Omega_z$")
        ax.fill_between([t0, t1], mean - std, mean + std, color=PALETTE[1], alpha=0.25, lw=0)
        ax.hlines(mean, t0, t1, color=PALETTE[1], lw=2.0, label=r"window mean $\pm\,\sigma$")
        period = 2.0 * np.pi / abs(mean) if mean else float("inf")
        ax.text(0.01, 0.96, rf"$\bar{{\Omega}}_z = {mean:.3g} \pm {std:.2g}$ rad/s     "
                rf"$T_s = 2\pi/\bar{{\Omega}}_z = {period:.3g}$ s",
                transform=ax.transAxes, va="top", ha="left",
                bbox={"facecolor": "white", "edgecolor": "#cccccc", "boxstyle": "round"})
        ax.set_xlabel("time [s]")
        ax.set_ylabel(r"$\Omega_z$ [rad/s]")
        _legend_above(ax, ncols=3)
        if title:
            ax.set_title(title, loc="left")
    return fig


def tracking_error_distributions(errors: Mapping[tuple[str, float], np.ndarray],
                                 ylabel: str = "position tracking error [m]",
                                 title: str | None = None) -> Figure:
    """Box plots of tracking error per reference speed, one colour per label (Fig. 4 A3).

    Parameters
    ----------
    errors : mapping of (label, speed) to array_like
        ``(prototype label, reference speed [m/s])`` → error norms [m].
    ylabel : str
        Y-axis label.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Boxes span the quartiles, whiskers 1.5 IQR, the white dot marks the RMSE.
    """
    by_key = {(str(lab), float(v)): np.asarray(e, dtype=float) for (lab, v), e in errors.items()}
    labels = list(dict.fromkeys(k[0] for k in by_key))
    speeds = sorted({k[1] for k in by_key})
    n_lab = max(len(labels), 1)
    width = 0.8 / n_lab
    with matplotlib.rc_context(STYLE):
        fig = _figure(10.0, 4.2)
        ax = fig.add_subplot()
        for i, label in enumerate(labels):
            color = PALETTE[i % len(PALETTE)]
            data, pos = [], []
            for j, v in enumerate(speeds):
                e = by_key.get((label, v))
                if e is None:
                    continue
                data.append(e[np.isfinite(e)])
                pos.append(j + (i - (n_lab - 1) / 2) * width)
            if not data:
                continue
            ax.boxplot(data, positions=pos, widths=width * 0.85, patch_artist=True,
                       showfliers=True, manage_ticks=False,
                       boxprops={"facecolor": color, "alpha": 0.55, "edgecolor": color},
                       medianprops={"color": "#111111", "lw": 1.2},
                       whiskerprops={"color": color}, capprops={"color": color},
                       flierprops={"marker": ".", "markersize": 2, "markeredgecolor": color,
                                   "alpha": 0.4})
            ax.plot(pos, [rms(d) for d in data], "o", color="white", markeredgecolor="#111111",
                    markersize=4, zorder=5)
        ax.set_xticks(range(len(speeds)), [f"{v:g} m/s" for v in speeds])
        ax.set_xlim(-0.6, len(speeds) - 0.4)
        ax.set_xlabel("reference speed")
        ax.set_ylabel(ylabel)
        ax.set_ylim(bottom=0.0)
        handles = [Patch(facecolor=PALETTE[i % len(PALETTE)], alpha=0.55, label=lab)
                   for i, lab in enumerate(labels)]
        handles.append(matplotlib.lines.Line2D([], [], marker="o", ls="", color="white",
                                               markeredgecolor="#111111", label="RMSE"))
        _legend_above(ax, ncols=len(handles), handles=handles)
        if title:
            ax.set_title(title, loc="left")
    return fig


def trajectories(ref, flown: Mapping[str, np.ndarray], t=None,
                 title: str | None = None) -> Figure:
    """Reference vs flown trajectories: top view (x-y, equal axes) and height over time.

    Parameters
    ----------
    ref : array_like, shape (n, 3)
        Reference position in the world frame [m] (z up).
    flown : mapping of str to array_like, shape (m, 3)
        Label → flown position [m].
    t : array_like, shape (n,), optional
        Common time stamps [s] of ``ref`` and every flown track; without it the height
        panel uses the sample index.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    r = np.asarray(ref, dtype=float)
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"ref must have shape (n, 3), got {r.shape}")
    with matplotlib.rc_context(STYLE):
        fig = _figure(10.0, 4.6)
        top, side = fig.subplots(1, 2, width_ratios=[1.15, 1.0])
        x_ref = np.asarray(t, dtype=float) if t is not None else np.arange(len(r))
        top.plot(r[:, 0], r[:, 1], color=MEASURED_COLOR, ls="--", lw=1.2, label="reference")
        side.plot(x_ref, r[:, 2], color=MEASURED_COLOR, ls="--", lw=1.2, label="reference")
        for i, (label, p) in enumerate(flown.items()):
            p = np.asarray(p, dtype=float)
            if p.ndim != 2 or p.shape[1] != 3:
                raise ValueError(f"flown[{label!r}] must have shape (m, 3), got {p.shape}")
            x = x_ref if t is not None and len(p) == len(x_ref) else np.arange(len(p))
            color = PALETTE[i % len(PALETTE)]
            top.plot(p[:, 0], p[:, 1], color=color, lw=1.1, label=label)
            side.plot(x, p[:, 2], color=color, lw=1.1, label=label)
        top.set_aspect("equal", adjustable="datalim")
        top.set_xlabel("x [m]")
        top.set_ylabel("y [m]")
        top.set_title("top view", loc="left")
        side.set_xlabel("time [s]" if t is not None else "sample")
        side.set_ylabel("z [m]")
        side.set_title("height", loc="left")
        handles, names = top.get_legend_handles_labels()
        fig.legend(handles, names, loc="outside upper center", ncols=len(names))
        if title:
            fig.suptitle(title)
    return fig


def tradeoff(T_s, e_rmse, labels: Sequence[str], selected: str | None = None,
             title: str | None = None) -> Figure:
    """Rotation period T_s vs tracking error e_RMSE, one point per configuration (Table IV).

    Parameters
    ----------
    T_s : array_like, shape (k,)
        Self-rotation period ``2π / Ω̄_z`` [s] (shorter refreshes the swept FoV faster).
    e_rmse : array_like, shape (k,)
        Position tracking RMSE [m] (lower is better).
    labels : sequence of str
        Configuration labels (e.g. ``"I (α=0.50)"``).
    selected : str, optional
        Label of the selected configuration, drawn highlighted.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    ts = np.asarray(T_s, dtype=float)
    e = np.asarray(e_rmse, dtype=float)
    if not (ts.shape == e.shape == (len(labels),)):
        raise ValueError(f"T_s {ts.shape}, e_rmse {e.shape} and {len(labels)} labels differ")
    if selected is not None and selected not in labels:
        raise ValueError(f"selected {selected!r} is not one of the labels {list(labels)}")
    with matplotlib.rc_context(STYLE):
        fig = _figure(7.0, 4.6)
        ax = fig.add_subplot()
        order = np.argsort(ts)
        ax.plot(ts[order], e[order], color="#9aa5b1", lw=1.0, zorder=1)
        notes = {}
        for i, lab in enumerate(labels):
            is_sel = lab == selected
            ax.scatter(ts[i], e[i], s=140 if is_sel else 60, zorder=3,
                       color=PALETTE[1] if is_sel else PALETTE[0],
                       marker="*" if is_sel else "o", edgecolor="#111111", linewidth=0.6)
            notes[i] = ax.annotate(lab + ("  (selected)" if is_sel else ""), (ts[i], e[i]),
                                   textcoords="offset points", xytext=(8, 6), fontsize=9,
                                   fontweight="bold" if is_sel else "normal")
        ax.set_xlabel(r"self-rotation period $T_s$ [s]   (shorter = faster FoV refresh)")
        ax.set_ylabel(r"position tracking $e_\mathrm{RMSE}$ [m]")
        ax.margins(x=0.25, y=0.25)
        # selected label first, then left to right: each takes the first free offset
        seq = [i for i, lab in enumerate(labels) if lab == selected]
        seq += [int(k) for k in order if labels[k] != selected]
        _separate_labels(fig, [notes[i] for i in seq])
        ax.text(0.99, 0.02, "better ↙", transform=ax.transAxes, ha="right", va="bottom",
                color="#5b6573")
        if title:
            ax.set_title(title, loc="left")
    return fig


#: label offsets [points] tried in turn by :func:`_separate_labels`
_LABEL_OFFSETS = ((8, 6), (8, -16), (8, 18), (8, -28), (8, 30), (8, -40), (-8, 6), (8, 42))


def _separate_labels(fig: Figure, notes: list) -> None:
    """Move each point annotation (in ``notes`` order) to the first offset of
    :data:`_LABEL_OFFSETS` whose text box overlaps no label placed before it."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    placed = []
    for note in notes:
        for dx, dy in _LABEL_OFFSETS:
            note.xyann = (dx, dy)
            note.set_horizontalalignment("left" if dx >= 0 else "right")
            box = note.get_window_extent(renderer).expanded(1.05, 1.15)
            if not any(box.overlaps(other) for other in placed):
                break
        else:
            note.xyann, box = _LABEL_OFFSETS[0], note.get_window_extent(renderer)
        placed.append(box)


def fov_envelope(envelopes: Mapping[str, tuple[float, float]],
                 marks: Mapping[str, float] | None = None, title: str | None = None) -> Figure:
    """Vertical coverage as elevation fans on a half-polar plot (eq. 4, Sec. VI-A).

    Parameters
    ----------
    envelopes : mapping of str to (float, float)
        Label → (lowest, highest) elevation covered [deg], negative below the horizon;
        e.g. the native Mid-360 band (-7, 52) and the swept envelope of a tilted,
        self-rotating mount (eq. 4).
    marks : mapping of str to float, optional
        Label → elevation [deg] drawn as a dashed ray (e.g. an obstacle edge at -18.4°).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        One fan per envelope from the sensor origin (first envelope outermost; radii only
        separate the fans), each labelled with its span in degrees.
    """
    with matplotlib.rc_context(STYLE):
        fig = _figure(8.0, 4.6)
        ax = fig.add_subplot(projection="polar")
        ax.set_thetamin(-90)
        ax.set_thetamax(90)
        n = max(len(envelopes), 1)
        handles = []
        for i, (label, (lo, hi)) in enumerate(envelopes.items()):
            lo, hi = float(lo), float(hi)
            if not hi > lo:
                raise ValueError(f"envelope {label!r}: upper {hi} must exceed lower {lo} deg")
            radius = 1.0 - 0.55 * i / n
            theta = np.radians(np.linspace(lo, hi, 181))
            color = PALETTE[i % len(PALETTE)]
            ax.fill_between(theta, 0.0, radius, color=color, alpha=0.30, lw=0)
            ax.plot(np.concatenate([[theta[0]], theta, [theta[-1]]]),
                    np.concatenate([[0.0], np.full_like(theta, radius), [0.0]]),
                    color=color, lw=1.4)
            handles.append(Patch(facecolor=color, edgecolor=color, alpha=0.5,
                                 label=f"{label}: {lo:+.1f}° to {hi:+.1f}°  ({hi - lo:.0f}°)"))
        dash = (0, (4, 3))
        for label, elev in (marks or {}).items():
            th = np.radians(float(elev))
            ax.plot([th, th], [0.0, 1.05], color="#111111", lw=1.2, ls=dash)
            handles.append(matplotlib.lines.Line2D([], [], color="#111111", ls=dash,
                                                   label=f"{label} ({float(elev):+.1f}°)"))
        ax.set_ylim(0, 1.06)
        ax.set_yticks([])
        ax.set_thetagrids(range(-90, 91, 15),
                          [f"{d}°" if d % 30 == 0 else "" for d in range(-90, 91, 15)])
        ax.grid(True, color="#dfe3e8")
        fig.legend(handles=handles, loc="outside right center", fontsize=9,
                   title="vertical coverage (elevation, 0° = horizon)", title_fontsize=9,
                   alignment="left")
        if title:
            ax.set_title(title, loc="left")
    return fig


def morris_plane(names: Sequence[str], mu_star, sigma, xlabel: str, ylabel: str) -> Figure:
    """Morris's screening plane: ``sigma`` against ``mu*`` per factor, the factors with an
    effect above 5 % of the largest labelled."""
    x, y = np.asarray(mu_star, float), np.asarray(sigma, float)
    fig = _figure(6.4, 4.2)
    ax = fig.add_subplot()
    ax.scatter(x, y, color=PALETTE[0], s=18)
    big = 0.05 * np.nanmax(x) if np.any(np.isfinite(x)) else np.inf
    for name, xi, yi in zip(names, x, y, strict=True):
        if np.isfinite(xi) and np.isfinite(yi) and xi > big:
            ax.annotate(literal(name), (xi, yi), fontsize=7, xytext=(3, 2),
                        textcoords="offset points")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return fig


def signed_effects(names: Sequence[str], effect, error, xlabel: str,
                   reference: float | None = None, reference_label: str = "") -> Figure:
    """Horizontal bars of a signed effect per factor with error bars, and an optional
    reference line (e.g. the change a measurement needs)."""
    effect, error = np.asarray(effect, float), np.asarray(error, float)
    fig = _figure(6.4, 0.22 * len(names) + 1.2)
    ax = fig.add_subplot()
    pos = np.arange(len(names))
    ax.barh(pos, np.nan_to_num(effect), xerr=np.nan_to_num(error), color=PALETTE[1],
            height=0.6)
    if reference is not None and np.isfinite(reference):
        ax.axvline(reference, color=PALETTE[2], ls="--", label=reference_label)
        ax.legend(loc="lower right", fontsize=7)
    ax.set_yticks(pos, [literal(n) for n in names], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel(xlabel)
    ax.grid(True, axis="x", alpha=0.3)
    return fig
