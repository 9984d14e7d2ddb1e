"""Gap detection, interval algebra and resampling onto the uniform time grid.

Every signal covers a set of intervals: from its first to its last sample, split wherever two
consecutive samples are further apart than ``max(max_gap_factor x median period,
min_gap_s)``. The table keeps only grid instants inside the intersection of the included
signals' intervals, so nothing is ever interpolated across a gap; each remaining interval is
one *segment*. Grid instants are ``k / rate_hz`` seconds after the log start ``t0``.
"""

from __future__ import annotations

import numpy as np

from spinid.model.rotations import slerp

Intervals = list[tuple[float, float]]


def median_period(t_s: np.ndarray) -> float:
    """Median sample period [s] (NaN for fewer than two samples)."""
    return float(np.median(np.diff(t_s))) if t_s.size > 1 else float("nan")


def mean_period(t_s: np.ndarray, max_gap_factor: float = 5.0) -> float:
    """Mean sample period [s] over the gap-free steps (steps longer than ``max_gap_factor``
    x the median are gaps and left out); NaN for fewer than two samples.

    Unlike the median, the mean of jittery stamps (a 100.8 Hz IMU stamped on a coarse
    clock alternates 9 and 11 ms steps) is the true period: rate = samples / time.
    """
    if t_s.size < 2:
        return float("nan")
    steps = np.diff(t_s)
    kept = steps[steps <= max_gap_factor * float(np.median(steps))]
    return float(kept.mean()) if kept.size else float("nan")


def coverage(t_s: np.ndarray, max_gap_factor: float, min_gap_s: float
             ) -> tuple[Intervals, Intervals]:
    """``(intervals, gaps)`` of a sorted, duplicate-free time vector [s]."""
    if t_s.size < 2:
        return [], []
    threshold = max(max_gap_factor * median_period(t_s), min_gap_s)
    jumps = np.flatnonzero(np.diff(t_s) > threshold)
    starts = np.concatenate([[0], jumps + 1])
    ends = np.concatenate([jumps, [t_s.size - 1]])
    intervals = [(float(t_s[a]), float(t_s[b])) for a, b in zip(starts, ends, strict=True)
                 if b > a]
    gaps = [(float(t_s[j]), float(t_s[j + 1])) for j in jumps]
    return intervals, gaps


def intersect(a: Intervals, b: Intervals) -> Intervals:
    """Intersection of two sorted lists of disjoint closed intervals."""
    out, i, j = [], 0, 0
    while i < len(a) and j < len(b):
        lo, hi = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if lo < hi:
            out.append((lo, hi))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


def total(intervals: Intervals) -> float:
    """Summed length [s]."""
    return float(sum(b - a for a, b in intervals))


def grid(intervals: Intervals, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Grid instants ``k / rate_hz`` inside each interval, and their interval index."""
    times, segs = [], []
    for i, (a, b) in enumerate(intervals):
        k0 = int(np.ceil(a * rate_hz - 1e-9))
        k1 = int(np.floor(b * rate_hz + 1e-9))
        if k1 >= k0:
            k = np.arange(k0, k1 + 1)
            times.append(k / rate_hz)
            segs.append(np.full(k.size, i))
    if not times:
        return np.zeros(0), np.zeros(0, dtype=int)
    return np.concatenate(times), np.concatenate(segs)


def interp_linear(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per-column linear interpolation."""
    return np.column_stack([np.interp(t, t_src, values[:, j]) for j in range(values.shape[1])])


def interp_hold(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Zero-order hold: the latest sample at or before each instant (stamps are whole
    nanoseconds, so a sample within half a nanosecond of an instant counts as at it)."""
    idx = np.clip(np.searchsorted(t_src, t + 5e-10, side="right") - 1, 0, t_src.size - 1)
    return values[idx]


#: quaternions by :func:`spinid.model.rotations.slerp` (shortest arc, sign-continuous)
INTERPOLATORS = {"linear": interp_linear, "hold": interp_hold, "slerp": slerp}
