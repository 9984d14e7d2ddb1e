"""Reference trajectories (world frame, z up): hover, 3-D lemniscate, gate course, passage.

Every trajectory samples position, velocity and acceleration at any times (vectorised) and
states its default duration and the window over which tracking metrics are taken:

* ``hover``: a fixed point 1 m up; metrics over the whole run.
* ``lemniscate``: the paper's figure-eight (Fig. 7 A2): ``x = 5 sin th``,
  ``y = 6 sin th cos th``, ``z = 1 + 0.2 sin th``, a 10 m x 6 m footprint between 0.8 m and
  1.2 m; metrics after the speed ramp.
* ``gates``: a closed course through the gates of :data:`GATES_M` (periodic cubic spline
  through the gate centres, chord-length parameter; peak acceleration 5.1 m/s^2 at 5 m/s),
  same timing law as the lemniscate.
* ``passage``: the confined-passage run of Sec. VI-D: a straight 4.8 m tunnel (0.8 m wide,
  1.2 m high, centre line ``y = 0, z = 0.6 m``, entry at ``x = 0``) crossed at the reference
  speed, reached and left with a smooth acceleration whose peak is 4.5 m/s^2.

Closed paths are flown at a constant phase rate ``th_dot`` (after a smoothstep ramp) chosen so
that the *peak* path speed equals the reference speed, the usual timing of agile
figure-eight benchmarks: the lemniscate's speed then varies between 0.45 v and v (peak at the
crossing) and its peak acceleration is about 0.21 v^2 [m/s^2] (5.2 m/s^2 at 5 m/s). A
constant-speed timing of the same curve would need 27 m/s^2 at 5 m/s in its 0.9 m-radius
shoulders, beyond the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from spinid.errors import SpinidError

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline

TRAJECTORIES = ("hover", "lemniscate", "gates", "passage")
HOVER_POSITION_M = (0.0, 0.0, 1.0)
PASSAGE = {"length_m": 4.8, "width_m": 0.8, "height_m": 1.2, "max_accel_mps2": 4.5}
#: gate centres [m]: six gates around a 12 m course, alternately 6.3 m and 5.7 m out
GATES_M = tuple((r * math.cos(a), r * math.sin(a), h) for r, a, h in zip(
    (6.3, 5.7, 6.3, 5.7, 6.3, 5.7), np.radians((0, 60, 120, 180, 240, 300)),
    (1.0, 1.4, 0.9, 1.3, 1.0, 1.4), strict=True))


@dataclass(frozen=True)
class Reference:
    """Sampled reference: ``(n, 3)`` position [m], velocity [m/s], acceleration [m/s^2]."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class Trajectory:
    """Base class: :meth:`sample` plus the default duration and the metric window."""

    name = "trajectory"
    duration_s: float
    metric_start_s: float = 0.0

    def sample(self, t_s) -> Reference:
        """Reference at times ``t_s`` (any shape ``(n,)``)."""
        raise NotImplementedError


@dataclass
class Hover(Trajectory):
    """Hold a fixed position."""

    position_m: tuple[float, float, float] = HOVER_POSITION_M
    duration_s: float = 20.0
    name = "hover"

    def sample(self, t_s) -> Reference:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        p = np.broadcast_to(np.asarray(self.position_m, float), (t.size, 3)).copy()
        return Reference(p, np.zeros_like(p), np.zeros_like(p))


