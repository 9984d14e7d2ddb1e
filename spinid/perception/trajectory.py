"""Vehicle trajectories for perception analysis: time, world position, body attitude.

A :class:`Trajectory` comes from a canonical flight table (columns of
:mod:`spinid.logs.schema`: ``t_s``, ``pos_w_*_m``, ``quat_wb_*``), from a bag's odometry, or
from :func:`hover_spin`, the idealised steady hover of Sec. VI-A (level body, constant yaw
rate about world z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from spinid.errors import LogError
from spinid.logs import schema
from spinid.model.rotations import (
    quat_from_axis_angle,
    quat_normalize,
    quat_to_rotmat,
    slerp,
    yaw_of,
)


@dataclass(frozen=True)
class Trajectory:
    """Poses over time.

    Attributes
    ----------
    t_s : (n,) array
        Strictly increasing time [s].
    position_w_m : (n, 3) array
        Body (and sensor) origin in the world frame [m], z up.
    quat_wb : (n, 4) array
        Attitude, Hamilton ``[w, x, y, z]``, body -> world.
    source : str
        Where it came from (for messages).
    """

    t_s: np.ndarray
    position_w_m: np.ndarray
    quat_wb: np.ndarray
    source: str = "<memory>"

    def __post_init__(self) -> None:
        t, p, q = self.t_s, self.position_w_m, self.quat_wb
        n = t.shape[0] if t.ndim == 1 else -1
        if n < 1 or p.shape != (n, 3) or q.shape != (n, 4):
            raise LogError(f"{self.source}: trajectory needs t (n,), p (n, 3), q (n, 4) "
                           f"(got {t.shape}, {p.shape}, {q.shape})")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            raise LogError(f"{self.source}: trajectory contains NaN or Inf")
        if n > 1 and np.any(np.diff(t) <= 0):
            raise LogError(f"{self.source}: trajectory time is not strictly increasing")
        if np.any(np.linalg.norm(q, axis=1) < 1e-9):
            raise LogError(f"{self.source}: trajectory has zero-norm quaternions")

    @property
    def duration_s(self) -> float:
        """``t[-1] - t[0]`` [s]."""
        return float(self.t_s[-1] - self.t_s[0])

    def rotations(self) -> np.ndarray:
        """Body -> world rotation matrices ``(n, 3, 3)``."""
        return quat_to_rotmat(self.quat_wb)

    def yaw_swept_rad(self) -> np.ndarray:
        """Unwrapped heading change since the first sample [rad] (signed)."""
        yaw = np.unwrap(yaw_of(self.quat_wb))
        return yaw - yaw[0]

    def mean_yaw_rate_radps(self) -> float:
        """Mean heading rate over the trajectory [rad/s] (0 for a single sample)."""
        if self.t_s.shape[0] < 2:
            return 0.0
        return float(self.yaw_swept_rad()[-1] / self.duration_s)

    def densified(self, max_rotation_step_rad: float) -> Trajectory:
        """Insert samples so that consecutive attitudes differ by at most the given angle.

        Attitudes are interpolated by slerp, positions linearly; the original samples are
        kept. Swept-FoV unions over a sampled trajectory otherwise miss slivers between
        samples (at 11 rad/s a 100 Hz log turns 6.3 deg per sample).
        """
        if max_rotation_step_rad <= 0:
            raise ValueError("max_rotation_step_rad must be > 0")
        q = quat_normalize(self.quat_wb)
        n = q.shape[0]
        if n < 2:
            return self
        half = _half_angles(q[:-1], q[1:])
        pieces = np.maximum(1, np.ceil(2.0 * half / max_rotation_step_rad)).astype(int)
        idx = np.repeat(np.arange(n - 1), pieces)
        offsets = np.arange(idx.size) - np.repeat(np.cumsum(pieces) - pieces, pieces)
        u = offsets / np.repeat(pieces, pieces)
        q_new = slerp(np.arange(n, dtype=float), q, idx + u)
        t0, t1 = self.t_s[:-1][idx], self.t_s[1:][idx]
        p0, p1 = self.position_w_m[:-1][idx], self.position_w_m[1:][idx]
        return Trajectory(
            t_s=np.append(t0 + u * (t1 - t0), self.t_s[-1]),
            position_w_m=np.vstack([p0 + u[:, None] * (p1 - p0), self.position_w_m[-1]]),
            quat_wb=np.vstack([q_new, q[-1]]),
            source=self.source,
        )

    def interpolate(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position (linear) and attitude (slerp) at ``times_s``, held at the end values
        outside the trajectory's time span."""
        t = np.clip(np.asarray(times_s, dtype=float), self.t_s[0], self.t_s[-1])
        if self.t_s.shape[0] < 2:
            return (np.repeat(self.position_w_m, t.size, axis=0),
                    np.repeat(quat_normalize(self.quat_wb), t.size, axis=0))
        i = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, self.t_s.shape[0] - 2)
        u = (t - self.t_s[i]) / (self.t_s[i + 1] - self.t_s[i])
        p = self.position_w_m[i] + u[:, None] * (self.position_w_m[i + 1] - self.position_w_m[i])
        return p, slerp(self.t_s, quat_normalize(self.quat_wb), t)


