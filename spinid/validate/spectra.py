"""Power spectral densities of a flight and their peaks (``--psd``, the reports' spectra).

A spinning vehicle's imperfections are periodic: an uncompensated IMU lever arm or an
extrinsic error, a rotor imbalance and the rotation of the command frame appear at the spin
frequency ``Omega_z / 2 pi`` (paper Sec. VI-B) or its harmonics; the rotors at their own
frequencies ``varpi_i / 2 pi``. :func:`flight_spectra` estimates, from a canonical flight
table (:mod:`spinid.logs.schema`), Welch PSDs (:func:`scipy.signal.welch`, Hann window, 50 %
overlap, linear detrend per segment, one-sided density) of

* the position-tracking error ``p - p_ref`` [m] (when the log has a reference),
* the INDI correction ``Delta f_i = u_INDI,i - u_NMPC,i`` per rotor [N] (Table II's
  ``Delta f``; when the log has both commands),
* the gyro ``omega`` [rad/s] and the accelerometer's specific force ``f`` [m/s^2],
* the estimate's world acceleration ``acc_w`` (derivative of the logged velocity) [m/s^2],

per axis in the body frame (FLU) and the world frame (z up); a vector is rotated with the
logged attitude ``q_wb``: ``x_w = R(q_wb) x_b``. The frames matter: a lever arm ``r`` of the
odometry's reference point adds ``R (omega x (omega x r))`` to the estimate's acceleration,
a constant in the body frame and a rotation at the heading rate in the world frame.

Markers: the steady spin frequency over the analysed window (:func:`spin_frequency`: the
heading rotation rate, ``Omega_z / 2 pi`` when level), its 2nd and 3rd harmonics, and each
rotor's mean speed over ``2 pi`` (rotor frequencies above the Nyquist frequency are marked
where they alias to, and say so). The peak table lists, per signal and axis, the local maxima
of the PSD at least :func:`peak_threshold` times their local floor (:func:`local_floor`: the
median of the PSD within :data:`FLOOR_HALF_WIDTH_HZ`, the peak's own
:data:`PEAK_HALF_WIDTH_BINS` bins left out), strongest first, with the nearest marker.
Spectra are computed on every gap-free segment long enough for one Welch segment and averaged
weighted by their number of Welch segments.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from spinid.errors import LogError
from spinid.identify.regression import segment_slices
from spinid.logs import schema as S
from spinid.model.rotations import rotate_body_to_world, rotate_world_to_body, yaw_of

#: default Welch segment length [s] (frequency resolution 1 / SEGMENT_S)
SEGMENT_S = 8.0
#: a peak must be at least this many times its local floor to be listed, and significant:
#: see :func:`peak_threshold`
PEAK_RATIO = 3.0
#: false-alarm probability of the peak list per spectrum axis (Bonferroni over its bins)
FALSE_ALARM = 0.01
#: half width of the band whose median is a peak's local floor [Hz]; at least
#: FLOOR_MIN_BINS bins. Narrow, so that a broad rise (a loop's resonance) is floor, not peak
FLOOR_HALF_WIDTH_HZ = 0.5
FLOOR_MIN_BINS = 8
#: bins either side of a peak left out of its floor (the Hann window's main lobe: +- 2 bins)
PEAK_HALF_WIDTH_BINS = 2
#: peaks listed per signal and axis
PEAKS_PER_AXIS = 3
#: frequencies below this many bins are drift, not peaks (linear detrend leaves some)
MIN_PEAK_BIN = 2


@dataclass(frozen=True)
class Marker:
    """A frequency of interest [Hz]: ``spin``, ``2x spin``, ``3x spin``, ``rotor i``."""

    label: str
    f_hz: float
    note: str = ""


@dataclass(frozen=True)
class Spectrum:
    """One signal's PSD per axis in one frame.

    Attributes
    ----------
    signal : ``position_error``, ``indi_correction``, ``gyro``, ``accelerometer`` or
        ``acceleration``
    frame : ``world``, ``body`` or ``rotor`` (the INDI correction, one column per rotor)
    unit : unit of the signal (the PSD is in ``unit^2/Hz``)
    axes : axis labels (``x, y, z`` or ``rotor 1..n``)
    f_hz : (m,) frequencies [Hz]
    psd : (m, len(axes)) one-sided power spectral density [unit^2/Hz]
    """

    signal: str
    frame: str
    unit: str
    axes: tuple[str, ...]
    f_hz: np.ndarray
    psd: np.ndarray

    @property
    def key(self) -> str:
        """``<signal>_<frame>``, e.g. ``acceleration_world``."""
        return f"{self.signal}_{self.frame}"


@dataclass(frozen=True)
class Peak:
    """One row of the peak table."""

    signal: str
    frame: str
    axis: str
    f_hz: float
    psd: float
    unit: str
    ratio_to_floor: float
    marker: str
    marker_f_hz: float

    def as_dict(self) -> dict:
        """The entry of ``--json``'s ``psd.peaks``."""
        return {"signal": self.signal, "frame": self.frame, "axis": self.axis,
                "f_hz": self.f_hz, "psd": self.psd, "psd_unit": psd_unit(self.unit),
                "ratio_to_floor": self.ratio_to_floor, "nearest_marker": self.marker,
                "marker_f_hz": self.marker_f_hz}


