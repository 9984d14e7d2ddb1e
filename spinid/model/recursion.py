"""First-order linear recursions ``y_k = phi y_{k-1} + x_k`` over whole arrays.

The recursion is the lower-bidiagonal system :math:`(I - \\varphi S)\\, y = x + \\varphi y_{-1} e_0`
(:math:`S` the shift). Long inputs are solved for all columns at once by LAPACK's banded
solver in :math:`O(n)`; short ones (up to :data:`LOOP_MAX_SAMPLES` values, e.g. the
simulator's Gauss-Markov noise, 9000 values in a 30 s flight) by the plain loop, which
spares simulator start-up the 0.4 s import of ``scipy.linalg``. Both perform the same
floating-point operations, ``y_k = x_k + phi y_{k-1}``, as does
``scipy.signal.lfilter([1], [1, -phi])``: the same numbers, to the last bit unless the LAPACK
build fuses the multiply-add (one rounding instead of two). Serves the discretised motor lag
of eq. (11)
(:func:`spinid.model.rhs.motor_lag_filter`) and the simulator's Gauss-Markov noise
(:mod:`spinid.sim.noise`).
"""

from __future__ import annotations

import numpy as np

LOOP_MAX_SAMPLES = 100_000
"""Inputs up to this many values run as a Python loop (about 35 ms at the limit)."""


def ar1(drive: np.ndarray, phi: float, start: np.ndarray | None = None) -> np.ndarray:
    """``y_k = phi * y_{k-1} + drive_k`` along axis 0, ``y_{-1} = start`` (zero if None)."""
    drive = np.asarray(drive, dtype=float)
    if drive.shape[0] == 0:
        return drive.copy()
    rhs = drive.copy()
    if start is not None:
        rhs[0] += phi * np.asarray(start, dtype=float).reshape(rhs.shape[1:])
    if rhs.size <= LOOP_MAX_SAMPLES:
        return _loop(rhs, float(phi))
    from scipy.linalg import solve_banded

    bands = np.ones((2, rhs.shape[0]))
    bands[1, :-1] = -phi
    return solve_banded((1, 0), bands, rhs, check_finite=False)


def _loop(rhs: np.ndarray, phi: float) -> np.ndarray:
    """Forward substitution of the bidiagonal system, one column at a time."""
    cols = rhs.reshape(rhs.shape[0], -1)
    out = np.empty_like(cols)
    for j in range(cols.shape[1]):
        y, values = 0.0, []
        for k, x in enumerate(cols[:, j].tolist()):
            y = x if k == 0 else x + phi * y
            values.append(y)
        out[:, j] = values
    return out.reshape(rhs.shape)
