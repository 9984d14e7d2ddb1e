"""Time offset of the attitude/velocity stream against the gyro, estimated and compensated.

A state estimate (odometry, motion capture) usually reaches the log a few milliseconds after
the IMU sample it describes. While the body spins at ``Omega_z`` (8 rad/s on the paper's
prototypes), a lag ``delta`` rotates the logged body velocity ``v_B`` by ``Omega_z delta``
against the IMU and rotor-speed signals of eq. (10); the regression absorbs it as
``A_v R_z(Omega_z delta)`` - a precisely estimated but biased ``A_v`` whose HAC interval
does not contain the truth (4 ms at 7.5 rad/s leaks 3 % of each ``A_v`` column into the
other). The residual of eq. (10) barely sees the lag, so it is estimated kinematically:

    R_att(t) = R(t - delta)    (logged attitude)      R_gyro: integral of the gyro omega

For every window ``[t, t + H]`` the attitude's relative rotation
``R_att(t)^T R_att(t + H)`` is compared with the gyro's over ``[t - delta, t + H - delta]``;
``delta`` minimises the summed squared rotation-vector mismatch (a constant gyro bias only
adds a constant per segment, which is removed). The information comes from changes of the
body rate within ``H`` (turns, spin-rate changes with speed); a log whose rate never changes
cannot determine ``delta`` and says so. The estimate is pooled over the logs of one fit (one
estimator setup) and compensated by advancing the attitude stream's columns (attitude,
and position / velocity / their derivative ``acc_w`` when they come from the attitude's
topic) by ``delta``; the gyro, IMU and rotor-speed signals are the time reference.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from spinid.errors import IdentificationError
from spinid.identify.regression import segment_slices
from spinid.logs import schema as S
from spinid.model.rotations import slerp

#: largest offset searched [s] (either sign)
MAX_OFFSET_S = 0.05
#: comparison window H [s]
HORIZON_S = 0.3
#: window starts are this far apart [s] (neighbouring windows overlap; see the stderr)
STRIDE_S = 0.005
#: coarse grid step of the search [s]; the minimum is refined within one step
GRID_STEP_S = 0.001
#: an estimate less certain than this [s] is reported but not compensated
MAX_STDERR_S = 0.001


@dataclass(frozen=True)
class TimeOffset:
    """Lag of the attitude stream behind the gyro, pooled over the logs of a fit.

    Attributes
    ----------
    offset_s : estimated lag [s] (positive: the attitude is late), ``None`` if undetermined.
    stderr_s : approximate standard error [s] (windows one horizon apart taken as independent).
    per_log_s : each log's own estimate [s] (``None`` where that log cannot determine it).
    applied : whether the tables were compensated by ``offset_s``.
    columns : the columns advanced by ``offset_s``.
    topic : the attitude stream's topic (``None`` if the table does not say).
    reason : why nothing was compensated (``None`` when applied).
    """

    offset_s: float | None
    stderr_s: float | None
    per_log_s: tuple[float | None, ...]
    applied: bool
    columns: tuple[str, ...]
    topic: str | None
    reason: str | None

    def as_dict(self) -> dict:
        """JSON-ready form (``time_alignment`` of ``spinid fit logs --json``)."""
        return {"offset_s": self.offset_s, "stderr_s": self.stderr_s,
                "per_log_s": list(self.per_log_s), "applied": self.applied,
                "columns": list(self.columns), "topic": self.topic, "reason": self.reason,
                "reference": "gyro (IMU) time; rotor speeds are assumed aligned with it"}

    def note(self) -> str:
        """One sentence for the fit notes."""
        src = self.topic or "attitude stream"
        if self.offset_s is None:
            return f"time alignment: {src} vs gyro not estimated: {self.reason}"
        if not self.per_log_s:     # a given offset, not an estimate
            est = f"{src} lag behind the gyro given as {self.offset_s * 1e3:.2f} ms"
        else:
            per = ", ".join("-" if v is None else f"{v * 1e3:.2f}" for v in self.per_log_s)
            est = (f"{src} lags the gyro by {self.offset_s * 1e3:.2f} ± "
                   f"{self.stderr_s * 1e3:.2f} ms (per log: {per} ms)")
        if self.applied:
            return f"time alignment: {est}; {', '.join(self.columns)} advanced by it"
        return f"time alignment: {est}; not compensated: {self.reason}"


def _prefix_product(steps: np.ndarray) -> np.ndarray:
    """Quaternions (scalar last) ``steps[0] * ... * steps[i]`` for every ``i`` (scan)."""
    out = steps.copy()
    k = 1
    while k < len(out):
        out[k:] = (Rotation.from_quat(out[:-k]) * Rotation.from_quat(out[k:])).as_quat()
        k *= 2
    return out


def gyro_attitude(t: np.ndarray, omega: np.ndarray) -> Rotation:
    """Attitude integrated from body rates ``omega`` [rad/s] (trapezoidal, identity at t[0])."""
    dt = np.diff(t)[:, None]
    steps = Rotation.from_rotvec(0.5 * (omega[1:] + omega[:-1]) * dt).as_quat()
    first = np.array([[0.0, 0.0, 0.0, 1.0]])
    return Rotation.from_quat(np.vstack([first, _prefix_product(steps)]))


@dataclass(frozen=True)
class _Segment:
    """One gap-free stretch: the attitude's relative rotations per window, the gyro attitude
    (``[w, x, y, z]`` at ``t``, interpolated by :func:`spinid.model.rotations.slerp`)."""

    d_att: Rotation
    t: np.ndarray
    gyro_wxyz: np.ndarray
    starts: np.ndarray

    def gyro(self, at: np.ndarray) -> Rotation:
        return Rotation.from_quat(slerp(self.t, self.gyro_wxyz, at), scalar_first=True)

    def residual(self, delta: float) -> np.ndarray:
        """Rotation-vector mismatch per window (n, 3) [rad], segment mean removed."""
        s = self.starts
        d_gyr = self.gyro(s - delta).inv() * self.gyro(s + HORIZON_S - delta)
        e = (d_gyr.inv() * self.d_att).as_rotvec()
        return e - e.mean(0)


def _segments(table: pd.DataFrame) -> list[_Segment]:
    need = [S.TIME, *S.QUATERNION, *S.ANGULAR_RATE]
    if any(c not in table.columns for c in need):
        return []
    t = table[S.TIME].to_numpy(float)
    q = table[S.QUATERNION].to_numpy(float)
    w = table[S.ANGULAR_RATE].to_numpy(float)
    seg = table[S.SEGMENT].to_numpy() if S.SEGMENT in table.columns else None
    out = []
    margin = MAX_OFFSET_S + GRID_STEP_S
    for sl in segment_slices(seg, t.size):
        ts, qs, ws = t[sl], q[sl], w[sl]
        if ts.size < 4 or not (np.all(np.isfinite(qs)) and np.all(np.isfinite(ws))):
            continue
        starts = np.arange(ts[0] + margin, ts[-1] - HORIZON_S - margin, STRIDE_S)
        if starts.size < 3:
            continue
        def att(at, ts=ts, qs=qs):
            return Rotation.from_quat(slerp(ts, qs, at), scalar_first=True)

        out.append(_Segment(att(starts).inv() * att(starts + HORIZON_S), ts,
                            gyro_attitude(ts, ws).as_quat(scalar_first=True), starts))
    return out


def _cost(segs: list[_Segment], delta: float) -> float:
    return float(sum(np.sum(sg.residual(delta) ** 2) for sg in segs))


def _refine(segs: list[_Segment], grid: np.ndarray, costs: np.ndarray) \
        -> tuple[float | None, str | None]:
    """The least-squares lag [s] near the grid minimum of ``costs``, or a reason."""
    if not segs:
        return None, (f"no stretch of attitude and gyro data longer than "
                      f"{HORIZON_S + 2 * (MAX_OFFSET_S + GRID_STEP_S):g} s")
    i = int(np.argmin(costs))
    if i in (0, grid.size - 1):
        return None, f"no minimum within ±{MAX_OFFSET_S * 1e3:g} ms"
    res = minimize_scalar(lambda d: _cost(segs, d), bounds=(grid[i - 1], grid[i + 1]),
                          method="bounded", options={"xatol": 1e-6})
    return float(res.x), None


def _stderr(segs: list[_Segment], delta: float) -> float:
    """Standard error [s] of the least-squares lag: sandwich with a Newey-West (Bartlett)
    long-run variance of the per-window score, bandwidth twice the window overlap (windows
    sharing samples or an end point are correlated)."""
    h = 1e-4
    lags = int(round(2 * HORIZON_S / STRIDE_S))
    info, lrv = 0.0, 0.0
    for sg in segs:
        e = sg.residual(delta)
        jac = (sg.residual(delta + h) - sg.residual(delta - h)) / (2 * h)
        g = np.sum(jac * e, axis=1)
        info += float(np.sum(jac**2))
        lrv += float(g @ g)
        for k in range(1, min(lags, g.size - 1) + 1):
            lrv += 2.0 * (1.0 - k / (lags + 1)) * float(g[k:] @ g[:-k])
    return float(np.sqrt(max(lrv, 0.0)) / info) if info > 0 else float("inf")


def _stream_columns(table: pd.DataFrame) -> tuple[tuple[str, ...], str | None]:
    """Columns recorded by the attitude's stream (and derived from them), and its topic."""
    meta = table.attrs.get("spinid", {}) if hasattr(table, "attrs") else {}
    signals = meta.get("signals") or {}
    topic = (signals.get("quaternion") or {}).get("topic")
    cols = list(S.QUATERNION)
    if topic is None:   # no provenance: pose and twist of one state estimate
        shifted = S.POSITION + S.VELOCITY
        cols += [c for c in shifted if c in table.columns]
    else:
        shifted = []
        for name in ("position", "velocity"):
            sig = signals.get(name) or {}
            if sig.get("topic") == topic:
                shifted += sig.get("columns", [])
        cols += shifted
    derived = meta.get("derivatives") or {"acc_w": {"columns": S.ACCELERATION,
                                                    "from": S.VELOCITY}}
    for d in derived.values():
        if set(d.get("from", ())) and set(d["from"]) <= set(shifted):
            cols += [c for c in d.get("columns", []) if c in table.columns]
    return tuple(c for c in dict.fromkeys(cols) if c in table.columns), topic


