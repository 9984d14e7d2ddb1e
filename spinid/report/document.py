"""The :class:`Report`: collect a summary, inputs, sections, tables and figures; write HTML.

A report is one self-contained HTML file (inline CSS, figures embedded as ``data:`` URIs,
no external URLs) written atomically. The summary is always rendered first, then the
inputs with their hashes, then the sections in the order they were added, then the
provenance (spinid version, command line, UTC date, seeds, Python and package versions).
"""

from __future__ import annotations

import base64
import io
import os
import re
import shlex
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from spinid.atomic import atomic_write_bytes
from spinid.report import markup
from spinid.report.provenance import InputFile, Provenance, human_size
from spinid.report.template import render_page

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

_RESERVED_IDS = frozenset({"summary", "inputs", "provenance"})


@dataclass
class _Section:
    id: str
    title: str | None
    blocks: list[dict] = field(default_factory=list)


class Report:
    """An HTML report under construction.

    Parameters
    ----------
    title : str
        Page title and heading.
    command : list of str, optional
        Command line that produced the report; defaults to ``sys.argv``.
    seeds : dict, optional
        Random seeds used (name → value), recorded in the provenance.

    Examples
    --------
    >>> rep = Report("Fit of prototype II", seeds={"bootstrap": 7})
    >>> rep.summary("Fitted drag and residual terms.", {"samples": "12 034"})
    >>> rep.section("Coefficients")
    >>> rep.table(coeff_df, caption="Eq. (9) and (8) coefficients")   # doctest: +SKIP
    >>> rep.write("fit.html")                                           # doctest: +SKIP
    """

    def __init__(self, title: str, command: list[str] | None = None,
                 seeds: dict | None = None) -> None:
        self.title = str(title)
        self.provenance = Provenance.collect(command=command, seeds=seeds)
        self._summary_text: list[str] = []
        self._summary_items: dict[str, str] = {}
        self._summary_called = False
        self._inputs: list[InputFile] = []
        self._sections: list[_Section] = []
        self._ids: set[str] = set(_RESERVED_IDS)

    # ------------------------------------------------------------------ content
    def summary(self, text: str | None = None, items: dict[str, str] | None = None) -> None:
        """Set the summary shown first: a short text and headline items as cards.

        Repeated calls append text and add/replace items.

        Parameters
        ----------
        text : str, optional
            Plain text or the Markdown subset of :mod:`spinid.report.markup`.
        items : dict of str to str, optional
            Headline label → value (e.g. ``{"e_RMSE at 5 m/s": "0.151 m"}``), in order.
        """
        self._summary_called = True
        if text:
            self._summary_text.append(str(text))
        for key, value in (items or {}).items():
            self._summary_items[str(key)] = str(value)

    def inputs(self, paths: Sequence[str | os.PathLike]) -> None:
        """Record input files (or directories such as rosbag2 folders) with size and SHA-256.

        Raises
        ------
        spinid.errors.SpinidError
            If a path does not exist.
        """
        self._inputs.extend(InputFile.of(p) for p in paths)

    def section(self, title: str, text: str | None = None) -> None:
        """Start a new section; later tables, figures and text go into it."""
        self._sections.append(_Section(self._unique_id(title), str(title)))
        if text:
            self.text(text)

    def text(self, markdown_or_plain: str) -> None:
        """Add a paragraph (plain text or the Markdown subset) to the current section."""
        self._current().blocks.append({"kind": "text",
                                       "html": markup.render(str(markdown_or_plain))})

    def table(self, df: pd.DataFrame, caption: str = "", float_fmt: str | dict = "{:.4g}",
              highlight_min: list[str] | None = None, highlight_max: list[str] | None = None,
              highlight_rows: Sequence[Any] | None = None) -> None:
        """Add a table rendered from a DataFrame.

        Parameters
        ----------
        df : pandas.DataFrame
            The table. A non-default index is shown as the first column (its name as the
            header); MultiIndex columns are joined with ``" / "``.
        caption : str
            Shown above the table.
        float_fmt : str or dict
            ``str.format`` pattern for float cells, or a column → pattern dict (columns not
            in the dict use ``"{:.4g}"``). NaN renders as an em dash.
        highlight_min, highlight_max : list of str, optional
            Columns whose smallest (largest) finite value is highlighted as the best.
        highlight_rows : sequence, optional
            Index labels of rows to mark as selected (e.g. the chosen configuration).

        Raises
        ------
        ValueError
            If a highlighted column or row does not exist.
        """
        self._current().blocks.append(
            _table_block(df, caption, float_fmt, highlight_min or [], highlight_max or [],
                         list(highlight_rows or [])))

    def figure(self, fig: Figure, caption: str = "", alt: str = "", fmt: str = "png",
               dpi: int = 144) -> None:
        """Embed a Matplotlib figure (as a base64 PNG or SVG ``data:`` URI) and close it.

        Parameters
        ----------
        fig : matplotlib.figure.Figure
            The figure; it is closed after rendering.
        caption : str
            Shown under the figure.
        alt : str
            Alternative text; defaults to the caption.
        fmt : {"png", "svg"}
            Image format. PNG is rendered at ``dpi`` and displayed at 100 px per inch.
        dpi : int
            PNG resolution (144 gives sharp images on high-density screens).
        """
        self._current().blocks.append(_image_block(fig, caption, alt, fmt, dpi))

    def interactive(self, model, caption: str = "", fallback: Figure | None = None,
                    fallback_dpi: int = 110) -> None:
        """Embed an interactive Bokeh figure or layout (:mod:`spinid.report.interactive`).

        The page then carries BokehJS inline (once, however many figures) and the figure's
        data as binary arrays: still one offline file.

        Parameters
        ----------
        model : bokeh.model.Model
            A figure or layout; it must not be shown in another document.
        caption : str
            Shown under the figure.
        fallback : matplotlib.figure.Figure, optional
            Static version printed instead of the interactive one (hidden on screen).
        fallback_dpi : int
            Resolution of the fallback PNG.
        """
        self._current().blocks.append({
            "kind": "bokeh", "model": model, "caption": caption,
            "fallback": None if fallback is None else
            _image_block(fallback, caption, "", "png", fallback_dpi)})

    # ------------------------------------------------------------------ output
    def render(self) -> str:
        """The complete HTML document as a string.

        Raises
        ------
        ValueError
            If :meth:`summary` was never called (a report must say what it found first).
        """
        if not self._summary_called:
            raise ValueError(f"report {self.title!r}: call Report.summary() before writing")
        toc = [{"id": "summary", "title": "Summary"}]
        if self._inputs:
            toc.append({"id": "inputs", "title": "Inputs"})
        toc += [{"id": s.id, "title": s.title} for s in self._sections if s.title]
        toc.append({"id": "provenance", "title": "Provenance"})
        inputs = [{"path": f.path, "kind": f.kind, "size": human_size(f.size_bytes),
                   "sha256": f.sha256} for f in self._inputs]
        bokeh_js, bokeh_script = _embed_bokeh(
            [b for s in self._sections for b in s.blocks if b["kind"] == "bokeh"])
        return render_page(bokeh_js=bokeh_js, bokeh_script=bokeh_script,
            title=self.title, prov=self.provenance, command=shlex.join(self.provenance.command),
            toc=toc, summary_html=markup.render("\n\n".join(self._summary_text)),
            summary_items=list(self._summary_items.items()), inputs=inputs,
            sections=self._sections)

    def write(self, path: str | os.PathLike) -> Path:
        """Write the report to ``path`` atomically (temp file + ``os.replace``).

        Nothing is left at ``path`` (and a previous file there is untouched) if rendering
        or writing fails. Parent directories are created.

        Returns
        -------
        pathlib.Path
            The written file.
        """
        html = self.render().encode("utf-8")
        dest = Path(path)
        dest.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write_bytes(dest, html)

    # ------------------------------------------------------------------ helpers
    def _current(self) -> _Section:
        if not self._sections:
            self._sections.append(_Section(self._unique_id("results"), None))
        return self._sections[-1]

    def _unique_id(self, title: str) -> str:
        base = re.sub(r"[^a-z0-9]+", "-", str(title).lower()).strip("-") or "section"
        candidate, n = base, 1
        while candidate in self._ids:
            n += 1
            candidate = f"{base}-{n}"
        self._ids.add(candidate)
        return candidate


