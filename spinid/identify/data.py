"""Canonical flight tables -> the arrays the identification equations need.

:class:`FlightData` concatenates one or more canonical tables (columns of
:mod:`spinid.logs.schema`), keeps segments of different logs apart (their ids are made
unique) and exposes the signals of eqs. (5)-(10) as arrays: attitude ``q``, world and body
velocity, body rate ``omega``, world acceleration ``p_ddot``, ``omega_dot`` and the rotor
speeds/accelerations/commands. The arrays are read-only; from a single table they are views
of the table's columns (no copy of a long log is made), from several they are concatenated.
Missing columns raise one-line :class:`LogError` s that name the log and the columns. A log
without velocity (and without a position to differentiate on ingest) gives NaN velocities:
:attr:`FlightData.has_velocity` is false and the groups that need ``v_B`` say so.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from spinid.errors import LogError
from spinid.logs import schema as S
from spinid.model.rotations import rotate_world_to_body

#: segment ids of table k are offset by k * SEGMENT_STRIDE so logs never share a segment
SEGMENT_STRIDE = 1_000_000


def table_source(table: pd.DataFrame, index: int = 0) -> str:
    """The log a canonical table came from (``attrs["spinid"]["sources"]``), for messages."""
    meta = table.attrs.get("spinid", {}) if hasattr(table, "attrs") else {}
    if meta.get("table_file"):          # a canonical table read from disk: name that file
        return str(meta["table_file"])
    sources = meta.get("sources") or []
    if sources:
        first = sources[0]
        return str(first.get("path", first) if isinstance(first, dict) else first)
    return f"<table {index}>"


def _missing(table: pd.DataFrame, cols: list[str], src: str, what: str | None) -> bool:
    """Whether a column of ``cols`` is missing; a :class:`LogError` when ``what`` needs them."""
    missing = [c for c in cols if c not in table.columns]
    if missing and what is not None:
        raise LogError(f"{src}: missing column(s) {', '.join(missing)} (needed for {what})")
    return bool(missing)


def _block(table: pd.DataFrame, cols: list[str], src: str, what: str | None) -> np.ndarray | None:
    """``(n, len(cols))`` float array of the columns (a view when pandas can give one)."""
    if _missing(table, cols, src, what):
        return None
    return table[cols].to_numpy(dtype=float)


@dataclass(frozen=True)
class FlightData:
    """Signals of one or more canonical tables, concatenated in time order per log.

    Arrays are ``(n, 3)`` vectors, ``(n, 4)`` quaternions, ``(n, N)`` rotor arrays; optional
    signals are ``None`` when a log lacks them (all logs must agree).
    """

    source: str
    t: np.ndarray
    segment: np.ndarray
    q: np.ndarray
    v_world: np.ndarray
    v_body: np.ndarray
    omega: np.ndarray
    acc_world: np.ndarray | None
    omega_dot: np.ndarray | None
    omega_dot_logged: np.ndarray | None
    rotor_speed: np.ndarray | None
    rotor_accel: np.ndarray | None
    thrust_cmd: np.ndarray | None
    motor_cmd: np.ndarray | None = None      #: normalised motor commands (n, N)
    motor_pwm: np.ndarray | None = None      #: motor output pulse widths [us] (n, channels)
    specific_force: np.ndarray | None = None  #: IMU specific force, body frame [m/s^2]

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def has_velocity(self) -> bool:
        """Whether the logs give a velocity (``v_world`` is NaN otherwise)."""
        return bool(np.isfinite(self.v_world).any())

    @property
    def has_commands(self) -> bool:
        """Whether the logs give motor commands (normalised or PWM)."""
        return self.motor_cmd is not None or self.motor_pwm is not None

    def subset(self, mask: np.ndarray) -> FlightData:
        """The samples where ``mask`` is true."""
        return dataclasses.replace(self, **{
            f.name: (getattr(self, f.name)[mask] if isinstance(getattr(self, f.name), np.ndarray)
                     else getattr(self, f.name))
            for f in dataclasses.fields(self)})

    def require(self, name: str, what: str) -> np.ndarray:
        """An optional signal, or a :class:`LogError` naming the missing columns."""
        val = getattr(self, name)
        if val is None:
            cols = {"rotor_speed": "rotor_speed_<i>_radps", "rotor_accel": "rotor_accel_<i>_radps2",
                    "acc_world": ", ".join(S.ACCELERATION),
                    "omega_dot": ", ".join(S.ANGULAR_ACCELERATION),
                    "thrust_cmd": "thrust_cmd_<i>_n"}[name]
            raise LogError(f"{self.source}: lacks {cols} (needed for {what})")
        return val

    @classmethod
    def from_tables(cls, tables: pd.DataFrame | Sequence[pd.DataFrame], n_rotors: int,
                    *, need_rotors: bool = True) -> FlightData:
        """Build from canonical table(s) of an airframe with ``n_rotors`` rotors.

        ``need_rotors`` makes a log without (enough) rotor-speed columns an error.
        """
        if isinstance(tables, pd.DataFrame):
            tables = [tables]
        if not tables:
            raise LogError("no flight log given")
        parts = []
        for k, tab in enumerate(tables):
            parts.append(_one_table(tab, table_source(tab, k), k, n_rotors, need_rotors))
        names = [f.name for f in dataclasses.fields(cls) if f.name != "source"]
        merged = {}
        for name in names:
            vals = [p.get(name) for p in parts]
            if any(v is None for v in vals):
                merged[name] = None
            else:
                merged[name] = _read_only(vals[0] if len(vals) == 1 else np.concatenate(vals))
        return cls(source=", ".join(p["source"] for p in parts), **merged)

    @classmethod
    def check_tables(cls, tables: pd.DataFrame | Sequence[pd.DataFrame], n_rotors: int,
                     *, need_rotors: bool = True) -> None:
        """Raise the errors :meth:`from_tables` would raise, without building the arrays."""
        if isinstance(tables, pd.DataFrame):
            tables = [tables]
        if not tables:
            raise LogError("no flight log given")
        for k, tab in enumerate(tables):
            _check_table(tab, table_source(tab, k), n_rotors, need_rotors)


def _read_only(a: np.ndarray) -> np.ndarray:
    """``a`` as a read-only array (a view of it when it is writeable)."""
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


def _check_table(tab: pd.DataFrame, src: str, n_rotors: int, need_rotors: bool
                 ) -> tuple[int, int, int]:
    """The column checks of one table; returns its rotor-speed, motor-command and PWM
    column counts."""
    if S.TIME not in tab.columns:
        raise LogError(f"{src}: missing column {S.TIME}")
    _missing(tab, S.QUATERNION, src, "the attitude R")
    _missing(tab, S.ANGULAR_RATE, src, "the body rate omega")
    have = S.count_rotors(tab.columns)
    n_cmd = S.count_rotors(tab.columns, "motor_cmd_")
    n_pwm = S.count_rotors(tab.columns, "motor_pwm_")
    if need_rotors and have == 0 and n_cmd == 0 and n_pwm == 0:
        raise LogError(f"{src}: lacks rotor speeds (no {S.rotor_speed(1)[0]} ... columns) and "
                       f"motor commands (no {S.motor_command(1)[0]} or {S.motor_pwm(1)[0]} "
                       "...); F and tau of eqs. (9)-(10) come from one of them")
    for what, k in (("rotor-speed", have), ("motor-command", n_cmd),
                    ("thrust-command", S.count_rotors(tab.columns, "thrust_cmd_"))):
        if 0 < k < n_rotors or (k > n_rotors and what != "motor-command"):
            raise LogError(f"{src}: has {k} {what} columns but the airframe has {n_rotors} "
                           "rotors (wrong airframe for this log?)")
    return have, n_cmd, n_pwm


def _one_table(tab: pd.DataFrame, src: str, k: int, n_rotors: int, need_rotors: bool) -> dict:
    have, n_cmd, n_pwm = _check_table(tab, src, n_rotors, need_rotors)
    t = tab[S.TIME].to_numpy(dtype=float)
    seg = (tab[S.SEGMENT].to_numpy(dtype=np.int64) if S.SEGMENT in tab.columns
           else np.zeros(t.size, dtype=np.int64)) + k * SEGMENT_STRIDE
    q = _block(tab, S.QUATERNION, src, "the attitude R")
    v_w = _block(tab, S.VELOCITY, src, None)
    if v_w is None:
        v_w = np.full((t.size, 3), np.nan)
    omega = _block(tab, S.ANGULAR_RATE, src, "the body rate omega")
    rs = _block(tab, S.rotor_speed(n_rotors), src, None) if have >= n_rotors else None
    ra = _block(tab, S.rotor_accel(n_rotors), src, None)
    cmd = _block(tab, S.thrust_command(n_rotors), src, None)
    return {
        "source": src, "t": t, "segment": seg, "q": q, "v_world": v_w,
        "v_body": rotate_world_to_body(q, v_w), "omega": omega,
        "acc_world": _block(tab, S.ACCELERATION, src, None),
        "omega_dot": _block(tab, S.ANGULAR_ACCELERATION, src, None),
        "omega_dot_logged": _block(tab, S.ANGULAR_ACCELERATION_LOGGED, src, None),
        "rotor_speed": rs, "rotor_accel": ra, "thrust_cmd": cmd,
        "motor_cmd": _block(tab, S.motor_command(n_rotors), src, None) if n_cmd else None,
        "motor_pwm": _block(tab, S.motor_pwm(n_pwm), src, None) if n_pwm else None,
        "specific_force": _block(tab, S.SPECIFIC_FORCE, src, None),
    }


def as_flight_data(data, n_rotors: int, *, need_rotors: bool = True) -> FlightData:
    """Pass a :class:`FlightData` through; build one from table(s) otherwise."""
    if isinstance(data, FlightData):
        return data
    return FlightData.from_tables(data, n_rotors, need_rotors=need_rotors)
