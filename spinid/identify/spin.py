"""Steady passive self-rotation rate over a steady-hover window (paper Sec. VI-B, Table II).

``Omega_z_bar +- sigma`` is the mean and standard deviation of the body yaw rate over a
12 s steady-hover window and ``T_s = 2 pi / |Omega_z_bar|``. The window is either given or
found automatically: every window of ``window_s`` seconds inside one gap-free segment is a
candidate when

* the vehicle is slow: at least 98 % of its samples have ``|v| <= max_speed_mps``;
* level: at least 98 % have a tilt ``acos(R_33) <= max_tilt_deg``;
* airborne (rotor speeds logged): every sample passes
  :func:`~spinid.identify.excitation.airborne`;
* spinning and settled: ``|Omega_z_bar| >= min_spin_radps`` and the means of the first and
  last thirds differ by at most ``max(0.15 |Omega_z_bar|, 0.3 rad/s)`` (no spin-up trend).

Among the candidates the steadiest (smallest ``sigma + |drift|``) wins; ties go to the
earliest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from spinid.config import SPIN_WINDOW_S
from spinid.errors import IdentificationError
from spinid.identify.base import Estimator
from spinid.identify.data import table_source
from spinid.identify.excitation import airborne
from spinid.identify.regression import segment_slices
from spinid.logs import schema as S
from spinid.model.airframe import Airframe
from spinid.model.rotations import quat_to_rotmat
from spinid.model.rowblocks import map_rows


@dataclass(frozen=True)
class SpinRateResult:
    """Steady spin rate: mean/std of ``omega_z`` [rad/s], period ``T_s`` [s], window [s]."""

    omega_z_mean_radps: float
    omega_z_std_radps: float
    T_s_s: float
    window: tuple[float, float]

    def as_dict(self) -> dict:
        """The ``spin`` object of ``spinid fit logs --json``."""
        return {"omega_z_mean": self.omega_z_mean_radps, "omega_z_std": self.omega_z_std_radps,
                "T_s": self.T_s_s, "window": list(self.window)}


def _need(table: pd.DataFrame, cols: list[str], src: str, what: str) -> np.ndarray:
    missing = [c for c in cols if c not in table.columns]
    if missing:
        raise IdentificationError(f"{src}: missing column(s) {', '.join(missing)} "
                                  f"(needed for {what})")
    return table[cols].to_numpy(dtype=float)


def _rolling_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Mean of ``x[i:i+n]`` for every start ``i`` (length ``len(x) - n + 1``)."""
    c = np.concatenate([[0.0], np.cumsum(x)])
    return (c[n:] - c[:-n]) / n


def _result(t: np.ndarray, wz: np.ndarray, rows: np.ndarray) -> SpinRateResult:
    mean = float(np.mean(wz[rows]))
    std = float(np.std(wz[rows], ddof=1)) if rows.size > 1 else 0.0
    period = 2.0 * math.pi / abs(mean) if mean != 0 else float("inf")
    return SpinRateResult(mean, std, period, (float(t[rows[0]]), float(t[rows[-1]])))