def _image_block(fig: Figure, caption: str, alt: str, fmt: str, dpi: int) -> dict:
    """Render ``fig`` to a PNG or SVG ``data:`` block and close it."""
    if fmt not in ("png", "svg"):
        raise ValueError(f"figure format must be 'png' or 'svg', not {fmt!r}")
    width_in, height_in = fig.get_size_inches()
    buf = io.BytesIO()
    try:
        if fmt == "png":
            fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None},
                        facecolor="white")
        else:
            import matplotlib

            with matplotlib.rc_context({"svg.hashsalt": "spinid", "svg.fonttype": "path"}):
                fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None},
                            facecolor="white")
    finally:
        _close(fig)
    return {"kind": "figure", "mime": "image/png" if fmt == "png" else "image/svg+xml",
            "data": base64.b64encode(buf.getvalue()).decode("ascii"),
            "width": int(round(width_in * 100)), "height": int(round(height_in * 100)),
            "alt": alt or caption or "figure", "caption": caption}


def _embed_bokeh(blocks: list[dict]) -> tuple[str, str]:
    """BokehJS (inline) and the one script rendering every interactive block into its
    ``div`` (set on each block); empty strings when there is none."""
    if not blocks:
        return "", ""
    from bokeh.embed import components
    from bokeh.resources import Resources
    from markupsafe import Markup

    script, divs = components([b["model"] for b in blocks])
    for b, div in zip(blocks, divs, strict=True):
        b["div"] = Markup(div)
    js = Resources(mode="inline", components=["bokeh"]).render_js()
    return Markup(js), Markup(script)


