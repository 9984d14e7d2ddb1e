"""Which samples a fit uses: airborne, away from segment edges, sufficiently excited.

The paper fits "flight segments with sufficient translational and rotational excitation"
(Sec. IV-B). :func:`select_excited` cuts every gap-free segment into blocks (2 s by
default) and keeps the airborne blocks whose body speed or body-rate variation is large
enough. When no block qualifies (e.g. a hover-only log) it falls back to all usable samples
and says so; :mod:`spinid.identify.identifiability` then reports which parameter groups
those samples cannot determine, instead of returning numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from spinid.errors import IdentificationError
from spinid.identify.data import SEGMENT_STRIDE, FlightData, table_source
from spinid.identify.regression import segment_slices


@dataclass(frozen=True)
class Selection:
    """Samples chosen for a fit and a sentence describing the choice."""

    mask: np.ndarray
    n_usable: int
    windows: tuple[tuple[float, float], ...]
    note: str

    @property
    def n_selected(self) -> int:
        """Number of selected samples."""
        return int(self.mask.sum())


def airborne(sum_sq: np.ndarray, ratio: float = 0.2) -> np.ndarray:
    """Samples of one log whose ``sum_i varpi_i^2`` exceeds ``ratio`` times its typical
    in-flight value: the median over samples with the motors clearly running (above 5 % of
    the 99th percentile, which leaves out ground idle). Non-finite -> False."""
    finite = np.isfinite(sum_sq)
    if not finite.any():
        return finite
    vals = sum_sq[finite]
    running = vals[vals > 0.05 * np.percentile(vals, 99)]
    ref = float(np.median(running)) if running.size else 0.0
    return finite & (np.where(finite, sum_sq, 0.0) > ratio * ref)


def usable_mask(data: FlightData, *, edge_s: float = 0.1,
                activity: np.ndarray | None = None, airborne_ratio: float = 0.2) -> np.ndarray:
    """Finite samples at least ``edge_s`` from a segment edge (where the smoothing
    differentiator is one-sided) and, when rotor speeds are logged, :func:`airborne` (judged
    per log, so a slow log next to an aggressive one keeps its hover samples).

    ``activity`` (n,) replaces ``sum_i varpi_i^2`` in :func:`airborne` for logs without
    rotor speeds (e.g. the sum of squared normalised motor commands), with ``airborne_ratio``
    for :func:`airborne`. Velocity must be finite only when the logs have one.
    """
    ok = np.all(np.isfinite(data.omega), 1) & np.all(np.isfinite(data.q), 1)
    if data.has_velocity:
        ok &= np.all(np.isfinite(data.v_body), 1)
    for sl in segment_slices(data.segment, data.n):
        t = data.t[sl]
        if t.size:
            ok[sl] &= (t >= t[0] + edge_s) & (t <= t[-1] - edge_s)
    sq = np.sum(data.rotor_speed**2, axis=1) if data.rotor_speed is not None else activity
    if sq is not None:
        log = data.segment // SEGMENT_STRIDE
        for k in np.unique(log):
            rows = log == k
            ok[rows] &= airborne(sq[rows], airborne_ratio)
    return ok


def refuse_empty_logs(data: FlightData, usable: np.ndarray, tables: Sequence) -> None:
    """Refuse, naming it, the first of ``tables`` (the logs ``data`` was built from, in
    order) that contributes no usable sample: a log counted without a sample would be
    reported as used.

    Raises
    ------
    IdentificationError
    """
    counts = np.bincount((data.segment // SEGMENT_STRIDE)[usable], minlength=len(tables))
    for k, tab in enumerate(tables):
        if counts[k] == 0:
            raise IdentificationError(
                f"{table_source(tab, k)}: no usable sample (finite attitude, rate and "
                "velocity, airborne, away from segment edges); leave this log out")


def _windows(data: FlightData, mask: np.ndarray) -> tuple[tuple[float, float], ...]:
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return ()
    t = data.t
    breaks = np.flatnonzero((np.diff(idx) > 1) | (np.diff(data.segment[idx]) != 0))
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    return tuple((float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True))


def select_excited(data: FlightData, usable: np.ndarray, *, block_s: float = 2.0,
                   min_speed_mps: float = 1.0, min_rate_radps: float = 0.5) -> Selection:
    """Usable samples in blocks with RMS body speed >= ``min_speed_mps`` or RMS deviation of
    the body rate from its block mean >= ``min_rate_radps``; all usable samples if none."""
    keep = np.zeros(data.n, bool)
    has_velocity = data.has_velocity          # a scan of the whole log: once, not per block
    for sl in segment_slices(data.segment, data.n):
        t = data.t[sl]
        if t.size == 0:
            continue
        block = np.floor((t - t[0]) / block_s).astype(int)
        for b in np.unique(block):
            rows = np.flatnonzero(block == b) + sl.start
            rows = rows[usable[rows]]
            if rows.size < 10:
                continue
            speed = (np.sqrt(np.mean(np.sum(data.v_body[rows] ** 2, 1))) if has_velocity
                     else 0.0)
            w = data.omega[rows]
            rate = np.sqrt(np.mean(np.sum((w - w.mean(0)) ** 2, 1)))
            if speed >= min_speed_mps or rate >= min_rate_radps:
                keep[rows] = True
    n_usable = int(usable.sum())
    if keep.any():
        note = (f"{int(keep.sum())} of {n_usable} usable samples in {block_s:g} s blocks with "
                f"RMS speed >= {min_speed_mps:g} m/s or rate variation >= "
                f"{min_rate_radps:g} rad/s")
        return Selection(keep, n_usable, _windows(data, keep), note)
    note = (f"no {block_s:g} s block has RMS speed >= {min_speed_mps:g} m/s or rate variation "
            f">= {min_rate_radps:g} rad/s; using all {n_usable} usable samples")
    return Selection(usable.copy(), n_usable, _windows(data, usable), note)