@dataclass(frozen=True)
class FlightSpectra:
    """The spectra, markers and peaks of one log (:func:`flight_spectra`)."""

    source: str
    window_s: tuple[float, float]
    fs_hz: float
    resolution_hz: float
    n_segments: int
    threshold: float
    spectra: tuple[Spectrum, ...]
    markers: tuple[Marker, ...]
    peaks: tuple[Peak, ...]
    notes: tuple[str, ...] = field(default=())

    def spectrum(self, signal: str, frame: str) -> Spectrum:
        """The spectrum of ``signal`` in ``frame``.

        Raises
        ------
        KeyError
            If the log did not provide it.
        """
        for s in self.spectra:
            if s.signal == signal and s.frame == frame:
                return s
        raise KeyError(f"{self.source}: no {signal} spectrum in the {frame} frame")

    def peak_frame(self) -> pd.DataFrame:
        """The peak table as a DataFrame (one row per :class:`Peak`)."""
        return pd.DataFrame([p.as_dict() for p in self.peaks],
                            columns=["signal", "frame", "axis", "f_hz", "psd", "psd_unit",
                                     "ratio_to_floor", "nearest_marker", "marker_f_hz"])

    def as_dict(self) -> dict:
        """``--json``'s ``psd`` entry of one log (peaks and markers; not the spectra)."""
        return {"log": self.source, "window_s": list(self.window_s), "fs_hz": self.fs_hz,
                "resolution_hz": self.resolution_hz, "welch_segments": self.n_segments,
                "peak_threshold": self.threshold,
                "markers": [{"label": m.label, "f_hz": m.f_hz, "note": m.note}
                            for m in self.markers],
                "peaks": [p.as_dict() for p in self.peaks], "notes": list(self.notes)}

    def text(self) -> str:
        """The peak table as text (what ``--psd`` prints)."""
        head = (f"{self.source}: PSD {self.window_s[0]:.2f}-{self.window_s[1]:.2f} s, "
                f"{self.fs_hz:g} Hz, resolution {self.resolution_hz:.3g} Hz "
                f"({self.n_segments} Welch segments), peaks >= {self.threshold:.3g} x the local "
                "floor; markers "
                + ", ".join(f"{m.label} {m.f_hz:.3f} Hz{f' ({m.note})' if m.note else ''}"
                            for m in self.markers))
        lines = [head, f"  {'signal':<24}{'axis':<9}{'f [Hz]':>9}{'PSD':>11}  {'unit':<14}"
                       f"  {'/floor':>8}  nearest marker"]
        for p in self.peaks:
            lines.append(f"  {p.signal + ' (' + p.frame + ')':<24}{p.axis:<9}{p.f_hz:>9.3f}"
                         f"{p.psd:>11.3g}  {psd_unit(p.unit):<14}{p.ratio_to_floor:>8.1f}  "
                         f"{p.marker} ({p.marker_f_hz:.3f} Hz, "
                         f"{p.f_hz - p.marker_f_hz:+.3f})")
        if not self.peaks:
            lines.append(f"  no peak above {self.threshold:.3g} x its local floor")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def psd_unit(unit: str) -> str:
    """Unit of the PSD of a signal in ``unit``: ``m^2/Hz``, ``(m/s^2)^2/Hz``."""
    return f"({unit})^2/Hz" if "/" in unit else f"{unit}^2/Hz"