def _close(fig: Figure) -> None:
    """Close ``fig`` in pyplot's registry if pyplot is in use (never imports pyplot)."""
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:
        pyplot.close(fig)


def _fmt_cell(value: Any, pattern: str) -> tuple[str, bool]:
    """Format one cell; returns (text, is_numeric)."""
    if value is None:
        return "—", False
    if isinstance(value, bool | np.bool_):
        return ("yes" if value else "no"), False
    if isinstance(value, int | np.integer):
        return str(int(value)), True
    if isinstance(value, float | np.floating):
        if not np.isfinite(value):
            return ("—" if np.isnan(value) else str(float(value))), True
        return pattern.format(float(value)), True
    return str(value), False


def _label(key: Any) -> str:
    return " / ".join(str(k) for k in key) if isinstance(key, tuple) else str(key)


def _extreme_rows(df: pd.DataFrame, columns: list[str], pick) -> dict[Any, set[int]]:
    marks: dict[Any, set[int]] = {}
    for col in columns:
        if col not in df.columns:
            raise ValueError(f"table has no column {col!r} to highlight "
                             f"(columns: {', '.join(map(_label, df.columns))})")
        values = np.array([v if isinstance(v, int | float | np.number) and
                           not isinstance(v, bool | np.bool_) else np.nan
                           for v in df[col]], dtype=float)
        finite = np.isfinite(values)
        if finite.any():
            best = pick(values[finite])
            marks[col] = set(np.flatnonzero(finite & (values == best)).tolist())
    return marks


def _table_block(df: pd.DataFrame, caption: str, float_fmt: str | dict,
                 highlight_min: list[str], highlight_max: list[str],
                 highlight_rows: list[Any]) -> dict:
    import pandas as pd

    show_index = not (isinstance(df.index, pd.RangeIndex) and df.index.name is None)
    for label in highlight_rows:
        if label not in df.index:
            raise ValueError(f"table has no row {label!r} to mark as selected")
    best = _extreme_rows(df, highlight_min, np.min)
    for col, rows in _extreme_rows(df, highlight_max, np.max).items():
        best.setdefault(col, set()).update(rows)

    def pattern(col: Any) -> str:
        if isinstance(float_fmt, dict):
            return float_fmt.get(col, "{:.4g}")
        return float_fmt

    header = [{"text": _label(df.index.name or "") if show_index else "", "num": False}]
    header = header if show_index else []
    numeric_cols = {col: pd.api.types.is_numeric_dtype(df[col]) and
                    not pd.api.types.is_bool_dtype(df[col]) for col in df.columns}
    header += [{"text": _label(col), "num": numeric_cols[col]} for col in df.columns]
    rows = []
    for i, (idx, row) in enumerate(zip(df.index, df.itertuples(index=False), strict=True)):
        cells = [{"head": True, "text": _label(idx)}] if show_index else []
        for col, value in zip(df.columns, row, strict=True):
            text, is_num = _fmt_cell(value, pattern(col))
            classes = []
            if is_num or numeric_cols[col]:
                classes.append("num")
            if i in best.get(col, ()):
                classes.append("best")
            cells.append({"head": False, "text": text, "cls": " ".join(classes)})
        rows.append({"cells": cells, "selected": idx in highlight_rows})
    return {"kind": "table", "caption": caption, "header": header, "rows": rows}