def _half_angles(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Half rotation angle [rad] between unit quaternions (row-wise, sign-insensitive)."""
    return np.arccos(np.clip(np.abs(np.sum(q0 * q1, axis=1)), 0.0, 1.0))


def hover_spin(height_m: float, spin_rate_radps: float, duration_s: float, *,
               max_yaw_step_rad: float = math.radians(1.0), yaw0_rad: float = 0.0,
               xy_m: tuple[float, float] = (0.0, 0.0)) -> Trajectory:
    """Level hover at ``height_m`` turning about world z at a constant yaw rate.

    Sampled so that consecutive headings differ by at most ``max_yaw_step_rad`` (a single
    sample for a non-spinning vehicle unless ``duration_s`` asks for more).
    """
    if duration_s < 0 or not math.isfinite(duration_s):
        raise ValueError("duration_s must be finite and >= 0")
    turn = abs(spin_rate_radps) * duration_s
    n = max(2, int(math.ceil(turn / max_yaw_step_rad)) + 1) if duration_s > 0 else 1
    t = np.linspace(0.0, duration_s, n)
    yaw = yaw0_rad + spin_rate_radps * t
    q = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)
    p = np.column_stack([np.full(n, xy_m[0]), np.full(n, xy_m[1]), np.full(n, height_m)])
    return Trajectory(t, p, q, source=f"hover_spin({spin_rate_radps:g} rad/s)")


def trajectory_from_table(df: pd.DataFrame, source: str = "<table>") -> Trajectory:
    """Extract ``t_s``, position and attitude from a canonical flight table."""
    need = [schema.TIME, *schema.POSITION, *schema.QUATERNION]
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise LogError(f"{source}: canonical table lacks column(s) {', '.join(missing)}")
    return Trajectory(df[schema.TIME].to_numpy(float), df[schema.POSITION].to_numpy(float),
                      df[schema.QUATERNION].to_numpy(float), source=source)


def read_trajectory(path: str | Path) -> Trajectory:
    """Read a trajectory from a flight log (any format :func:`spinid.logs.read_log` reads), a
    canonical table saved by ``spinid ingest`` (.parquet) or a CSV with canonical columns."""
    from spinid.logs import read_log, read_table

    p = Path(path)
    if not p.exists():
        raise LogError(f"{p}: no such file")
    suffix = p.suffix.lower()
    if suffix == ".parquet":
        df = read_table(p)
    elif suffix == ".csv" and _has_canonical_columns(p):
        try:
            df = pd.read_csv(p, comment="#")
        except (pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise LogError(f"{p}: not a readable CSV table ({' '.join(str(exc).split())})"
                           ) from None
    else:
        df = read_log(p)
    return trajectory_from_table(df, source=str(p))


def _has_canonical_columns(path: Path) -> bool:
    """Whether a CSV's header already names the canonical time and attitude columns."""
    try:
        header = pd.read_csv(path, comment="#", nrows=0).columns
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError):
        return False                       # not a canonical CSV: read_log says what it is
    return schema.TIME in header and all(c in header for c in schema.QUATERNION)
