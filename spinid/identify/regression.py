"""Linear least squares with honest uncertainty for autocorrelated flight residuals.

Every flight fit in :mod:`spinid.identify` is linear in its coefficients,
``Y = X B + E`` (eqs. 9 and 10 with the models of eqs. 5 and 8). Flight residuals are
autocorrelated (filtered derivatives, gusts, unmodelled dynamics at 100-400 Hz), so the
i.i.d. textbook covariance gives intervals far too narrow. Two estimators are offered and
every result says which one it used:

* ``"hac"`` (default): Newey-West sandwich covariance with the Bartlett kernel and a
  *fixed-b* bandwidth ``L = b n`` per segment (``b = 0.1``), with the Kiefer-Vogelsang (2005)
  fixed-b critical value (2.26 instead of 1.96 at ``b = 0.1``) for the 95 % intervals.
  Flight residuals mix a large, quickly decorrelating part (differentiated sensor noise,
  whose long-run variance is ~0) with a small persistent one (gusts, unmodelled dynamics)
  that carries the long-run variance; plug-in bandwidths (Andrews' AR(1) rule) read the
  first and choose a few lags, which gave ~70 % coverage of nominal-95 % intervals in the
  simulate-and-recover study, while fixed-b intervals cover at about their nominal rate.
* ``"bootstrap"``: moving-block bootstrap (Kunsch 1989) with blocks of the same length
  ``b n`` that never straddle a segment boundary; its variance is asymptotically the
  Bartlett HAC's with that bandwidth, so the same fixed-b critical value is used. Huber
  replicates take 5 IRLS steps from the full-sample estimate (a few-step M-estimator has
  the same limit distribution as the fully iterated one).

Autocovariances never cross a segment boundary (separate logs/segments are independent).
Optional Huber loss (iteratively reweighted least squares, MAD scale, ``k = 1.345``; the
sandwich then uses the final weights) and lower bounds on coefficients (sign constraints,
solved with cvxpy; the covariance ignores the bounds, which the description states).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from spinid.identify.options import LOSSES, UNCERTAINTIES, check_choice

#: default fixed-b bandwidth fraction ``b = L / n``
BANDWIDTH_FRACTION = 0.1


@dataclass(frozen=True)
class LinearFit:
    """Result of :func:`fit_linear` for ``Y (n, k) = X (n, p) @ coef (p, k) + E``.

    Attributes
    ----------
    coef : (p, k) array
    cov : (k, p, p) array
        Covariance of each output column's coefficients.
    residual : (n, k) array
    uncertainty : str
        How ``cov`` was obtained (method, bandwidth/blocks, loss), for the report.
    bandwidth : int
        Largest HAC lag truncation / bootstrap block length used [samples].
    critical_value : float
        Multiplier of the standard error for the two-sided 95 % interval.
    n : int
        Samples used.
    """

    coef: np.ndarray
    cov: np.ndarray
    residual: np.ndarray
    uncertainty: str
    bandwidth: int
    critical_value: float
    n: int

    @property
    def stderr(self) -> np.ndarray:
        """Standard errors, shape ``(p, k)``."""
        return np.sqrt(np.maximum(np.diagonal(self.cov, axis1=1, axis2=2), 0.0)).T

    def ci95(self) -> tuple[np.ndarray, np.ndarray]:
        """95 % intervals ``(low, high)``, each ``(p, k)``."""
        half = self.critical_value * self.stderr
        return self.coef - half, self.coef + half


def fixed_b_critical_value(b: float) -> float:
    """Two-sided 95 % critical value of a Bartlett-kernel HAC t-statistic with bandwidth
    ``L = b n`` under fixed-b asymptotics (Kiefer & Vogelsang 2005):
    ``1.96 + 2.9694 b + 0.4160 b^2 - 0.5324 b^3`` (2.26 at ``b = 0.1``; agrees with a
    simulation of the limiting distribution to +-0.01)."""
    return 1.959963984540054 + 2.9694 * b + 0.4160 * b * b - 0.5324 * b**3


def segment_slices(segments: np.ndarray | None, n: int) -> list[slice]:
    """Contiguous runs of equal segment id (rows are assumed ordered in time)."""
    if segments is None or n == 0:
        return [slice(0, n)]
    seg = np.asarray(segments)
    edges = np.flatnonzero(seg[1:] != seg[:-1]) + 1
    bounds = np.concatenate([[0], edges, [n]])
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


def segment_lags(slices: list[slice], fraction: float) -> list[int]:
    """Bartlett bandwidth ``L = fraction * n_segment`` (at least 1) of every segment."""
    return [max(1, int(fraction * (sl.stop - sl.start))) for sl in slices]


def hac_meat(scores: np.ndarray, slices: list[slice], lags: list[int]) -> np.ndarray:
    """Bartlett-kernel long-run covariance ``G_0 + sum_l w_l (G_l + G_l')`` of the score rows,
    ``w_l = 1 - l / (L + 1)``, summed over segments (segment ``k`` truncated at ``lags[k]``).
    The lagged cross-covariances come from FFTs per segment, one score column at a time, so
    the temporary memory is ``O(m p)`` for a segment of ``m`` rows (not ``O(m p^2)``)."""
    p = scores.shape[1]
    meat = np.zeros((p, p))
    for sl, L in zip(slices, lags, strict=True):
        u = scores[sl]
        m = u.shape[0]
        L = min(L, m - 1)
        if L < 1:
            meat += u.T @ u
            continue
        n_fft = 1 << (2 * m - 1).bit_length()    # >= 2 m (no circular wrap), a fast length
        U = np.fft.rfft(u, n_fft, axis=0)
        w = 1.0 - np.arange(1, L + 1) / (L + 1.0)
        for a in range(p):
            # row a of every G_l: G_l[a, b] = sum_t u[t + l, a] u[t, b], l = 0..L
            row = np.fft.irfft(U[:, a, None] * np.conj(U), n_fft, axis=0)[: L + 1]
            lagged = w @ row[1:]
            meat[a] += row[0] + lagged
            meat[:, a] += lagged
    return meat


def _solve(X: np.ndarray, y: np.ndarray, w: np.ndarray, lower: np.ndarray | None) -> np.ndarray:
    """Weighted least squares, optionally with lower bounds (cvxpy). Unconstrained problems
    use the normal equations of the column-scaled regressors (fast for many refits)."""
    scale = np.sqrt(np.mean(w[:, None] * X * X, axis=0))
    scale[scale == 0] = 1.0
    Xs = X / scale
    if lower is None or not np.any(np.isfinite(lower)):
        A = Xs.T @ (w[:, None] * Xs)
        rhs = Xs.T @ (w * y)
        try:
            return np.linalg.solve(A, rhs) / scale
        except np.linalg.LinAlgError:
            sw = np.sqrt(w)
            return np.linalg.lstsq(Xs * sw[:, None], y * sw, rcond=None)[0] / scale
    import cvxpy as cp

    sw = np.sqrt(w)
    b = cp.Variable(X.shape[1])
    cons = [b[i] >= lower[i] * scale[i] for i in range(X.shape[1]) if np.isfinite(lower[i])]
    prob = cp.Problem(cp.Minimize(cp.sum_squares((Xs * sw[:, None]) @ b - y * sw)), cons)
    prob.solve(solver=cp.CLARABEL)
    if b.value is None:
        raise RuntimeError(f"constrained least squares failed ({prob.status})")
    return np.asarray(b.value) / scale


def _fit_column(X, y, loss: str, huber_k: float, lower, start=None, max_iter: int = 100
                ) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients and final IRLS weights for one output column (``start``: initial
    coefficients for the Huber iterations, e.g. the full-sample fit in a bootstrap)."""
    w = np.ones(X.shape[0])
    if loss == "ols":
        return _solve(X, y, w, lower), w
    b = _solve(X, y, w, lower) if start is None else start
    for _ in range(max_iter):
        r = y - X @ b
        s = 1.4826 * np.median(np.abs(r - np.median(r))) or 1.0
        a = np.abs(r) / (huber_k * s)
        w = np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12))
        b_new = _solve(X, y, w, lower)
        step = np.max(np.abs(b_new - b) / (np.abs(b_new) + 1e-12 * np.max(np.abs(b_new))
                                            + 1e-300))
        b = b_new
        if step < 1e-7:
            break
    return b, w


