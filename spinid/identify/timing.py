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
adds a constant per segment, which is removed). The search is coarse to fine: a coarse lag at
the table's sample step from the cross-correlation of the attitude increments (body rate from
consecutive attitudes) with the gyro, then Gauss-Newton on the mismatch itself (its
stationary point is the least-squares lag), a few mismatch evaluations instead of a grid.
The information comes from changes of the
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

from spinid.errors import OptionError
from spinid.identify.regression import segment_slices
from spinid.logs import schema as S
from spinid.model.rotations import (
    quat_conjugate,
    quat_from_rotvec,
    quat_multiply,
    quat_normalize,
    quat_to_rotvec,
    slerp,
)

#: largest offset searched [s] (either sign)
MAX_OFFSET_S = 0.05
#: comparison window H [s]
HORIZON_S = 0.3
#: window starts are this far apart [s] (neighbouring windows overlap; see the stderr) ...
STRIDE_S = 0.005
#: ... up to this many windows over all logs of a fit; a longer flight spreads them evenly
#: (a wider stride), so the alignment of an hour costs what a few minutes cost; the standard
#: error, from the windows used, stays far below MAX_STDERR_S
MAX_WINDOWS = 40_000
#: Gauss-Newton: numerical-derivative step [s], convergence step [s], iteration limit
DERIV_STEP_S = 1e-4
CONVERGED_S = 1e-7
MAX_ITERATIONS = 20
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
    """Quaternions ``[w, x, y, z]`` ``steps[0] ⊗ ... ⊗ steps[i]`` for every ``i`` (a
    log-depth scan: doubling passes over the whole array, no Python loop per sample)."""
    out = steps.copy()
    k = 1
    while k < len(out):
        out[k:] = quat_normalize(quat_multiply(out[:-k], out[k:]))
        k *= 2
    return out