def advance_columns(table: pd.DataFrame, columns: Sequence[str], offset_s: float) \
        -> pd.DataFrame:
    """A copy of ``table`` with ``columns`` replaced by their values ``offset_s`` later
    (``x(t) <- x(t + offset_s)``, per segment; quaternions by slerp; NaN past a segment end).
    """
    out = table.copy()
    out.attrs = copy.deepcopy(table.attrs)
    t = table[S.TIME].to_numpy(float)
    seg = table[S.SEGMENT].to_numpy() if S.SEGMENT in table.columns else None
    quat = [c for c in S.QUATERNION if c in columns]
    plain = [c for c in columns if c not in quat]
    for sl in segment_slices(seg, t.size):
        ts = t[sl]
        if ts.size < 2:
            out.iloc[sl, [out.columns.get_loc(c) for c in columns]] = np.nan
            continue
        tq = ts + offset_s
        inside = (tq >= ts[0]) & (tq <= ts[-1])
        for c in plain:
            x = table[c].to_numpy(float)[sl]
            out.iloc[sl, out.columns.get_loc(c)] = np.where(
                inside, np.interp(tq, ts, x), np.nan)
        if quat:
            q = table[S.QUATERNION].to_numpy(float)[sl]
            qn = np.full_like(q, np.nan)
            ok = np.all(np.isfinite(q), 1)
            if ok.sum() >= 2 and inside.any():
                inner = inside & (tq >= ts[ok][0]) & (tq <= ts[ok][-1])
                qn[inner] = slerp(ts[ok], q[ok], tq[inner])
            for j, c in enumerate(S.QUATERNION):
                out.iloc[sl, out.columns.get_loc(c)] = qn[:, j]
    meta = out.attrs.setdefault("spinid", {})
    meta.setdefault("warnings", [])
    meta["warnings"] = [*meta["warnings"], f"spinid fit: {', '.join(columns)} advanced by "
                        f"{offset_s * 1e3:.3f} ms (time alignment with the gyro)"]
    return out