def estimate_spin_rate(table: pd.DataFrame, window: tuple[float, float] | None = None,
                       window_s: float = SPIN_WINDOW_S, *, max_speed_mps: float = 0.5,
                       max_tilt_deg: float = 10.0, min_spin_radps: float = 0.5
                       ) -> SpinRateResult:
    """``Omega_z_bar``, ``sigma`` and ``T_s`` of a canonical table.

    Parameters
    ----------
    table : canonical flight table (``t_s``, ``omega_b_z_radps``; ``vel_w_*`` and ``quat_wb_*``
        for the automatic window; rotor speeds, when present, to exclude ground idle)
    window : (t0, t1), optional
        Explicit window [s] (overrides the automatic detection; must hold >= 10 samples).
    window_s : float
        Length of the automatically detected window (paper: 12 s).

    Raises
    ------
    IdentificationError
        Log too short, explicit window outside the log, or no steady-hover window.
    """
    src = table_source(table)
    if S.TIME not in table.columns:
        raise IdentificationError(f"{src}: missing column {S.TIME}")
    t = table[S.TIME].to_numpy(dtype=float)
    wz = _need(table, [S.ANGULAR_RATE[2]], src, "the spin rate Omega_z")[:, 0]
    if window is not None:
        t0, t1 = float(window[0]), float(window[1])
        if not t1 > t0:
            raise IdentificationError(f"{src}: window {t0:g}:{t1:g} must have t0 < t1")
        rows = np.flatnonzero((t >= t0) & (t <= t1) & np.isfinite(wz))
        if rows.size < 10:
            raise IdentificationError(
                f"{src}: window {t0:g}:{t1:g} s holds {rows.size} samples (log spans "
                f"{t[0]:.3g}-{t[-1]:.3g} s); need at least 10")
        return _result(t, wz, rows)

    duration = float(t[-1] - t[0]) if t.size else 0.0
    if duration < window_s:
        raise IdentificationError(
            f"{src}: log is {duration:.1f} s long, shorter than the {window_s:g} s "
            "steady-hover window; pass --window t0:t1 for a shorter one")
    v = _need(table, S.VELOCITY, src, "steady-hover detection (speed)")
    q = _need(table, S.QUATERNION, src, "steady-hover detection (tilt)")
    speed_ok = np.linalg.norm(v, axis=1) <= max_speed_mps
    r_zz = map_rows(lambda qb: quat_to_rotmat(qb)[:, 2, 2], q)      # (n,) R[2, 2]
    tilt = np.degrees(np.arccos(np.clip(r_zz, -1.0, 1.0)))
    level_ok = tilt <= max_tilt_deg
    flying = np.isfinite(wz)
    n_rot = S.count_rotors(table.columns)
    if n_rot:
        flying &= airborne(np.sum(table[S.rotor_speed(n_rot)].to_numpy(dtype=float) ** 2, 1))
    segments = table[S.SEGMENT].to_numpy() if S.SEGMENT in table.columns else None

    best = None
    for sl in segment_slices(segments, t.size):
        ts = t[sl]
        if ts.size < 10 or ts[-1] - ts[0] < window_s:
            continue
        dt = float(np.median(np.diff(ts)))
        n = int(round(window_s / dt)) + 1
        if n > ts.size:
            continue
        w = np.where(np.isfinite(wz[sl]), wz[sl], 0.0)
        mean = _rolling_mean(w, n)
        std = np.sqrt(np.maximum(_rolling_mean(w * w, n) - mean**2, 0.0) * n / (n - 1))
        third = n // 3
        drift = np.abs(_rolling_mean(w, third)[n - third:][: mean.size]
                       - _rolling_mean(w, third)[: mean.size])
        ok = (_rolling_mean(speed_ok[sl].astype(float), n) >= 0.98)
        ok &= _rolling_mean(level_ok[sl].astype(float), n) >= 0.98
        ok &= _rolling_mean(flying[sl].astype(float), n) >= 1.0 - 1e-9
        ok &= np.abs(mean) >= min_spin_radps
        ok &= drift <= np.maximum(0.15 * np.abs(mean), 0.3)
        if not ok.any():
            continue
        score = np.where(ok, std + drift, np.inf)
        i = int(np.argmin(score))
        if best is None or score[i] < best[0]:
            best = (float(score[i]), np.arange(sl.start + i, sl.start + i + n))
    if best is None:
        raise IdentificationError(
            f"{src}: no {window_s:g} s steady-hover window (speed <= {max_speed_mps:g} m/s, "
            f"tilt <= {max_tilt_deg:g} deg, airborne, |Omega_z| >= {min_spin_radps:g} rad/s "
            "and settled); pass --window t0:t1 to choose one")
    return _result(t, wz, best[1])


class SpinRateEstimator(Estimator):
    """Estimator face of :func:`estimate_spin_rate` (fit / predict / target / score).

    ``data`` is one canonical hover table (the steady-hover window search needs its columns).
    ``predict`` returns the steady rate for every sample, ``target`` the measured ``omega_z``;
    ``score`` compares the steady rate with that of another (held-out) hover log:
    ``-|Omega_bar - Omega_bar_table|`` [rad/s], so higher is better and 0 is perfect agreement.

    Attributes (after fit): ``result_`` (:class:`SpinRateResult`).
    """

    def __init__(self, airframe: Airframe | None = None,
                 window: tuple[float, float] | None = None, window_s: float = SPIN_WINDOW_S,
                 **criteria):
        super().__init__(airframe)
        self.window, self.window_s, self.criteria = window, window_s, criteria

    def fit(self, data: pd.DataFrame, mask: np.ndarray | None = None) -> SpinRateEstimator:
        """Find the window and estimate ``Omega_z_bar``, ``sigma``, ``T_s`` (rows selected by
        ``mask``, all by default)."""
        table = data if mask is None else data[np.asarray(mask, bool)]
        self.result_ = estimate_spin_rate(table, self.window, self.window_s, **self.criteria)
        return self

    def predict(self, data: pd.DataFrame) -> np.ndarray:
        """``Omega_z_bar`` per sample [rad/s]."""
        if not hasattr(self, "result_"):
            raise RuntimeError("SpinRateEstimator is not fitted yet; call fit() first")
        return np.full(len(data), self.result_.omega_z_mean_radps)

    def target(self, data: pd.DataFrame) -> np.ndarray:
        """Measured ``omega_z`` per sample [rad/s]."""
        return data[S.ANGULAR_RATE[2]].to_numpy(dtype=float)

    def score(self, data: pd.DataFrame) -> float:
        """``-|Omega_bar - Omega_bar(table)|`` with ``data``'s own steady-hover window."""
        other = estimate_spin_rate(data, None, self.window_s, **self.criteria)
        return -abs(self.predict(data[:1])[0] - other.omega_z_mean_radps)