@dataclass
class _ClosedPath:
    """A periodic path ``P(theta)``, ``theta`` in ``[0, period)``, with two derivatives."""

    period: float

    def derivs(self, th: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    @property
    def max_rate_m(self) -> float:
        """``max |P'(theta)|`` [m per unit theta]."""
        th = np.linspace(0.0, self.period, 20001)
        return float(np.max(np.linalg.norm(self.derivs(th)[1], axis=1)))

    def at(self, th: np.ndarray, th_dot: np.ndarray, th_ddot: np.ndarray) -> Reference:
        """``p = P``, ``v = P' th_dot``, ``a = P'' th_dot^2 + P' th_ddot``."""
        P, dP, ddP = self.derivs(th)
        return Reference(P, dP * th_dot[:, None],
                         ddP * (th_dot**2)[:, None] + dP * th_ddot[:, None])


@dataclass
class _Lemniscate(_ClosedPath):
    half_x_m: float = 5.0
    y_scale_m: float = 6.0
    z_mid_m: float = 1.0
    z_amp_m: float = 0.2

    def derivs(self, th):
        s, c = np.sin(th), np.cos(th)
        s2, c2 = np.sin(2 * th), np.cos(2 * th)
        A, B, zm, za = self.half_x_m, self.y_scale_m, self.z_mid_m, self.z_amp_m
        P = np.column_stack([A * s, 0.5 * B * s2, zm + za * s])
        dP = np.column_stack([A * c, B * c2, za * c])
        ddP = np.column_stack([-A * s, -2 * B * s2, -za * s])
        return P, dP, ddP


@dataclass
class _SplineLoop(_ClosedPath):
    points: tuple = GATES_M
    spline: CubicSpline = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from scipy.interpolate import CubicSpline  # only the gate loop needs it

        pts = np.asarray(self.points, float)
        closed = np.vstack([pts, pts[:1]])
        knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0),
                                                                axis=1))])
        self.spline = CubicSpline(knots, closed, bc_type="periodic")
        self.period = float(knots[-1])

    def derivs(self, th):
        th = np.mod(th, self.period)
        return self.spline(th), self.spline(th, 1), self.spline(th, 2)


def _ramp(t: np.ndarray, rate: float, ramp_s: float) -> tuple[np.ndarray, ...]:
    """Phase, rate and rate derivative of a smoothstep ramp to ``rate`` over ``ramp_s``."""
    tau = np.clip(t / ramp_s, 0.0, 1.0)
    th = np.where(t < ramp_s, rate * ramp_s * (tau**3 - 0.5 * tau**4),
                  rate * ramp_s * 0.5 + rate * (t - ramp_s))
    th_dot = rate * (3 * tau**2 - 2 * tau**3)
    th_ddot = np.where(t < ramp_s, rate / ramp_s * 6 * tau * (1 - tau), 0.0)
    return th, th_dot, th_ddot


@dataclass
class PathTrajectory(Trajectory):
    """A closed path at a constant phase rate (after a smooth ramp of ``ramp_s``), chosen so
    that the peak path speed equals ``speed_mps``."""

    path: _ClosedPath
    speed_mps: float
    ramp_s: float
    duration_s: float = 0.0
    name: str = "path"

    def __post_init__(self) -> None:
        self.rate = self.speed_mps / self.path.max_rate_m
        if not self.duration_s:
            self.duration_s = self.ramp_s + self.lap_time_s

    @property
    def metric_start_s(self) -> float:      # type: ignore[override]
        return self.ramp_s

    @property
    def lap_time_s(self) -> float:
        """Time for one lap at full rate."""
        return self.path.period / self.rate

    def sample(self, t_s) -> Reference:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        return self.path.at(*_ramp(t, self.rate, self.ramp_s))