def gyro_attitude(t: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Attitude ``[w, x, y, z]`` integrated from body rates ``omega`` [rad/s] (trapezoidal,
    identity at t[0])."""
    dt = np.diff(t)[:, None]
    steps = quat_from_rotvec(0.5 * (omega[1:] + omega[:-1]) * dt)
    return np.vstack([[1.0, 0.0, 0.0, 0.0], _prefix_product(steps)])


def _relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a^-1 ⊗ b`` of unit quaternions (the rotation from ``a`` to ``b``, in ``a``'s frame)."""
    return quat_multiply(quat_conjugate(a), b)


@dataclass(frozen=True)
class _Segment:
    """One gap-free stretch: the attitude's relative rotations per window, the gyro attitude
    (``[w, x, y, z]`` at ``t``, interpolated by :func:`spinid.model.rotations.slerp`)."""

    d_att: np.ndarray       # (n, 4) relative attitude over each window, [w, x, y, z]
    t: np.ndarray
    gyro_wxyz: np.ndarray
    starts: np.ndarray
    stride_s: float
    dt_s: float
    rate_att: np.ndarray    # (m, 3) body rate from consecutive attitudes, mean removed
    rate_gyro: np.ndarray   # (m, 3) gyro at the same midpoints, mean removed

    def gyro(self, at: np.ndarray) -> np.ndarray:
        return slerp(self.t, self.gyro_wxyz, at)

    def residual(self, delta: float) -> np.ndarray:
        """Rotation-vector mismatch per window (n, 3) [rad], segment mean removed."""
        s = self.starts
        d_gyr = _relative(self.gyro(s - delta), self.gyro(s + HORIZON_S - delta))
        e = quat_to_rotvec(_relative(d_gyr, self.d_att))
        return e - e.mean(0)


#: margin [s] kept free at both ends of a segment for the lag search
_MARGIN_S = MAX_OFFSET_S + DERIV_STEP_S


def _window_span_s(table: pd.DataFrame) -> float:
    """Summed span [s] of ``table``'s segments where comparison windows can start."""
    if S.TIME not in table.columns:
        return 0.0
    t = table[S.TIME].to_numpy(float)
    seg = table[S.SEGMENT].to_numpy() if S.SEGMENT in table.columns else None
    return sum(max(t[sl][-1] - t[sl][0] - HORIZON_S - 2 * _MARGIN_S, 0.0)
               for sl in segment_slices(seg, t.size) if t[sl].size)


def _stride_s(tables: Sequence[pd.DataFrame]) -> float:
    """Window stride [s]: ``STRIDE_S``, widened so that at most ``MAX_WINDOWS`` windows fit."""
    return max(STRIDE_S, sum(_window_span_s(tab) for tab in tables) / MAX_WINDOWS)


def _segments(table: pd.DataFrame, stride_s: float = STRIDE_S) -> list[_Segment]:
    need = [S.TIME, *S.QUATERNION, *S.ANGULAR_RATE]
    if any(c not in table.columns for c in need):
        return []
    t = table[S.TIME].to_numpy(float)
    q = table[S.QUATERNION].to_numpy(float)
    w = table[S.ANGULAR_RATE].to_numpy(float)
    seg = table[S.SEGMENT].to_numpy() if S.SEGMENT in table.columns else None
    out = []
    for sl in segment_slices(seg, t.size):
        ts, qs, ws = t[sl], q[sl], w[sl]
        if ts.size < 4 or not (np.all(np.isfinite(qs)) and np.all(np.isfinite(ws))):
            continue
        starts = np.arange(ts[0] + _MARGIN_S, ts[-1] - HORIZON_S - _MARGIN_S, stride_s)
        if starts.size < 3:
            continue
        unit = quat_normalize(qs)
        dt = np.diff(ts)
        r_att = quat_to_rotvec(_relative(unit[:-1], unit[1:])) / dt[:, None]
        r_gyr = 0.5 * (ws[1:] + ws[:-1])
        out.append(_Segment(_relative(slerp(ts, qs, starts), slerp(ts, qs, starts + HORIZON_S)),
                            ts, gyro_attitude(ts, ws), starts,
                            stride_s, float(np.median(dt)), r_att - r_att.mean(0),
                            r_gyr - r_gyr.mean(0)))
    return out


def _coarse(segs: list[_Segment]) -> tuple[float | None, str | None]:
    """Lag [s] at the sample step minimising the mismatch of the attitude increments' rate and
    the lagged gyro (cross-correlation over +-``MAX_OFFSET_S``), or a reason."""
    if not segs:
        return None, (f"no stretch of attitude and gyro data longer than "
                      f"{HORIZON_S + 2 * (MAX_OFFSET_S + DERIV_STEP_S):g} s")
    dt = float(np.median([sg.dt_s for sg in segs]))
    n_lag = int(np.ceil(MAX_OFFSET_S / dt))
    cost = np.zeros(2 * n_lag + 1)
    for sg in segs:
        a, g = sg.rate_att, sg.rate_gyro
        m = len(a) - 2 * n_lag
        if m < 1:
            continue
        for j, lag in enumerate(range(-n_lag, n_lag + 1)):     # rate_att(t) = gyro(t - lag)
            cost[j] += np.mean((a[n_lag:n_lag + m] - g[n_lag - lag:n_lag - lag + m]) ** 2)
    i = int(np.argmin(cost))
    if not np.any(cost) or i in (0, cost.size - 1):
        return None, f"no minimum within ±{MAX_OFFSET_S * 1e3:g} ms"
    curv = cost[i - 1] - 2 * cost[i] + cost[i + 1]       # vertex of the parabola through 3
    shift = 0.5 * (cost[i - 1] - cost[i + 1]) / curv if curv > 0 else 0.0
    return float((i - n_lag + shift) * dt), None


def _residuals(segs: list[_Segment], delta: float) -> np.ndarray:
    return np.concatenate([sg.residual(delta).ravel() for sg in segs])


def _least_squares_lag(segs: list[_Segment]) -> tuple[float | None, str | None]:
    """The lag [s] minimising the summed squared mismatch: Gauss-Newton from the coarse lag,
    the mismatch's derivative by central difference at every iterate (so the fixed point is
    the least-squares lag's stationary point)."""
    delta, reason = _coarse(segs)
    if delta is None:
        return None, reason
    h = DERIV_STEP_S
    for _ in range(MAX_ITERATIONS):
        e = _residuals(segs, delta)
        jac = (_residuals(segs, delta + h) - _residuals(segs, delta - h)) / (2 * h)
        info = float(jac @ jac)
        if not info > 0:
            return None, "the mismatch does not depend on the lag (no body-rate changes)"
        step = -float(jac @ e) / info
        delta += step
        if abs(delta) > MAX_OFFSET_S:
            return None, f"no minimum within ±{MAX_OFFSET_S * 1e3:g} ms"
        if abs(step) < CONVERGED_S:
            return float(delta), None
    return float(delta), None


def _stderr(segs: list[_Segment], delta: float) -> float:
    """Standard error [s] of the least-squares lag: sandwich with a Newey-West (Bartlett)
    long-run variance of the per-window score, bandwidth twice the window overlap (windows
    sharing samples or an end point are correlated)."""
    h = 1e-4
    info, lrv = 0.0, 0.0
    for sg in segs:
        lags = int(round(2 * HORIZON_S / sg.stride_s))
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
    Only the replaced columns are new arrays; the others are shared with ``table``
    (pandas copy-on-write), so a long log is not copied whole.
    """
    out = table.copy(deep=False)
    out.attrs = copy.deepcopy(table.attrs)
    t = table[S.TIME].to_numpy(float)
    seg = table[S.SEGMENT].to_numpy() if S.SEGMENT in table.columns else None
    quat = [c for c in S.QUATERNION if c in columns]
    plain = [c for c in columns if c not in quat]
    new = {c: np.full(t.size, np.nan) for c in plain}
    q_new = np.full((t.size, 4), np.nan)
    q_all = table[S.QUATERNION].to_numpy(float) if quat else None
    for sl in segment_slices(seg, t.size):
        ts = t[sl]
        if ts.size < 2:
            continue
        tq = ts + offset_s
        inside = (tq >= ts[0]) & (tq <= ts[-1])
        for c in plain:
            new[c][sl] = np.where(inside, np.interp(tq, ts, table[c].to_numpy(float)[sl]),
                                  np.nan)
        if quat:
            q = q_all[sl]
            ok = np.all(np.isfinite(q), 1)
            if ok.sum() >= 2 and inside.any():
                inner = inside & (tq >= ts[ok][0]) & (tq <= ts[ok][-1])
                q_new[sl][inner] = slerp(ts[ok], q[ok], tq[inner])
    for c in plain:              # pandas copies what it is given: each array freed after
        out[c] = new.pop(c).astype(table[c].dtype, copy=False)
    for j, c in enumerate(S.QUATERNION):
        if c in quat:
            out[c] = q_new[:, j].astype(table[c].dtype, copy=False)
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
        stride = _stride_s(tables)
        segs = [_segments(tab, stride) for tab in tables]
        if len(tables) > 1:
            per_log = [_least_squares_lag(s)[0] for s in segs]
        pooled = [sg for s in segs for sg in s]
        delta, reason = _least_squares_lag(pooled)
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
        raise OptionError(f"time offset must be 'auto', 'off' or a number of seconds "
                          f"(got {offset!r})")
    out = [advance_columns(tab, c, delta) if (c := _stream_columns(tab)[0]) else tab
           for tab in tables]
    return out, TimeOffset(delta, se, tuple(per_log), True, cols, topic, None)