def align_tables(tables: Sequence[pd.DataFrame], offset: str | float = "auto") \
        -> tuple[list[pd.DataFrame], TimeOffset]:
    """Estimate (``offset="auto"``) or take (a number [s]) the attitude-stream lag and return
    compensated copies of ``tables``; ``offset="off"`` returns them unchanged.
    """
    tables = list(tables)
    cols, topic = _stream_columns(tables[0]) if tables else ((), None)
    if offset == "off":
        return tables, TimeOffset(None, None, (), False, (), topic, "disabled (offset off)")
    per_log: list[float | None] = []
    if offset == "auto":
        grid = np.arange(-MAX_OFFSET_S, MAX_OFFSET_S + GRID_STEP_S / 2, GRID_STEP_S)
        segs = [_segments(tab) for tab in tables]
        curves = np.array([[_cost(s, d) for d in grid] for s in segs])
        if len(tables) > 1:
            per_log = [_refine(s, grid, c)[0] for s, c in zip(segs, curves, strict=True)]
        pooled = [sg for s in segs for sg in s]
        delta, reason = _refine(pooled, grid, curves.sum(0))
        if len(tables) == 1:
            per_log = [delta]
        if delta is None:
            return tables, TimeOffset(None, None, tuple(per_log), False, (), topic, reason)
        se = _stderr(pooled, delta)
        if se > MAX_STDERR_S:
            return tables, TimeOffset(delta, se, tuple(per_log), False, (), topic,
                                      f"standard error above {MAX_STDERR_S * 1e3:g} ms (the "
                                      "body rate hardly changes in these logs)")
    elif isinstance(offset, (int, float)) and np.isfinite(offset):
        delta, se = float(offset), 0.0
    else:
        raise IdentificationError(f"time offset must be 'auto', 'off' or a number of seconds "
                                  f"(got {offset!r})")
    out = [advance_columns(tab, c, delta) if (c := _stream_columns(tab)[0]) else tab
           for tab in tables]
    return out, TimeOffset(delta, se, tuple(per_log), True, cols, topic, None)
