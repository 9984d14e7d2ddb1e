"""Min/max-per-bucket decimation of long time series for display (numpy only).

A 1 h flight at 500 Hz has 1.8 million samples per signal; a figure 1000 pixels wide shows at
most 1000 distinct x positions. :func:`minmax` splits a series into ``buckets`` runs of equal
sample count (on the uniform grid of a canonical table: equal time) and keeps, from each, the
sample with the smallest and the one with the largest value, in time order, plus the first and
last sample, so every peak and trough wider than nothing survives at its exact time and
value: the drawn envelope is the full-rate envelope. A NaN inside a bucket (a gap marker
between logs or segments) is kept too, so lines stay broken across gaps.
"""

from __future__ import annotations

import numpy as np

#: default number of buckets per series (about one per pixel of a report-width figure)
BUCKETS = 1200


def _first_per_bucket(mask: np.ndarray, bucket: np.ndarray) -> np.ndarray:
    """Index of the first ``True`` of ``mask`` in each bucket that has one."""
    idx = np.flatnonzero(mask)
    _, first = np.unique(bucket[idx], return_index=True)
    return idx[first]


def keep_indices(y: np.ndarray, buckets: int = BUCKETS) -> np.ndarray:
    """Sorted indices of the samples of ``y`` that :func:`minmax` keeps.

    Parameters
    ----------
    y : (n,) array
        Values (NaN allowed).
    buckets : int
        Number of equal-count buckets; ``<= 0`` or ``n <= 2 buckets`` keeps everything.
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    if buckets <= 0 or n <= 2 * buckets:
        return np.arange(n)
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    bucket = np.repeat(np.arange(buckets), np.diff(edges))
    finite = np.isfinite(y)
    lo = np.fmin.reduceat(np.where(finite, y, np.inf), edges[:-1])
    hi = np.fmax.reduceat(np.where(finite, y, -np.inf), edges[:-1])
    keep = [np.array([0, n - 1]),
            _first_per_bucket(finite & (y == lo[bucket]), bucket),
            _first_per_bucket(finite & (y == hi[bucket]), bucket),
            _first_per_bucket(~finite, bucket)]
    return np.unique(np.concatenate(keep))


def minmax(x: np.ndarray, y: np.ndarray, buckets: int = BUCKETS,
           breaks: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(x, y)`` reduced to each bucket's minimum and maximum (module docstring).

    ``breaks`` are indices where a new gap-free segment starts: the samples either side are
    kept and a NaN row between them breaks the drawn line (cheaper than NaN rows inserted
    into the full-rate arrays).

    Examples
    --------
    >>> t = np.arange(10_000) * 0.002
    >>> y = np.sin(t); y[4321] = 50.0
    >>> td, yd = minmax(t, y, buckets=100)
    >>> len(td) <= 302 and 50.0 in yd
    True
    """
    keep = keep_indices(y, buckets)
    if breaks is None or not len(breaks):
        return np.asarray(x)[keep], np.asarray(y)[keep]
    breaks = np.asarray(breaks, dtype=np.int64)
    keep = np.union1d(keep, np.r_[breaks, breaks - 1])
    at = np.searchsorted(keep, breaks)
    return (np.insert(np.asarray(x, dtype=float)[keep], at, np.nan),
            np.insert(np.asarray(y, dtype=float)[keep], at, np.nan))


def keep_rows(*arrays: np.ndarray, buckets: int = BUCKETS) -> np.ndarray:
    """Sorted row indices that keep every column's :func:`keep_indices` (the union): rows of
    several series on one time base, e.g. for a static figure of them all."""
    cols = [c for a in arrays for c in np.asarray(a, dtype=float).reshape(len(a), -1).T]
    if not cols:
        return np.arange(0)
    return np.unique(np.concatenate([keep_indices(c, buckets) for c in cols]))
