"""Zero-lag smoothing differentiator used on ingest (centred Savitzky-Golay filter).

The derivative at a grid instant is that of the degree-``p`` least-squares polynomial fitted
to the ``2m + 1`` samples centred on it (Savitzky & Golay, 1964). The filter is a linear-phase
FIR whose taps are antisymmetric (first derivative) or symmetric (second), so its group delay
is exactly zero: derivatives line up with the states they differentiate, as the residuals of
the paper's "Model Parameter Identification" (``p_ddot`` in the drag residual, ``omega_dot``
in the rotational residual) and the acceleration labels of its model validation require. Its
bandwidth is reported as the frequency where the gain falls to ``1/sqrt(2)`` of an ideal
differentiator's; content above it is attenuated, not delayed. Within ``m`` samples of a
segment's ends scipy's ``mode="interp"`` differentiates the polynomial fitted to the first/last
full window (still no delay, somewhat noisier).

The window is ``max(window_s, 4 native sample periods)`` of the differentiated signal, so a
signal upsampled from a low native rate is smoothed over enough of its real samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter


@dataclass(frozen=True)
class Differentiator:
    """A centred Savitzky-Golay differentiator on a uniform grid."""

    window: int          #: odd number of samples
    polyorder: int
    rate_hz: float

    def apply(self, x: np.ndarray, deriv: int = 1, axis: int = 0) -> np.ndarray:
        """``d^deriv x / dt^deriv`` along time ``axis`` (at least ``window`` samples)."""
        return savgol_filter(x, self.window, self.polyorder, deriv=deriv,
                             delta=1.0 / self.rate_hz, axis=axis, mode="interp")

    def bandwidth_hz(self, deriv: int = 1) -> float:
        """Frequency [Hz] where the gain drops to 1/sqrt(2) of the ideal differentiator."""
        taps = savgol_coeffs(self.window, self.polyorder, deriv=deriv,
                             delta=1.0 / self.rate_hz, use="dot")
        m = self.window // 2
        f = np.linspace(1e-3, 0.5, 4000) * self.rate_hz
        lags = np.arange(-m, m + 1) / self.rate_hz
        gain = np.abs(np.exp(2j * np.pi * np.outer(f, lags)) @ taps)
        ratio = gain / (2 * np.pi * f) ** deriv
        below = np.flatnonzero(ratio < 1 / np.sqrt(2))
        return float(f[below[0]]) if below.size else float(f[-1])

    def describe(self, deriv: int = 1) -> dict:
        """JSON-ready description for the table metadata."""
        return {"method": "savitzky-golay (centred)", "window_samples": self.window,
                "window_s": self.window / self.rate_hz, "polyorder": self.polyorder,
                "deriv": deriv, "group_delay_s": 0.0,
                "bandwidth_hz": round(self.bandwidth_hz(deriv), 3)}


def make_differentiator(window_s: float, polyorder: int, rate_hz: float,
                        native_rate_hz: float) -> Differentiator:
    """Differentiator spanning ``max(window_s, 4 / native_rate_hz)`` seconds of the grid."""
    span_s = max(window_s, 4.0 / native_rate_hz) if native_rate_hz > 0 else window_s
    n = max(int(round(span_s * rate_hz)), polyorder + 2)
    if n % 2 == 0:
        n += 1
    return Differentiator(n, polyorder, rate_hz)
