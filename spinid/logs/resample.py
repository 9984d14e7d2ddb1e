"""Gap detection, interval algebra and resampling onto the uniform time grid.

Every signal covers a set of intervals: from its first to its last sample, split wherever two
consecutive samples are further apart than ``max(max_gap_factor x median period,
min_gap_s)``. The table keeps only grid instants inside the intersection of the included
signals' intervals, so nothing is ever interpolated across a gap; each remaining interval is
one *segment*. Grid instants are ``k / rate_hz`` seconds after the log start ``t0``.
"""

from __future__ import annotations

import numpy as np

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


def continuous_sign(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs (in place) so consecutive samples lie in the same hemisphere
    (the first sample with ``w >= 0``); rotations are unchanged, the series stays smooth."""
    if q.shape[0] == 0:
        return q
    negative = np.concatenate([[q[0, 0] < 0], np.einsum("ij,ij->i", q[1:], q[:-1]) < 0])
    flip = np.cumsum(negative) % 2 == 1          # odd number of sign changes so far
    q[flip] *= -1.0
    return q


def interp_slerp(t_src: np.ndarray, q_wxyz: np.ndarray, t: np.ndarray,
                 block: int = 1 << 16) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions ``[w, x, y, z]`` (shortest arc,
    constant angular rate between samples; instants outside ``t_src`` are clamped).
    Evaluated ``block`` instants at a time to bound temporary memory."""
    out = np.empty((t.size, 4))
    for a in range(0, t.size, block):
        tt = np.clip(t[a:a + block], t_src[0], t_src[-1])
        i = np.clip(np.searchsorted(t_src, tt, side="right") - 1, 0, t_src.size - 2)
        u = ((tt - t_src[i]) / (t_src[i + 1] - t_src[i]))[:, None]
        q0, q1 = q_wxyz[i], q_wxyz[i + 1]
        dot = np.einsum("ij,ij->i", q0, q1)[:, None]
        q1 = np.where(dot < 0, -q1, q1)
        theta = np.arccos(np.clip(np.abs(dot), 0.0, 1.0))
        sin = np.sin(theta)
        tiny = sin < 1e-9
        safe = np.where(tiny, 1.0, sin)
        q = np.where(tiny, 1.0 - u, np.sin((1.0 - u) * theta) / safe) * q0
        q += np.where(tiny, u, np.sin(u * theta) / safe) * q1
        out[a:a + block] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return continuous_sign(out)


INTERPOLATORS = {"linear": interp_linear, "hold": interp_hold, "slerp": interp_slerp}