@dataclass
class Passage(Trajectory):
    """Straight flight along +x through the confined passage; rest -> speed -> rest."""

    speed_mps: float = 3.0
    max_accel_mps2: float = PASSAGE["max_accel_mps2"]
    length_m: float = PASSAGE["length_m"]
    height_m: float = 0.6
    hold_s: float = 1.0
    name = "passage"

    def __post_init__(self) -> None:
        self.accel_s = 2.0 * self.speed_mps / self.max_accel_mps2   # sin^2 pulse, mean a/2
        self.accel_dist_m = 0.5 * self.speed_mps * self.accel_s
        self.cruise_s = (self.length_m + 2.0) / self.speed_mps      # 1 m margin either side
        self.start_x_m = -1.0 - self.accel_dist_m
        self.duration_s = 2 * self.hold_s + 2 * self.accel_s + self.cruise_s + 2.0

    def _profile(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        V, Ta, Tc, h = self.speed_mps, self.accel_s, self.cruise_s, self.hold_s
        am = self.max_accel_mps2
        t1, t2, t3 = h + Ta, h + Ta + Tc, h + 2 * Ta + Tc

        def pulse(tt):    # position, speed, accel of the sin^2 acceleration pulse from rest
            w = math.pi / Ta
            acc = am * np.sin(w * tt) ** 2
            vel = am * (0.5 * tt - np.sin(2 * w * tt) / (4 * w))
            pos = am * (0.25 * tt**2 + (np.cos(2 * w * tt) - 1) / (8 * w**2))
            return pos, vel, acc

        s = np.zeros_like(t)
        v = np.zeros_like(t)
        a = np.zeros_like(t)
        m = (t >= h) & (t < t1)
        s[m], v[m], a[m] = pulse(t[m] - h)
        m = (t >= t1) & (t < t2)
        s[m], v[m] = self.accel_dist_m + V * (t[m] - t1), V
        m = (t >= t2) & (t < t3)
        ps, vs, acs = pulse(t[m] - t2)
        s[m], v[m], a[m] = self.accel_dist_m + V * Tc + V * (t[m] - t2) - ps, V - vs, -acs
        m = t >= t3
        s[m] = 2 * self.accel_dist_m + V * Tc
        return s, v, a

    def sample(self, t_s) -> Reference:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        s, v, a = self._profile(t)
        z = np.zeros_like(t)
        p = np.column_stack([self.start_x_m + s, z, z + self.height_m])
        return Reference(p, np.column_stack([v, z, z]), np.column_stack([a, z, z]))


def make_trajectory(name: str, speed_mps: float = 2.0,
                    duration_s: float | None = None) -> Trajectory:
    """Build a named trajectory; ``duration_s=None`` gives its default length.

    Lemniscate and gates default to the ramp plus one lap at speed (the ramp lasts
    ``max(2, v)`` s, peak ramp acceleration ``1.5 v / T <= 1.5 m/s^2``).
    """
    if name not in TRAJECTORIES:
        raise SpinidError(f"unknown trajectory {name!r} (choose {', '.join(TRAJECTORIES)})")
    if name != "hover" and not (math.isfinite(speed_mps) and 0.0 < speed_mps <= 10.0):
        raise SpinidError(f"reference speed must lie in (0, 10] m/s (got {speed_mps})")
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        raise SpinidError(f"duration must be a positive number of seconds (got {duration_s})")
    if name == "hover":
        traj: Trajectory = Hover()
    elif name == "passage":
        traj = Passage(speed_mps=speed_mps)
    else:
        path = _Lemniscate(period=2 * math.pi) if name == "lemniscate" else _SplineLoop(0.0)
        traj = PathTrajectory(path, speed_mps, ramp_s=max(2.0, speed_mps), name=name)
    if duration_s is not None:
        traj.duration_s = float(duration_s)
    return traj


#: a logged reference within this distance of one of the closed paths lies on it [m]
PATH_MATCH_M = 0.02
#: points per sampled closed path of :func:`nominal_path_speed`
_PATH_SAMPLES = 20001


def _closed_paths() -> dict[str, _ClosedPath]:
    return {"lemniscate": _Lemniscate(period=2 * math.pi), "gates": _SplineLoop(0.0)}


def nominal_path_speed(position: np.ndarray, speed: np.ndarray,
                       tolerance_m: float = PATH_MATCH_M) -> tuple[str, float] | None:
    """The trajectory and nominal (peak) speed of a logged reference flown on one of this
    module's closed paths, or ``None`` when it lies on none of them.

    A closed path is flown at a constant phase rate ``th_dot`` chosen so that the peak path
    speed is the nominal speed ``v = th_dot max|P'|`` (module docstring); a short log may
    never reach the peak (the lemniscate's speed varies between 0.45 v and v). Each sample
    ``(p, |v_ref|)`` with ``p`` within ``tolerance_m`` of the path gives
    ``v = |v_ref| max|P'| / |P'(th(p))|`` at its nearest path point; the median over the
    given samples is returned (pass the samples after the speed ramp).

    Parameters
    ----------
    position : (n, 3) array
        Reference positions [m, world z up].
    speed : (n,) array
        Reference speeds ``|v_ref|`` [m/s] at the same samples.
    """
    from scipy.spatial import cKDTree

    position = np.asarray(position, dtype=float)
    speed = np.asarray(speed, dtype=float)
    if position.shape[0] == 0:
        return None
    for name, path in _closed_paths().items():
        th = np.linspace(0.0, path.period, _PATH_SAMPLES)
        P, dP, _ = path.derivs(th)
        dist, idx = cKDTree(P).query(position)
        if np.max(dist) > tolerance_m:
            continue
        rate = np.linalg.norm(dP, axis=1)
        return name, float(np.median(speed * path.max_rate_m / rate[idx]))
    return None
