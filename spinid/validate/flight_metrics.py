"""Table II's quantities from flight logs, real or simulated (``spinid metrics``).

Every quantity is computed from what a log holds, with the same functions the simulator
uses for its own metrics (:mod:`spinid.sim.metrics`, :func:`spinid.identify.spin.
estimate_spin_rate`), so a simulated log gives the simulator's numbers:

* a **tracking log** (its reference moves faster than :data:`HOVER_SPEED_MPS`) gives, over
  its metric window, ``e_RMSE`` against the logged reference (a ``ref_position`` profile
  signal) or a reference trajectory file, ``Delta f_RMS`` from the logged NMPC and INDI
  thrust commands and ``U95`` from the rotor thrusts ``k_t varpi^2`` and ``u_max``. It is
  labelled by its nominal reference speed (:func:`nominal_speed`): the speed given for the
  log (``--speed LOG=V``), else, when the logged reference lies on one of the closed paths of
  :mod:`spinid.sim.trajectories` (lemniscate, gates), the speed its phase rate gives (a short
  log never reaches the peak: the bundled 2 and 3 m/s lemniscates peak at 1.84 and 2.30
  m/s), else the reference's peak speed; the label is then snapped to the nearest of the
  table's speeds (:func:`table_speeds_of`: the paper's, plus those of an ``--append``
  target) within :data:`SPEED_SNAP_REL` (10 %) of it, otherwise rounded to
  :data:`SPEED_RESOLUTION_MPS` with a note. The metric window starts, by default, after
  the reference's speed ramp: ``max(2 s, v x 1 s/(m/s))`` after the reference starts moving
  (``v`` the nominal speed), the timing law of :mod:`spinid.sim.trajectories` (override
  with ``metric_start_s``);
* a **hover log** gives ``Omega_z_bar +- sigma`` and ``T_s = 2 pi / |Omega_z_bar|`` on the
  steadiest 12 s steady-hover window (paper Sec. VI-B), or on an explicit window ``t0:t1``.

:func:`prototype_row` aggregates a prototype's logs into one row of the measured table in the
layout of ``spinid/data/reference/prototype_selection_paper.csv`` (several logs at one speed:
their mean; several hovers: pooled as the sweep pools seeds), so a designer's own prototypes
replace the paper's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from spinid.config import SPIN_WINDOW_S
from spinid.errors import IdentificationError, LogError, SpinidError
from spinid.identify.spin import estimate_spin_rate
from spinid.logs import schema
from spinid.model.airframe import Airframe
from spinid.model.allocation import normalized_residual_torque
from spinid.sim import metrics as met

#: a log whose reference never moves faster than this is a hover [m/s]
HOVER_SPEED_MPS = 0.2
#: a speed not near a table speed is rounded to this to label the speed columns [m/s]
SPEED_RESOLUTION_MPS = 0.1
#: a nominal speed within this fraction of one of the table's speeds is labelled with it
SPEED_SNAP_REL = 0.10

#: the reference "starts moving" when its speed first exceeds this [m/s]
MOTION_SPEED_MPS = 1e-3
#: columns of the measured table, in the paper reference file's order
TABLE_COLUMNS = ("task", "prototype", "alpha", "tau_n", "omega_z_mean_radps",
                 "omega_z_std_radps", "T_s_s")


@dataclass(frozen=True)
class LogMetrics:
    """The Table II quantities one log provides (``kind`` ``tracking`` or ``hover``)."""

    source: str
    kind: str
    speed_mps: float | None = None
    metric_window_s: tuple[float, float] | None = None
    values: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    #: how a tracking log's speed label was found (:func:`nominal_speed`, snapping)
    speed_source: str | None = None

    def as_dict(self) -> dict:
        """The log's entry of ``spinid metrics --json``."""
        return {"log": self.source, "kind": self.kind, "speed_mps": self.speed_mps,
                "speed_source": self.speed_source,
                "metric_window_s": None if self.metric_window_s is None
                else list(self.metric_window_s),
                **self.values, "notes": list(self.notes)}


