"""Flight views: canonical-table signals of one or several logs on one linked time axis.

``spinid plot LOG... --signal NAME...`` (:func:`plot_report`) and the per-log flight view of
``spinid metrics --report`` (:func:`flight_panels` with :data:`FLIGHT_VIEW`) draw through
here. A signal NAME is a canonical column (``omega_b_z_radps``), a canonical signal
(:data:`spinid.logs.canonical.SIGNALS`: ``angular_rate``, ``rotor_speed``, ...), an alias of one
(:data:`ALIASES`: ``gyro``, ``accel``, ``rotors``, ...), a derivative computed on ingest
(``acceleration``, ``omega_dot``, ``rotor_accel``) or a derived group
(``position_error`` = ``p - p_ref``, ``indi_correction`` = ``u_INDI - u_NMPC`` per rotor).
Each group is one panel; several logs are overlaid (one dash per log), each on its own
``t_s`` (seconds since its start).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from spinid.errors import SpinidError
from spinid.logs import schema as S
from spinid.logs.canonical import SIGNALS
from spinid.report.style import PALETTE

#: short names users type for canonical signals
ALIASES = {"gyro": "angular_rate", "omega": "angular_rate", "accel": "specific_force",
           "accelerometer": "specific_force", "imu": "specific_force", "rotors": "rotor_speed",
           "attitude": "quaternion", "reference": "ref_position", "thrust": "thrust_cmd"}
#: groups of columns computed on ingest (:mod:`spinid.logs.derivatives`)
DERIVED_COLUMNS: dict[str, Callable[[int], list[str]]] = {
    "acceleration": lambda _n: list(S.ACCELERATION),
    "omega_dot": lambda _n: list(S.ANGULAR_ACCELERATION),
    "rotor_accel": S.rotor_accel,
}
#: groups computed here from other columns: name -> (unit, function(table, n_rotors) ->
#: (rows, k) values, axis labels or None for one per rotor)
COMPUTED = {
    "position_error": ("m", lambda t, n: t[S.POSITION].to_numpy() -
                       t[S.REFERENCE_POSITION].to_numpy(), ("x", "y", "z")),
    "indi_correction": ("N", lambda t, n: t[S.thrust_command(n)].to_numpy() -
                        t[S.nmpc_command(n)].to_numpy(), None),
}
#: the flight view of ``spinid metrics --report``
FLIGHT_VIEW = ("position", "position_error", "velocity", "gyro", "accel", "rotors",
               "thrust_cmd", "indi_correction")
_UNITS = {"m": "m", "mps": "m/s", "mps2": "m/s^2", "radps": "rad/s", "radps2": "rad/s^2",
          "n": "N", "v": "V", "norm": "1", "us": "us", "s": "s"}


def unit_of(column: str) -> str:
    """Unit of a canonical column from its suffix (``pos_w_x_m`` -> ``m``)."""
    return _UNITS.get(column.rsplit("_", 1)[-1], "") if "_" in column else ""


def _group_columns(name: str, columns: set[str], n_rotors: int) -> list[str] | None:
    name = ALIASES.get(name, name)
    if name in SIGNALS:
        return [c for c in SIGNALS[name].columns(n_rotors) if c in columns]
    if name in DERIVED_COLUMNS:
        return [c for c in DERIVED_COLUMNS[name](n_rotors) if c in columns]
    return None


def known_names(columns: set[str]) -> list[str]:
    """Every name :func:`resolve_signals` accepts for tables with these columns."""
    return sorted(set(SIGNALS) | set(ALIASES) | set(DERIVED_COLUMNS) | set(COMPUTED)
                  | (columns - {S.TIME, S.SEGMENT}))


def present(names: Sequence[str], columns: set[str]) -> list[str]:
    """The names of ``names`` that the logs' columns provide (a default view's subset)."""
    return [n for n in names if _provided(n, columns)]


def _provided(name: str, columns: set[str]) -> bool:
    if name in COMPUTED:
        need = {"position_error": S.POSITION + S.REFERENCE_POSITION,
                "indi_correction": ["thrust_cmd_1_n", "nmpc_cmd_1_n"]}[name]
        return set(need) <= columns
    return name in columns - {S.TIME, S.SEGMENT} or bool(
        _group_columns(name, columns, _rotors(columns)))


def resolve_signals(names: Sequence[str], columns: set[str]) -> list[str]:
    """Check every name against the columns of the logs (module docstring).

    Raises
    ------
    spinid.errors.SpinidError
        One line naming the unknown or absent signal(s) and the nearest known names.
    """
    bad = [name for name in names if not _provided(name, columns)]
    if bad:
        known = known_names(columns)
        parts = []
        for name in bad:
            near = difflib.get_close_matches(name, known, n=5, cutoff=0.55)
            parts.append(f"{name!r}" + (f" (did you mean {', '.join(near)}?)" if near else ""))
        groups = [n for n in known if n in SIGNALS or n in ALIASES or n in DERIVED_COLUMNS
                  or n in COMPUTED]
        raise SpinidError(f"--signal: unknown or absent in these logs: {'; '.join(parts)} "
                          f"(groups: {', '.join(groups)}; or a column name)")
    return list(names)


def _rotors(columns: set[str]) -> int:
    return max(S.count_rotors(columns, p) for p in
               ("rotor_speed_", "thrust_cmd_", "nmpc_cmd_", "motor_cmd_", "motor_pwm_"))


def _values(table: pd.DataFrame, name: str) -> tuple[list[str], np.ndarray, str] | None:
    """(axis labels, (n, k) values, unit) of ``name`` in ``table``; None if absent."""
    cols = set(table.columns)
    n = _rotors(cols)
    if name in COMPUTED:
        unit, fn, axes = COMPUTED[name]
        try:
            values = fn(table, n)
        except KeyError:
            return None
        labels = list(axes) if axes else [f"rotor {i}" for i in range(1, values.shape[1] + 1)]
        return labels, values, unit
    group = [name] if name in cols else _group_columns(name, cols, n)
    if not group:
        return None
    return group, table[group].to_numpy(dtype=float), unit_of(group[0])


def _short(column: str) -> str:
    """``omega_b_z_radps`` -> ``z``; ``rotor_speed_2_radps`` -> ``2``; else the column."""
    parts = column.split("_")
    return parts[-2] if len(parts) >= 3 and len(parts[-2]) <= 2 else column


def flight_panels(tables: Mapping[str, pd.DataFrame], names: Sequence[str]):
    """One :class:`~spinid.report.interactive.Panel` per signal name, every log overlaid.

    Parameters
    ----------
    tables : log label -> canonical flight table
    names : signal names (module docstring), already checked by :func:`resolve_signals`
    """
    from spinid.report.interactive import DASHES, Line, Panel

    panels = []
    many = len(tables) > 1
    names_only = {label: Path(label).name for label in tables}
    if len(set(names_only.values())) < len(names_only):
        names_only = {label: label for label in tables}
    for name in names:
        lines, unit = [], ""
        for k, (label, tab) in enumerate(tables.items()):
            got = _values(tab, name)
            if got is None:
                continue
            cols, values, unit = got
            t = tab[S.TIME].to_numpy(dtype=float)
            breaks = segment_starts(tab)
            for j, col in enumerate(cols):
                axis = _short(col) if len(cols) > 1 else ""
                text = ": ".join(x for x in (names_only[label] if many else "", axis) if x)
                lines.append(Line(text or col, t, values[:, j],
                                  color=PALETTE[j % len(PALETTE)],
                                  dash=DASHES[k % len(DASHES)], breaks=breaks))
        if lines:
            panels.append(Panel(name, f"{name} [{unit}]" if unit else name, lines))
    return panels


def segment_starts(table: pd.DataFrame) -> np.ndarray:
    """Row indices where a new gap-free segment starts (lines break there)."""
    if S.SEGMENT not in table.columns:
        return np.empty(0, dtype=np.int64)
    return np.flatnonzero(np.diff(table[S.SEGMENT].to_numpy()) != 0) + 1


def plot_report(tables: Mapping[str, pd.DataFrame], paths: Sequence, names: Sequence[str],
                buckets: int, command: list[str] | None = None):
    """The :class:`spinid.report.Report` of ``spinid plot``: one linked-time figure."""
    from spinid.report import Report
    from spinid.report.interactive import time_panels

    rep = Report(f"spinid plot: {', '.join(names)}", command=command)
    spans = {label: (float(t[S.TIME].iloc[0]), float(t[S.TIME].iloc[-1]), len(t))
             for label, t in tables.items()}
    rep.summary(f"{len(names)} signal group(s) of {len(tables)} log(s) on one time axis "
                "(seconds since each log's start).",
                {label: f"{n:,} rows, {t1 - t0:.1f} s" for label, (t0, t1, n) in spans.items()})
    rep.inputs(paths)
    layout, note = time_panels(flight_panels(tables, names), buckets=buckets)
    rep.interactive(layout, caption=note or "Every sample drawn.")
    return rep