def _block(table: pd.DataFrame, cols: Sequence[str]) -> np.ndarray | None:
    return table[list(cols)].to_numpy(dtype=float) if set(cols) <= set(table.columns) else None


def _signals(table: pd.DataFrame) -> tuple[list[tuple[str, str, str, tuple, np.ndarray]],
                                           list[str]]:
    """``(signal, frame, unit, axes, (n, k) array)`` of every spectrum the table provides."""
    xyz = ("x", "y", "z")
    q = _block(table, S.QUATERNION)
    out, notes = [], []

    def vector(name: str, unit: str, values: np.ndarray, frame: str) -> None:
        if q is None:
            out.append((name, frame, unit, xyz, values))
            notes.append(f"{name}: no attitude quaternion, {frame} frame only")
            return
        other = rotate_world_to_body(q, values) if frame == "world" else \
            rotate_body_to_world(q, values)
        body, world = (values, other) if frame == "body" else (other, values)
        out.extend([(name, "world", unit, xyz, world), (name, "body", unit, xyz, body)])

    p, p_ref = _block(table, S.POSITION), _block(table, S.REFERENCE_POSITION)
    if p is not None and p_ref is not None:
        vector("position_error", "m", p - p_ref, "world")
    else:
        notes.append("position_error: no position or no logged reference")
    n = S.count_rotors(table.columns, "thrust_cmd_")
    u_indi, u_nmpc = _block(table, S.thrust_command(n)), _block(table, S.nmpc_command(n))
    if n and u_indi is not None and u_nmpc is not None:
        out.append(("indi_correction", "rotor", "N",
                    tuple(f"rotor {i}" for i in range(1, n + 1)), u_indi - u_nmpc))
    else:
        notes.append("indi_correction: no logged NMPC and INDI thrust commands")
    for name, cols, unit, frame in (("gyro", S.ANGULAR_RATE, "rad/s", "body"),
                                    ("accelerometer", S.SPECIFIC_FORCE, "m/s^2", "body"),
                                    ("acceleration", S.ACCELERATION, "m/s^2", "world")):
        values = _block(table, cols)
        if values is None:
            notes.append(f"{name}: no {cols[0][:-7]}* columns")
        else:
            vector(name, unit, values, frame)
    return out, notes