def read_reference(path: str | Path) -> pd.DataFrame:
    """A reference trajectory file: CSV with ``t_s`` [s since the log start] and the world
    reference position ``ref_pos_w_{x,y,z}_m`` (or ``x, y, z``) [m, world z up]."""
    p = Path(path)
    try:
        df = pd.read_csv(p, comment="#")
    except (OSError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise LogError(f"{p}: cannot read reference trajectory ({exc})") from None
    for names in (schema.REFERENCE_POSITION, ["x", "y", "z"]):
        if set(names) <= set(df.columns):
            break
    else:
        raise LogError(f"{p}: reference trajectory needs columns t_s and "
                       f"{', '.join(schema.REFERENCE_POSITION)} (or x, y, z)")
    if schema.TIME not in df.columns:
        raise LogError(f"{p}: reference trajectory lacks column {schema.TIME}")
    for name in (schema.TIME, *names):
        text = pd.to_numeric(df[name], errors="coerce").isna() & df[name].notna()
        if text.any():
            row = int(np.flatnonzero(text.to_numpy())[0])
            raise LogError(f"{p}: column {name} row {row + 1}: {str(df[name].iloc[row])!r} is "
                           "not a number")
    t = df[schema.TIME].to_numpy(dtype=float)
    pos = df[names].to_numpy(dtype=float)
    if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise LogError(f"{p}: column {schema.TIME} must hold >= 2 finite, increasing times")
    if not np.all(np.isfinite(pos)):
        raise LogError(f"{p}: reference position has NaN or Inf")
    return pd.DataFrame({schema.TIME: t, **dict(zip(schema.REFERENCE_POSITION, pos.T,
                                                    strict=True))})


def with_reference(table: pd.DataFrame, reference: pd.DataFrame, source: str) -> pd.DataFrame:
    """``table`` with the reference position interpolated on its time base (the file's
    velocity from the position's gradient)."""
    t = table[schema.TIME].to_numpy()
    t_r = reference[schema.TIME].to_numpy()
    if t[0] < t_r[0] - 1e-6 or t[-1] > t_r[-1] + 1e-6:
        raise LogError(f"{source}: the reference trajectory spans {t_r[0]:g}-{t_r[-1]:g} s, "
                       f"the log {t[0]:g}-{t[-1]:g} s (times since the log start)")
    out = table.copy()
    for c, cv in zip(schema.REFERENCE_POSITION, schema.REFERENCE_VELOCITY, strict=True):
        p_ref = reference[c].to_numpy()
        out[c] = np.interp(t, t_r, p_ref)
        out[cv] = np.interp(t, t_r, np.gradient(p_ref, t_r))
    return out


def _reference_speed(table: pd.DataFrame) -> np.ndarray:
    """``|v_ref|`` [m/s] per row (logged velocity, else the position's gradient)."""
    if set(schema.REFERENCE_VELOCITY) <= set(table.columns):
        return np.linalg.norm(table[schema.REFERENCE_VELOCITY].to_numpy(), axis=1)
    t = table[schema.TIME].to_numpy()
    p = table[schema.REFERENCE_POSITION].to_numpy()
    return np.linalg.norm(np.gradient(p, t, axis=0), axis=1)


def ramp_end_s(t: np.ndarray, speed: np.ndarray, nominal_mps: float | None = None) -> float:
    """Default metric-window start: ``max(2, v)`` s after the reference starts moving, ``v``
    the nominal speed (default: the reference's peak speed)."""
    v = float(np.max(speed)) if nominal_mps is None else float(nominal_mps)
    start = float(t[np.argmax(speed > MOTION_SPEED_MPS)])
    return start + max(2.0, v)


def nominal_speed(table: pd.DataFrame, speed: np.ndarray) -> tuple[float, str]:
    """A tracking log's nominal reference speed [m/s] and how it was found (module
    docstring): on a closed path of :mod:`spinid.sim.trajectories`, the path speed of its
    phase rate over the samples after the speed ramp (the ramp's end re-estimated once from
    the first estimate); otherwise the reference's peak speed."""
    from spinid.sim.trajectories import nominal_path_speed

    t = table[schema.TIME].to_numpy()
    pos = table[schema.REFERENCE_POSITION].to_numpy()
    peak = float(np.max(speed))
    v, found = peak, None
    for _ in range(2):
        after = t >= ramp_end_s(t, speed, v)
        if not after.any():
            break
        found = nominal_path_speed(pos[after], speed[after])
        if found is None:
            break
        v = found[1]
    if found is None:
        return peak, "peak speed of the logged reference"
    return v, f"phase rate of the logged {found[0]} reference; the log peaks at {peak:.2f} m/s"


def speed_label(nominal_mps: float, how: str, speeds: Sequence[float]
                ) -> tuple[float, str, str | None]:
    """``(label [m/s], how, note)``: ``nominal_mps`` snapped to the nearest of ``speeds``
    within :data:`SPEED_SNAP_REL` of it, else rounded to :data:`SPEED_RESOLUTION_MPS` with
    a note saying it joins no column of the table."""
    near = [s for s in speeds if abs(nominal_mps - s) <= SPEED_SNAP_REL * s]
    if near:
        v = min(near, key=lambda s: abs(nominal_mps - s))
        return float(v), f"{how}: {nominal_mps:.3g} m/s -> table speed {v:g}", None
    v = round(round(nominal_mps / SPEED_RESOLUTION_MPS) * SPEED_RESOLUTION_MPS, 6)
    listed = ", ".join(f"{s:g}" for s in sorted(speeds))
    return v, f"{how}: {nominal_mps:.3g} m/s", (
        f"speed {nominal_mps:.3g} m/s is not within {SPEED_SNAP_REL:.0%} of the table's "
        f"speeds ({listed} m/s): labelled {v:g} m/s; give --speed LOG=V for its nominal speed")


def log_metrics(table: pd.DataFrame, airframe: Airframe, source: str, *,
                metric_start_s: float | None = None,
                spin_window_s: float = SPIN_WINDOW_S,
                speed_mps: float | None = None,
                table_speeds: Sequence[float] | None = None,
                window: tuple[float, float] | None = None) -> LogMetrics:
    """The Table II quantities of one canonical flight table (module docstring).

    Parameters
    ----------
    table : canonical flight table (:mod:`spinid.logs.schema`)
    airframe : supplies ``k_t`` and ``u_max`` for ``U95``
    source : log name used in messages
    metric_start_s : start of a tracking log's metric window [s since the log start]
        (``None``: after the reference's speed ramp, :func:`ramp_end_s`)
    spin_window_s : steady-hover window of a hover log [s]
    speed_mps : nominal reference speed of a tracking log [m/s] (``None``:
        :func:`nominal_speed`); snapped to ``table_speeds`` either way (:func:`speed_label`)
    table_speeds : the measured table's speeds [m/s] (``None``: the paper's,
        :func:`table_speeds_of`)
    window : explicit spin-rate window ``(t0, t1)`` [s] of a hover log (``None``: the
        steadiest ``spin_window_s`` window)
    """
    t = table[schema.TIME].to_numpy()
    has_ref = set(schema.REFERENCE_POSITION) <= set(table.columns)
    speed = _reference_speed(table) if has_ref else np.zeros_like(t)
    peak = float(np.max(speed)) if speed.size else 0.0
    if peak < HOVER_SPEED_MPS:
        if speed_mps is not None:
            raise SpinidError(f"--speed {source}={speed_mps:g}: the log is a hover (its "
                              f"reference never moves faster than {HOVER_SPEED_MPS:g} m/s)")
        return _hover(table, source, spin_window_s, has_ref, window)
    nominal, how = ((float(speed_mps), "--speed") if speed_mps is not None
                    else nominal_speed(table, speed))
    v, how, note = speed_label(nominal, how, table_speeds or table_speeds_of())
    start = (ramp_end_s(t, speed, nominal) if metric_start_s is None
             else float(metric_start_s))
    win = t >= start
    if not win.any():
        raise LogError(f"{source}: metric window starts at {start:g} s, after the log ends "
                       f"({t[-1]:g} s)")
    values = {"e_rmse_m": met.rms(met.position_error(table)[win])}
    notes = [] if note is None else [note]
    n_cmd = schema.count_rotors(table.columns, "thrust_cmd_")
    if n_cmd and set(schema.nmpc_command(n_cmd)) <= set(table.columns):
        values["df_rms_n"] = met.indi_correction_rms(table, win)
    else:
        notes.append("no logged NMPC and INDI thrust commands: Delta f_RMS not available")
    if schema.count_rotors(table.columns) and airframe.thrust_coefficient_n_s2 is not None:
        values["u95"] = met.thrust_utilisation_p95(
            table, win, k_t=float(airframe.thrust_coefficient_n_s2),
            u_max=airframe.thrust_max_n)
    else:
        notes.append("no rotor speeds or no k_t in the airframe: U95 not available")
    return LogMetrics(source, "tracking", v, (start, float(t[-1])), values, tuple(notes),
                      how)


def _hover(table: pd.DataFrame, source: str, window_s: float, has_ref: bool,
           window: tuple[float, float] | None = None) -> LogMetrics:
    try:
        est = estimate_spin_rate(table, window, window_s=window_s)
    except IdentificationError as exc:
        raise LogError(f"{source}: a hover log (reference "
                       f"{'still' if has_ref else 'absent'}) but {exc}") from None
    return LogMetrics(source, "hover", None, tuple(float(x) for x in est.window),
                      {"omega_z_mean_radps": est.omega_z_mean_radps,
                       "omega_z_std_radps": est.omega_z_std_radps, "T_s_s": est.T_s_s})


#: the speed-labelled columns of a measured table: ``(prefix, suffix)`` around ``<v>``
SPEED_LABELLED = (("e_rmse_", "_m"), ("df_rms_", "_n"), ("u95_", ""))


def speed_of_column(name: str) -> float | None:
    """The reference speed [m/s] in a speed-labelled column name (``e_rmse_2.5_m`` -> 2.5);
    None for the other columns.

    Raises
    ------
    ValueError
        When the label between prefix and suffix is not a positive finite number.
    """
    for prefix, suffix in SPEED_LABELLED:
        if (name.startswith(prefix) and name.endswith(suffix)
                and len(name) > len(prefix) + len(suffix)):
            label = name[len(prefix):len(name) - len(suffix)]
            try:
                speed = float(label)
            except ValueError:
                speed = math.nan
            if not (math.isfinite(speed) and speed > 0):
                raise ValueError(f"the speed {label!r} in {prefix}<v>{suffix} must be a "
                                 "positive number of m/s")
            return speed
    return None


def table_speeds_of(columns: Sequence[str] | None = None) -> tuple[float, ...]:
    """The speeds [m/s] of a measured table's ``e_rmse_<v>_m`` columns (default: those of
    the paper's Table II, ``spinid/data/reference/prototype_selection_paper.csv``)."""
    if columns is None:
        from spinid.resources import data_path

        columns = pd.read_csv(data_path("reference", "prototype_selection_paper.csv"),
                              comment="#", nrows=0).columns
    return tuple(sorted({v for c in columns if c.startswith("e_rmse_")
                         and (v := speed_of_column(c)) is not None}))


def check_columns(table: pd.DataFrame, where: str) -> None:
    """Refuse a measured table whose speed-labelled columns do not name a speed
    (:func:`speed_of_column`), in one line naming ``where`` and the column."""
    for name in table.columns:
        try:
            speed_of_column(str(name))
        except ValueError as exc:
            raise SpinidError(f"{where}: column {name!r}: {exc}") from None


def speed_columns(speeds: Sequence[float]) -> list[str]:
    """``df_rms_<top>_n, u95_<top>, e_rmse_<v>_m...`` of a measured table (top = highest)."""
    lbl = [f"{v:g}" for v in sorted(speeds)]
    return [f"df_rms_{lbl[-1]}_n", f"u95_{lbl[-1]}", *(f"e_rmse_{s}_m" for s in lbl)]


def prototype_row(results: Sequence[LogMetrics], airframe: Airframe, prototype: str,
                  task: str = "lemniscate") -> dict:
    """One measured-table row (paper Table II layout) from a prototype's logs."""
    hovers = [r for r in results if r.kind == "hover"]
    flights = [r for r in results if r.kind == "tracking"]
    row: dict = {"task": task, "prototype": prototype,
                 "alpha": float(airframe.alpha) if airframe.alpha is not None else math.nan,
                 "tau_n": normalized_residual_torque(airframe)}
    if hovers:
        means = np.array([h.values["omega_z_mean_radps"] for h in hovers])
        stds = np.array([h.values["omega_z_std_radps"] for h in hovers])
        mean = float(means.mean())
        row.update({"omega_z_mean_radps": mean,
                    "omega_z_std_radps": float(np.sqrt(np.mean(stds**2) + means.var())),
                    "T_s_s": 2.0 * math.pi / abs(mean)})
    else:
        row.update({"omega_z_mean_radps": math.nan, "omega_z_std_radps": math.nan,
                    "T_s_s": math.nan})
    speeds = sorted({r.speed_mps for r in flights})
    if not speeds:
        return row
    top = speeds[-1]
    for v in speeds:
        at = [r for r in flights if r.speed_mps == v]
        row[f"e_rmse_{v:g}_m"] = float(np.mean([r.values["e_rmse_m"] for r in at]))
        if v == top:
            for key, col in (("df_rms_n", f"df_rms_{v:g}_n"), ("u95", f"u95_{v:g}")):
                vals = [r.values[key] for r in at if key in r.values]
                row[col] = float(np.mean(vals)) if vals else math.nan
    return row


def measured_table(rows: Sequence[dict]) -> pd.DataFrame:
    """Rows as a measured table, columns in the paper reference file's order."""
    df = pd.DataFrame(list(rows))
    check_columns(df, "measured table")
    speeds = list(table_speeds_of(df.columns))
    cols = [*TABLE_COLUMNS, *(speed_columns(speeds) if speeds else [])]
    for c in cols:
        if c not in df.columns:
            df[c] = math.nan
    return df[cols + [c for c in df.columns if c not in cols]]


def comment_header(path: str | Path) -> str:
    """The leading ``#`` lines of a measured-table file (the paper table's citation), kept
    when ``spinid metrics --append`` rewrites it."""
    lines = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            lines.append(line if line.endswith("\n") else line + "\n")
    return "".join(lines)


def merge_into(existing: pd.DataFrame, new: pd.DataFrame) -> pd.DataFrame:
    """``existing`` with the rows of ``new`` replacing those of the same (task, prototype)."""
    key = ["task", "prototype"]
    missing = [c for c in key if c not in existing.columns]
    if missing:
        raise SpinidError(f"measured table lacks column(s) {', '.join(missing)}")
    keep = ~existing.set_index(key).index.isin(new.set_index(key).index)
    return measured_table([*existing[keep].to_dict("records"), *new.to_dict("records")])
