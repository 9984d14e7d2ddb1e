"""Differentiators as strategy objects (after pysindy's ``differentiation``): ingest and the
estimators that need ``omega_dot`` are handed one.

:class:`Differentiator` is the small base: ``apply(x, rate_hz, deriv)`` on a uniform grid,
``deriv=0`` being the *matched smoother* (the same filter without differentiating, so the
other terms of an equation-error regression get the derivative's bandwidth), and
:meth:`~Differentiator.per_segment` over the gap-free runs of a table. Two strategies:
:class:`SavitzkyGolay` (the default everywhere) and :class:`FiniteDifference`.

Savitzky-Golay (centred):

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

On ingest the window is ``max(window_s, 4 native sample periods)`` of the differentiated
signal (:func:`make_differentiator`), so a signal upsampled from a low native rate is smoothed
over enough of its real samples.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

#: default Savitzky-Golay window [s] and polynomial order (ingest and estimators)
WINDOW_S = 0.05
POLYORDER = 3


class Differentiator(ABC):
    """A zero-lag differentiator on a uniform grid and its matched smoother."""

    @abstractmethod
    def window(self, rate_hz: float) -> int:
        """Samples the filter spans at ``rate_hz`` (the shortest run it applies to)."""

    @abstractmethod
    def apply(self, x: np.ndarray, rate_hz: float, deriv: int = 1, axis: int = 0) -> np.ndarray:
        """``d^deriv x / dt^deriv`` along time ``axis``; ``deriv=0``: the matched smoother."""

    @abstractmethod
    def summary(self, rate_hz: float) -> str:
        """One phrase naming the filter at ``rate_hz`` (notes)."""

    def describe(self, rate_hz: float, deriv: int = 1) -> dict:
        """JSON-ready description (table metadata, reports)."""
        n = self.window(rate_hz)
        return {"method": self.method, "window_samples": n, "window_s": n / rate_hz,
                "deriv": deriv, "group_delay_s": 0.0}

    def per_segment(self, x: np.ndarray, t: np.ndarray, segment: np.ndarray,
                    deriv: int = 1, *, overwrite: bool = False) -> np.ndarray:
        """:meth:`apply` along the first axis within each run of finite rows of a segment,
        at the run's median sample rate. Runs not longer than :meth:`window` stay raw
        (smoother) or NaN (derivative). ``overwrite``: filter ``x`` (a writeable float
        array the caller gives up) in place instead of a copy of it."""
        out = x if overwrite else np.array(x, dtype=float, copy=True)
        finite = np.all(np.isfinite(out.reshape(out.shape[0], -1)), axis=1)
        runs = np.where(finite, segment, -1)
        edges = np.flatnonzero(np.diff(runs)) + 1
        for a, b in zip(np.r_[0, edges], np.r_[edges, runs.size], strict=True):
            if not finite[a]:
                continue
            if b - a > 1:
                rate = 1.0 / float(np.median(np.diff(t[a:b])))
                if b - a > self.window(rate):
                    out[a:b] = self.apply(out[a:b], rate, deriv, axis=0)
                    continue
            if deriv:
                out[a:b] = np.nan
        return out


@dataclass(frozen=True)
class SavitzkyGolay(Differentiator):
    """Centred Savitzky-Golay differentiator spanning ``window_s`` seconds (module docstring)."""

    window_s: float = WINDOW_S
    polyorder: int = POLYORDER
    method = "savitzky-golay (centred)"

    def window(self, rate_hz: float) -> int:
        """``round(window_s * rate)`` samples, at least ``polyorder + 2``, odd."""
        n = max(int(round(self.window_s * rate_hz)), self.polyorder + 2)
        return n + 1 if n % 2 == 0 else n

    def apply(self, x: np.ndarray, rate_hz: float, deriv: int = 1, axis: int = 0) -> np.ndarray:
        """``d^deriv x / dt^deriv`` (at least :meth:`window` samples along ``axis``)."""
        from scipy.signal import savgol_filter  # scipy.signal only when filtering

        return savgol_filter(x, self.window(rate_hz), self.polyorder, deriv=deriv,
                             delta=1.0 / rate_hz, axis=axis, mode="interp")

    def summary(self, rate_hz: float) -> str:
        """``Savitzky-Golay filter (25 samples, order 3)``."""
        return f"Savitzky-Golay filter ({self.window(rate_hz)} samples, order {self.polyorder})"

    def bandwidth_hz(self, rate_hz: float, deriv: int = 1) -> float:
        """Frequency [Hz] where the gain drops to 1/sqrt(2) of the ideal differentiator."""
        from scipy.signal import savgol_coeffs

        n = self.window(rate_hz)
        taps = savgol_coeffs(n, self.polyorder, deriv=deriv, delta=1.0 / rate_hz, use="dot")
        m = n // 2
        f = np.linspace(1e-3, 0.5, 4000) * rate_hz
        lags = np.arange(-m, m + 1) / rate_hz
        gain = np.abs(np.exp(2j * np.pi * np.outer(f, lags)) @ taps)
        ratio = gain / (2 * np.pi * f) ** deriv
        below = np.flatnonzero(ratio < 1 / np.sqrt(2))
        return float(f[below[0]]) if below.size else float(f[-1])

    def describe(self, rate_hz: float, deriv: int = 1) -> dict:
        """:meth:`Differentiator.describe` plus the order and the bandwidth."""
        return {**super().describe(rate_hz, deriv), "polyorder": self.polyorder,
                "bandwidth_hz": round(self.bandwidth_hz(rate_hz, deriv), 3)}


@dataclass(frozen=True)
class FiniteDifference(Differentiator):
    """Second-order central differences (one-sided at the ends, :func:`numpy.gradient`); no
    smoothing, so its matched smoother is the identity."""

    method = "central differences"

    def window(self, rate_hz: float) -> int:
        """Three samples."""
        return 3

    def summary(self, rate_hz: float) -> str:
        """``central differences (no smoothing)``."""
        return "central differences (no smoothing)"

    def apply(self, x: np.ndarray, rate_hz: float, deriv: int = 1, axis: int = 0) -> np.ndarray:
        """``d^deriv x / dt^deriv`` by ``deriv`` repeated central differences."""
        out = np.array(x, dtype=float, copy=True)
        for _ in range(deriv):
            out = np.gradient(out, 1.0 / rate_hz, axis=axis, edge_order=2)
        return out


#: the default differentiator of the fit (ingest widens its window per signal)
DEFAULT_DIFFERENTIATOR = SavitzkyGolay()


def make_differentiator(window_s: float, polyorder: int, native_rate_hz: float
                        ) -> SavitzkyGolay:
    """The ingest differentiator of a signal: :class:`SavitzkyGolay` spanning
    ``max(window_s, 4 / native_rate_hz)`` seconds."""
    span_s = max(window_s, 4.0 / native_rate_hz) if native_rate_hz > 0 else window_s
    return SavitzkyGolay(span_s, polyorder)
