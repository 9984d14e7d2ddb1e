"""Interactive report figures drawn with Bokeh (embedded by :meth:`Report.interactive`).

Why Bokeh: it is what PX4's Flight Review draws flight logs with, it writes its JavaScript
*inline* (``bokeh.resources`` ``mode="inline"``; the report stays one file that needs no
network), it serialises numpy arrays as binary (a decimated hour of 12 signals is about a
megabyte) and its figures share ranges natively (linked time axes) with pan, box and wheel
zoom, a reset and hover read-outs; no server is needed. Plotly would also do (its bundled
JS is about 3.5 MB per file against Bokeh's 1.3 MB core) and needs a second plotting API
beside Matplotlib's for the same figures; Matplotlib stays for the print fallback images.

Every function returns a Bokeh layout; nothing here touches files. Time series are drawn
decimated (:func:`spinid.report.decimate.minmax`, ``buckets`` per line, so every peak and
trough stays at its time and value) and :func:`time_panels` returns a note stating it. Labels
are plain text: user text is wrapped in :class:`bokeh.models.PlainText`, so a ``$$`` in a
file name cannot make Bokeh fetch MathJax from the network.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from spinid.report.decimate import BUCKETS, minmax
from spinid.report.style import MEASURED_COLOR, PALETTE

#: line dashes told apart in a legend (several logs overlaid: one dash per log)
DASHES = ("solid", "dashed", "dotted", "dotdash", "dashdot")
#: the toolbar of every figure; wheel zoom is active on scroll, pan on drag
TOOLS = "pan,xwheel_zoom,wheel_zoom,box_zoom,reset,save"
WIDTH_PX = 1040


@dataclass
class Line:
    """One drawn series: ``y(x)`` with a legend label."""

    label: str
    x: np.ndarray
    y: np.ndarray
    color: str = PALETTE[0]
    dash: str = "solid"
    width: float = 1.2
    alpha: float = 0.9
    breaks: np.ndarray | None = None   #: indices starting a new gap-free segment


@dataclass
class Panel:
    """One time-series panel of :func:`time_panels`.

    ``bands`` are shaded ``(x0, x1, label)`` spans (e.g. the steady-hover window),
    ``hlines`` horizontal and ``vlines`` vertical ``(value, label)`` references.
    """

    title: str
    ylabel: str
    lines: list[Line] = field(default_factory=list)
    bands: list[tuple[float, float, str]] = field(default_factory=list)
    hlines: list[tuple[float, str]] = field(default_factory=list)
    vlines: list[tuple[float, str]] = field(default_factory=list)


def _plain(text: str):
    from bokeh.models import PlainText

    return PlainText(str(text))


def _figure(title: str, xlabel: str, ylabel: str, *, height: int, x_range=None,
            y_axis_type: str = "linear", x_axis_type: str = "linear"):
    from bokeh.models import Title
    from bokeh.plotting import figure

    kw = {} if x_range is None else {"x_range": x_range}
    p = figure(height=height, sizing_mode="stretch_width", tools=TOOLS,
               active_drag="pan", active_scroll="xwheel_zoom", toolbar_location="right",
               y_axis_type=y_axis_type, x_axis_type=x_axis_type,
               output_backend="canvas", **kw)
    p.width = WIDTH_PX
    p.title = Title(text=str(title), align="left", text_font_size="12px")
    p.xaxis.axis_label = _plain(xlabel)
    p.yaxis.axis_label = _plain(ylabel)
    p.axis.axis_label_text_font_size = "11px"
    p.axis.major_label_text_font_size = "10px"
    p.grid.grid_line_color = "#dfe3e8"
    p.outline_line_color = None
    p.min_border_left = 70
    return p


def _legend(p, outside: bool = False) -> None:
    """Hide-on-click legend, small; ``outside`` puts it in one row above the plot area (a
    legend beside it would give linked panels different widths)."""
    if p.legend:
        legend = p.legend[0]
        legend.click_policy = "hide"
        legend.label_text_font_size = "10px"
        legend.background_fill_alpha = 0.7
        legend.spacing = 0
        legend.padding = 4
        legend.label_height = 12
        legend.glyph_height = 12
        legend.location = "top_left"
        if outside:
            legend.orientation = "horizontal"
            legend.location = "top_right"
            legend.margin = 0
            legend.spacing = 12
            p.add_layout(legend, "above")


def _hover(p, renderers, x_name: str, x_fmt: str, y_fmt: str = "{0.[0000]}", mode="vline"):
    from bokeh.models import HoverTool

    p.add_tools(HoverTool(renderers=renderers, mode=mode, line_policy="nearest",
                          tooltips=[("", "$name"), (x_name, f"$x{x_fmt}"),
                                    ("value", f"$y{y_fmt}")]))


def time_panels(panels: Sequence[Panel], *, xlabel: str = "time [s]",
                buckets: int = BUCKETS, height: int = 210,
                initial: tuple[float, float] | None = None):
    """Time-series panels stacked on one linked time axis (pan/zoom one, all follow).

    Parameters
    ----------
    panels : the panels, top to bottom
    xlabel : label of the shared time axis
    buckets : min/max buckets per line (:func:`spinid.report.decimate.minmax`; ``<= 0``
        draws every sample)
    height : height of each panel [px]
    initial : time span shown first (e.g. a close-up); reset and zoom-out reach the rest

    Returns
    -------
    (layout, note) : the Bokeh column and a sentence stating the decimation (empty when
        nothing was decimated)
    """
    from bokeh.layouts import column
    from bokeh.models import BoxAnnotation, ColumnDataSource, Range1d, Span

    xs = [ln.x for pn in panels for ln in pn.lines if np.size(ln.x)]
    lo = min(float(np.nanmin(x)) for x in xs) if xs else 0.0
    hi = max(float(np.nanmax(x)) for x in xs) if xs else 1.0
    hi = hi if hi > lo else lo + 1.0
    start, end = (lo, hi) if initial is None else initial
    x_range = Range1d(start, end, bounds=(lo, hi), reset_start=lo, reset_end=hi)
    figs, n_full, n_drawn, longest = [], 0, 0, 0
    for pn in panels:
        p = _figure(pn.title, xlabel, pn.ylabel, height=height, x_range=x_range)
        for x0, x1, label in pn.bands:
            p.add_layout(BoxAnnotation(left=x0, right=x1, fill_color=PALETTE[5],
                                       fill_alpha=0.15, line_alpha=0))
            p.title.text += f"  (shaded: {label})"
        for y0, _label in pn.hlines:
            p.add_layout(Span(location=y0, dimension="width", line_color="#888888",
                              line_width=1))
        for x0, label in pn.vlines:
            p.add_layout(Span(location=x0, dimension="height", line_color="#555555",
                              line_width=1, line_dash="dotted"))
            p.title.text += f"  (dotted: {label})"
        rends = []
        for ln in pn.lines:
            x, y = np.asarray(ln.x, dtype=float), np.asarray(ln.y, dtype=float)
            xd, yd = minmax(x, y, buckets, ln.breaks)
            n_full += y.size
            n_drawn += yd.size
            longest = max(longest, y.size)
            src = ColumnDataSource({"x": xd, "y": yd.astype(np.float32)})
            rends.append(p.line("x", "y", source=src, color=ln.color, line_dash=ln.dash,
                                line_width=ln.width, alpha=ln.alpha, legend_label=ln.label,
                                name=ln.label))
        _hover(p, rends, "t", "{0.000}")
        _legend(p, outside=True)
        p.xaxis.axis_label = None
        figs.append(p)
    if figs:
        figs[-1].xaxis.axis_label = _plain(xlabel)
    note = ""
    if n_drawn < n_full:
        note = (f"Drawn decimated: the minimum and maximum of each of {buckets} buckets per "
                f"line ({n_drawn:,} of {n_full:,} samples; every peak and trough kept at its "
                "time and value); the full-rate samples are in the log.")
    return column(*figs, sizing_mode="stretch_width"), note


def spectra_grid(spectra, signals: Sequence[str] | None = None, height: int = 230):
    """The PSDs of a :class:`spinid.validate.spectra.FlightSpectra`, log-log, one panel per
    signal and frame (world left, body right), with the markers as vertical lines.

    All panels share the frequency axis (zoom one, all follow); hover reads frequency and
    PSD; the legend hides an axis on click.
    """
    from bokeh.layouts import gridplot
    from bokeh.models import ColumnDataSource, Label, Range1d, Span

    from spinid.validate.spectra import psd_unit

    chosen = [s for s in spectra.spectra if signals is None or s.signal in signals]
    f_lo = spectra.resolution_hz
    f_hi = spectra.fs_hz / 2
    x_range = Range1d(f_lo, f_hi, bounds=(f_lo, f_hi))
    marker_style = {"spin": ("#111111", "solid"), "2x spin": ("#111111", "dashed"),
                    "3x spin": ("#111111", "dotted")}
    rows, row = [], []
    for spec in chosen:
        p = _figure(f"{spec.signal.replace('_', ' ')} ({spec.frame})", "frequency [Hz]",
                    f"PSD [{psd_unit(spec.unit)}]", height=height, x_range=x_range,
                    y_axis_type="log", x_axis_type="log")
        keep = spec.f_hz > 0
        data = {"f": spec.f_hz[keep].astype(np.float32)}
        rends = []
        for j in range(len(spec.axes)):
            data[f"a{j}"] = np.maximum(spec.psd[keep, j], np.finfo(np.float32).tiny).astype(
                np.float32)
        src = ColumnDataSource(data)
        for j, axis in enumerate(spec.axes):
            rends.append(p.line("f", f"a{j}", source=src, color=PALETTE[j % len(PALETTE)],
                                line_width=1.1, legend_label=axis, name=axis))
        for m in spectra.markers:
            color, dash = marker_style.get(m.label, (PALETTE[4], "dashdot"))
            p.add_layout(Span(location=m.f_hz, dimension="height", line_color=color,
                              line_dash=dash, line_width=1, line_alpha=0.7))
            if m.label == "spin" or m.label.startswith("rotor 1"):
                p.add_layout(Label(x=m.f_hz, y=5, y_units="screen", text=m.label,
                                   text_font_size="9px", x_offset=3))
        _hover(p, rends, "f [Hz]", "{0.000}", "{0.000e}")
        _legend(p)
        p.legend.location = "bottom_left"
        row.append(p)
        if spec.frame != "world":
            rows.append(row)
            row = []
    if row:
        rows.append(row)
    width = max(len(r) for r in rows) if rows else 1
    rows = [r + [None] * (width - len(r)) for r in rows]
    return gridplot(rows, sizing_mode="stretch_width", merge_tools=True,
                    toolbar_location="right")


def scatter_labelled(x, y, labels: Sequence[str], *, xlabel: str, ylabel: str, title: str,
                     extra: Mapping[str, Sequence[float]] | None = None,
                     selected: str | None = None, height: int = 380):
    """Labelled points (one per configuration, e.g. per alpha) joined in x order; hover
    shows the label, x, y and every ``extra`` column of that point."""
    from bokeh.models import ColumnDataSource, HoverTool, LabelSet

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    p = _figure(title, xlabel, ylabel, height=height)
    p.x_range.range_padding = p.y_range.range_padding = 0.2     # room for markers and labels
    order = np.argsort(x)
    p.line(x[order], y[order], color="#9aa5b1", line_width=1)
    data = {"x": x, "y": y, "label": [str(s) for s in labels],
            "color": [PALETTE[1] if s == selected else PALETTE[0] for s in labels],
            "size": [16 if s == selected else 9 for s in labels]}
    cols = {k: f"c{i}" for i, k in enumerate(extra or {})}
    for k, c in cols.items():
        data[c] = np.asarray(extra[k], dtype=float)
    src = ColumnDataSource(data)
    pts = p.scatter("x", "y", source=src, size="size", color="color", line_color="#111111")
    p.add_layout(LabelSet(x="x", y="y", text="label", source=src, x_offset=7, y_offset=5,
                          text_font_size="10px"))
    p.add_tools(HoverTool(renderers=[pts], tooltips=[
        ("", "@label"), (xlabel, "@x{0.000}"), (ylabel, "@y{0.000}"),
        *((k, f"@{c}{{0.000}}") for k, c in cols.items())]))
    return p


def lines_over(x, series: Mapping[str, np.ndarray], *, xlabel: str, ylabel: str, title: str,
               height: int = 320):
    """Several series over a common x (e.g. e_RMSE per speed against alpha) with point
    markers; hover shows series, x and y."""
    from bokeh.models import ColumnDataSource

    x = np.asarray(x, dtype=float)
    p = _figure(title, xlabel, ylabel, height=height)
    p.x_range.range_padding = p.y_range.range_padding = 0.1
    rends = []
    for i, (label, y) in enumerate(series.items()):
        src = ColumnDataSource({"x": x, "y": np.asarray(y, dtype=float)})
        color = PALETTE[i % len(PALETTE)]
        p.line("x", "y", source=src, color=color, line_width=1.4, legend_label=label)
        rends.append(p.scatter("x", "y", source=src, color=color, size=7,
                               legend_label=label, name=label))
    _hover(p, rends, xlabel, "{0.000}", "{0.0000}", mode="mouse")
    _legend(p)
    return p


def top_view(ref_xy: np.ndarray | None, paths: Mapping[str, np.ndarray], *, title: str,
             height: int = 420):
    """Flown x-y paths (world frame, equal axes) over the dashed reference; hover reads x, y.

    A path longer than ``4 * BUCKETS`` points is drawn at that many evenly spaced samples (a
    path is smooth at the simulator's rates; min/max per bucket has no meaning in 2-D)."""
    p = _figure(title, "x [m]", "y [m]", height=height)
    p.match_aspect = True
    rends = []
    if ref_xy is not None:
        xd, yd = ref_xy[:, 0], ref_xy[:, 1]
        rends.append(p.line(xd, yd, color=MEASURED_COLOR, line_dash="dashed", line_width=1.3,
                            legend_label="reference", name="reference"))
    for i, (label, xy) in enumerate(paths.items()):
        xy = np.asarray(xy, dtype=float)
        keep = np.unique(np.linspace(0, len(xy) - 1, min(len(xy), 4 * BUCKETS)).astype(int))
        rends.append(p.line(xy[keep, 0], xy[keep, 1], color=PALETTE[i % len(PALETTE)],
                            line_width=1.2, legend_label=label, name=str(label)))
    _hover(p, rends, "x", "{0.000}", mode="mouse")
    _legend(p)
    return p


def spin_panel(t, omega_z, window: tuple[float, float], mean: float, std: float) -> Panel:
    """The spin-rate panel: ``Omega_z(t)`` [rad/s] with the steady window shaded and its mean
    ``Omega_z_bar`` (paper Sec. VI-B; ``T_s = 2 pi / |Omega_z_bar|`` in the title)."""
    period = 2 * np.pi / abs(mean) if mean else float("inf")
    return Panel(f"Omega_z = {mean:.3f} ± {std:.2g} rad/s, T_s = {period:.3f} s",
                 "Omega_z [rad/s]", [Line("Omega_z", np.asarray(t), np.asarray(omega_z))],
                 bands=[(float(window[0]), float(window[1]), "steady window")],
                 hlines=[(mean, "window mean")])
