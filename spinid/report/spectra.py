"""The spectra section of a report: peak table and PSD figure of
:func:`spinid.validate.spectra.flight_spectra` results (drawn here, computed there)."""

from __future__ import annotations

from collections.abc import Sequence

from spinid.report import Report
from spinid.validate.spectra import FLOOR_HALF_WIDTH_HZ, FlightSpectra


def spectra_section(doc: Report, spectra: Sequence[FlightSpectra],
                    figures_for: Sequence[str] | None = None) -> None:
    """Add a "Spectra" section: per log its markers and peak table, and the interactive
    PSD grid for the logs in ``figures_for`` (all when None)."""
    if not spectra:
        return
    s0 = spectra[0]
    doc.section("Spectra", "Welch power spectral densities (Hann, 50 % overlap, linear detrend; "
                "spinid.validate.spectra) of the position-tracking error, the INDI correction "
                "u_INDI - u_NMPC per rotor, the gyro, the accelerometer and the estimate's "
                "acceleration, per axis in the world (z up) and body (FLU) frames. Vertical "
                "lines: the spin frequency (solid; the heading rotation rate), its 2nd "
                "(dashed) and 3rd (dotted) harmonics and the rotor frequencies (dash-dot, "
                "aliased when above Nyquist). A body-fixed imperfection (lever arm, "
                "extrinsic or accelerometer bias, roll/pitch residual torque) shows at the "
                "spin frequency in the world frame. Peaks are listed when they exceed their "
                f"local floor (median within +-{FLOOR_HALF_WIDTH_HZ:g} Hz) by the false-alarm "
                f"threshold (e.g. {s0.threshold:.3g} x for {s0.n_segments} Welch segments).")
    for s in spectra:
        marks = ", ".join(f"{m.label} {m.f_hz:.3f} Hz" + (f" ({m.note})" if m.note else "")
                          for m in s.markers)
        doc.text(f"**{s.source}**: {s.window_s[0]:.2f}-{s.window_s[1]:.2f} s at {s.fs_hz:g} "
                 f"Hz, resolution {s.resolution_hz:.3g} Hz, {s.n_segments} Welch segments; "
                 f"markers: {marks or 'none'}."
                 + ("" if not s.notes else " Notes: " + "; ".join(s.notes) + "."))
        frame = s.peak_frame()
        if frame.empty:
            doc.text(f"No peak above {s.threshold:.3g} x its local floor.")
        else:
            doc.table(frame, caption=f"Peaks of {s.source} (strongest first per signal and "
                      "axis; PSD in psd_unit).", float_fmt={"f_hz": "{:.3f}",
                                                            "marker_f_hz": "{:.3f}",
                                                            "ratio_to_floor": "{:.1f}",
                                                            "psd": "{:.3g}"})
        if figures_for is None or s.source in figures_for:
            from spinid.report.interactive import spectra_grid

            doc.interactive(spectra_grid(s), caption=f"PSDs of {s.source} (log-log; world "
                            "frame left, body right; the frequency axes are linked).")