def _welch(x: np.ndarray, slices: list[slice], fs: float, nperseg: int
           ) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD of the columns of ``x`` averaged over ``slices`` (weights: their number of
    Welch segments). NaN samples (none in a canonical table) are replaced by the column mean
    of their slice."""
    from scipy.signal import welch

    total, weight = None, 0
    f = None
    for sl in slices:
        seg = x[sl]
        if not np.isfinite(seg).all():
            mean = np.nanmean(np.where(np.isfinite(seg), seg, np.nan), axis=0)
            seg = np.where(np.isfinite(seg), seg, np.nan_to_num(mean))
        f, pxx = welch(seg, fs=fs, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
                       detrend="linear", scaling="density", axis=0)
        w = 1 + (seg.shape[0] - nperseg) // (nperseg - nperseg // 2)
        total = pxx * w if total is None else total + pxx * w
        weight += w
    return f, total / weight


def spin_frequency(table: pd.DataFrame, rows: np.ndarray) -> float | None:
    """Steady spin frequency [Hz] over ``rows``: the heading rotation rate (least-squares
    slope of the unwrapped yaw of ``q_wb``) over ``2 pi``; ``|mean omega_b_z| / 2 pi`` without
    an attitude (the same when level); ``None`` with neither."""
    if set(S.QUATERNION) <= set(table.columns):
        t = table[S.TIME].to_numpy(dtype=float)[rows]
        yaw = np.unwrap(yaw_of(table[S.QUATERNION].to_numpy(dtype=float)[rows]))
        return abs(float(np.polyfit(t - t[0], yaw, 1)[0])) / (2 * np.pi)
    if S.ANGULAR_RATE[2] in table.columns:
        return abs(float(np.nanmean(table[S.ANGULAR_RATE[2]].to_numpy()[rows]))) / (2 * np.pi)
    return None


def _markers(table: pd.DataFrame, rows: np.ndarray, fs: float) -> list[Marker]:
    out = []
    spin = spin_frequency(table, rows)
    if spin is not None:
        out += [Marker("spin", spin), Marker("2x spin", 2 * spin), Marker("3x spin", 3 * spin)]
    nyq = fs / 2
    for i in range(1, S.count_rotors(table.columns) + 1):
        f = float(np.nanmean(table[S.rotor_speed(i)[-1]].to_numpy()[rows])) / (2 * np.pi)
        alias = abs(f - fs * round(f / fs))
        out.append(Marker(f"rotor {i}", alias, "" if f <= nyq else
                          f"{f:.1f} Hz above the {nyq:g} Hz Nyquist frequency, aliased"))
    return out


def local_floor(psd: np.ndarray, k, df_hz: float) -> np.ndarray:
    """Local floor of a PSD at bin(s) ``k``: the median over ``+- FLOOR_HALF_WIDTH_HZ`` (at
    least ``FLOOR_MIN_BINS`` bins; fewer at the ends of the spectrum) with the bins within
    ``PEAK_HALF_WIDTH_BINS`` of ``k`` left out (module docstring).

    Parameters
    ----------
    psd : (m,) or (m, c) PSD
    k : int or (p,) ints, bins
    df_hz : bin width [Hz]

    Returns
    -------
    (c,) floors at an int ``k``, (p, c) at an array
    """
    psd = psd.reshape(psd.shape[0], -1)
    half = max(int(round(FLOOR_HALF_WIDTH_HZ / df_hz)), FLOOR_MIN_BINS)
    ks = np.atleast_1d(np.asarray(k, dtype=np.int64))
    offsets = np.r_[-half:-PEAK_HALF_WIDTH_BINS, PEAK_HALF_WIDTH_BINS + 1:half + 1]
    idx = ks[:, None] + offsets[None, :]
    inside = (idx >= 0) & (idx < psd.shape[0])
    band = np.where(inside[:, :, None], psd[np.clip(idx, 0, psd.shape[0] - 1)], np.nan)
    floors = np.nanmedian(band, axis=1) if band.shape[1] else np.full((ks.size, psd.shape[1]),
                                                                         np.nan)
    return floors[0] if np.ndim(k) == 0 else floors


def ratio_to_floor(spec: Spectrum, f_hz: float) -> np.ndarray:
    """PSD over its :func:`local_floor` at the bin nearest ``f_hz``, per axis."""
    k = int(np.argmin(np.abs(spec.f_hz - f_hz)))
    df = float(spec.f_hz[1] - spec.f_hz[0])
    return spec.psd[k] / local_floor(spec.psd, k, df)


def peak_threshold(n_segments: int, n_bins: int) -> float:
    """Smallest listed ratio of a peak to its local floor: :data:`PEAK_RATIO`, or more when
    few Welch segments are averaged.

    Without a line, a bin of a Welch PSD averaging ``K`` segments scatters like
    ``chi^2_nu / nu`` around the true density. Half-overlapping segments are dependent and
    the floor (a median of a few bins) scatters too, so ``nu = K`` (not the ``2K`` of
    independent segments); the threshold is the ratio ``chi^2_nu`` exceeds over its median
    with probability :data:`FALSE_ALARM` ``/ n_bins``. On white noise the largest noise peak
    of a spectrum exceeds it in about 1 % of spectra (K = 3; fewer for larger K; the test
    suite checks it)."""
    from scipy.stats import chi2

    dof = max(int(n_segments), 1)
    noise = float(chi2.isf(FALSE_ALARM / max(n_bins, 1), dof) / chi2.median(dof))
    return max(PEAK_RATIO, noise)


def _peaks(spec: Spectrum, markers: Sequence[Marker], df: float, threshold: float
           ) -> list[Peak]:
    from scipy.signal import find_peaks

    out = []
    for j, axis in enumerate(spec.axes):
        p = spec.psd[:, j]
        ks = find_peaks(p)[0]
        ks = ks[ks >= MIN_PEAK_BIN]
        floor = local_floor(p, ks, df)[:, 0] if ks.size else np.empty(0)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(floor > 0, p[ks] / floor, np.inf)
        hit = ratio >= threshold
        found = list(zip(p[ks][hit].tolist(), ks[hit].tolist(), ratio[hit].tolist(),
                         strict=True))
        for power, k, r in sorted(found, reverse=True)[:PEAKS_PER_AXIS]:
            f = float(spec.f_hz[k])
            m = min(markers, key=lambda m: abs(m.f_hz - f), default=None)
            out.append(Peak(spec.signal, spec.frame, axis, f, power, spec.unit, float(r),
                            m.label if m else "-", m.f_hz if m else float("nan")))
    return out


def flight_spectra(table: pd.DataFrame, source: str, *,
                   window_s: tuple[float, float] | None = None,
                   segment_s: float = SEGMENT_S) -> FlightSpectra:
    """Welch PSDs, markers and the peak table of one canonical flight table.

    Parameters
    ----------
    table : canonical flight table (uniform ``t_s``; ``segment`` ids when it has gaps)
    source : log name for messages and the table
    window_s : (t0, t1) analysed span [s since the log start] (default: the whole log), e.g.
        ``spinid metrics``' metric window or steady-hover window
    segment_s : Welch segment length [s]; shortened to half the longest gap-free stretch of
        the window when that is shorter (resolution ``1 / segment``)

    Raises
    ------
    spinid.errors.LogError
        No time column, a window outside the log, or fewer than 64 samples in it.
    """
    if S.TIME not in table.columns:
        raise LogError(f"{source}: no {S.TIME} column, cannot compute spectra")
    t = table[S.TIME].to_numpy(dtype=float)
    t0, t1 = (float(t[0]), float(t[-1])) if window_s is None else map(float, window_s)
    rows = np.flatnonzero((t >= t0) & (t <= t1))
    if rows.size < 64:
        raise LogError(f"{source}: {rows.size} samples in {t0:g}-{t1:g} s, too few for a "
                       "spectrum (need 64)")
    fs = 1.0 / float(np.median(np.diff(t[rows])))
    stretches = segment_slices(table[S.SEGMENT].to_numpy()[rows]
                               if S.SEGMENT in table.columns else None, rows.size)
    longest = max(s.stop - s.start for s in stretches)
    nperseg = int(min(round(segment_s * fs), longest // 2 if longest >= 128 else longest))
    used = [s for s in stretches if s.stop - s.start >= nperseg]
    sub = table.iloc[rows]
    signals, notes = _signals(sub)
    markers = _markers(table, rows, fs)
    spectra = []
    for name, frame, unit, axes, values in signals:
        f, pxx = _welch(values, used, fs, nperseg)
        spectra.append(Spectrum(name, frame, unit, axes, f, pxx))
    df = fs / nperseg
    n_seg = sum(1 + (s.stop - s.start - nperseg) // (nperseg - nperseg // 2) for s in used)
    threshold = peak_threshold(n_seg, nperseg // 2 + 1)
    peaks = [pk for s in spectra for pk in _peaks(s, markers, df, threshold)]
    if len(used) < len(stretches):
        notes.append(f"{len(stretches) - len(used)} gap-free stretch(es) shorter than one "
                     f"Welch segment ({nperseg / fs:.3g} s) left out")
    return FlightSpectra(source, (float(t[rows[0]]), float(t[rows[-1]])), fs, df, n_seg,
                         threshold, tuple(spectra), tuple(markers), tuple(peaks), tuple(notes))


def fit_log_spectra(report, tables: Sequence[pd.DataFrame]) -> list[FlightSpectra]:
    """Spectra of every log of a ``spinid fit logs`` result
    (:class:`spinid.identify.pipeline.FitReport`): the spin log over its steady-hover window,
    the others whole; a log too short for a spectrum is left out."""
    out = []
    for name, tab in zip(report.logs, tables, strict=True):
        window = (report.spin.window if report.spin is not None and name == report.spin_log
                  else None)
        try:
            out.append(flight_spectra(tab, str(name), window_s=window))
        except LogError:
            continue
    return out