def _block_indices(rng: np.random.Generator, slices: list[slice], lags: list[int], n: int):
    """Row indices of one moving-block resample (blocks stay inside their segment)."""
    starts, lens = [], []
    for sl, L in zip(slices, lags, strict=True):
        size = min(L, sl.stop - sl.start)
        s = np.arange(sl.start, sl.stop - size + 1)
        starts.append(s)
        lens.append(np.full(s.size, size))
    starts, lens = np.concatenate(starts), np.concatenate(lens)
    out, total = [], 0
    while total < n:
        k = rng.integers(starts.size)
        out.append(np.arange(starts[k], starts[k] + lens[k]))
        total += lens[k]
    return np.concatenate(out)[:n]


def fit_linear(X: np.ndarray, Y: np.ndarray, *, segments: np.ndarray | None = None,
               loss: str = "ols", huber_k: float = 1.345, uncertainty: str = "hac",
               lower: np.ndarray | None = None, bandwidth_fraction: float = BANDWIDTH_FRACTION,
               n_boot: int = 200, seed: int = 0) -> LinearFit:
    """Fit ``Y = X coef`` column by column with HAC or block-bootstrap covariance.

    Parameters
    ----------
    X : (n, p) array
    Y : (n, k) or (n,) array
    segments : (n,) int array, optional
        Segment id per row (rows time-ordered within a segment); autocorrelation is only
        summed within a segment.
    loss : {"ols", "huber"}
    uncertainty : {"hac", "bootstrap"}
    lower : (p, k) array, optional
        Lower bounds (``-inf`` = free), e.g. zeros for non-negative drag.
    bandwidth_fraction : float
        Fixed-b ``b``: HAC bandwidth / bootstrap block length as a fraction of each segment.
    n_boot, seed
        Bootstrap replications and the seed of its generator (deterministic).
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    Y = Y[:, None] if Y.ndim == 1 else Y
    check_choice("loss", loss, LOSSES)
    check_choice("uncertainty", uncertainty, UNCERTAINTIES)
    n, p = X.shape
    k = Y.shape[1]
    low = None if lower is None else np.asarray(lower, dtype=float).reshape(p, k)
    slices = segment_slices(segments, n)
    lags = segment_lags(slices, bandwidth_fraction)
    coef = np.empty((p, k))
    weights = np.empty((n, k))
    for j in range(k):
        coef[:, j], weights[:, j] = _fit_column(X, Y[:, j], loss, huber_k,
                                                None if low is None else low[:, j])
    resid = Y - X @ coef

    cov = np.empty((k, p, p))
    if uncertainty == "hac":
        for j in range(k):
            bread = np.linalg.pinv((X * weights[:, j][:, None]).T @ X)
            scores = X * (weights[:, j] * resid[:, j])[:, None]
            cov[j] = bread @ hac_meat(scores, slices, lags) @ bread
        how = (f"HAC (Newey-West, Bartlett kernel, fixed-b bandwidth {bandwidth_fraction:g} x "
               f"segment = up to {max(lags)} lags; Kiefer-Vogelsang 95 % critical value)")
    else:
        rng = np.random.default_rng(seed)
        reps = np.empty((n_boot, p, k))
        for r in range(n_boot):
            idx = _block_indices(rng, slices, lags, n)
            for j in range(k):
                reps[r, :, j] = _fit_column(X[idx], Y[idx, j], loss, huber_k,
                                            None if low is None else low[:, j],
                                            start=coef[:, j], max_iter=5)[0]
        for j in range(k):
            cov[j] = np.atleast_2d(np.cov(reps[:, :, j], rowvar=False))
        how = (f"moving-block bootstrap ({n_boot} replications, blocks of "
               f"{bandwidth_fraction:g} x segment = up to {max(lags)} samples; fixed-b 95 % "
               "critical value)")
    if loss == "huber":
        how += f", Huber loss (k={huber_k:g}, IRLS)"
        if uncertainty == "bootstrap":
            how += " (replicates: 5 IRLS steps from the full-sample fit)"
    if low is not None and np.any(np.isfinite(low)):
        how += ", sign-constrained (cvxpy; covariance ignores the bounds)"
    return LinearFit(coef=coef, cov=cov, residual=resid, uncertainty=how, bandwidth=max(lags),
                     critical_value=fixed_b_critical_value(bandwidth_fraction), n=n)


def lowpass(x: np.ndarray, data, cutoff_hz: float) -> np.ndarray:
    """Zero-phase 2nd-order Butterworth low-pass of ``x`` (n, ...) within each segment of
    ``data`` (a :class:`~spinid.identify.data.FlightData`; segments too short to filter are
    left as they are). A linear relation between filtered series survives a common linear
    filter, so regressions may be pre-filtered with it."""
    out = np.array(x, dtype=float, copy=True)
    for sl in segment_slices(data.segment, data.n):
        t = data.t[sl]
        if t.size < 16:
            continue
        fs = 1.0 / float(np.median(np.diff(t)))
        if cutoff_hz >= 0.5 * fs:
            continue
        sos = butter(2, cutoff_hz, fs=fs, output="sos")
        out[sl] = sosfiltfilt(sos, out[sl], axis=0)
    return out
