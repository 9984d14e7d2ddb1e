"""First-order linear recursions ``y_k = phi y_{k-1} + x_k`` over whole arrays.

The recursion is the lower-bidiagonal system :math:`(I - \\varphi S)\\, y = x + \\varphi y_{-1} e_0`
(:math:`S` the shift), solved for all columns at once by LAPACK's banded solver in
:math:`O(n)`: the same floating-point operations as the loop (bit-identical to
``scipy.signal.lfilter([1], [1, -phi])``), without a Python loop and without importing
scipy.signal. Serves the discretised motor lag of eq. (11) (:func:`spinid.model.rhs.
motor_lag_filter`) and the simulator's Gauss-Markov noise (:mod:`spinid.sim.noise`).
"""

from __future__ import annotations

import numpy as np


def ar1(drive: np.ndarray, phi: float, start: np.ndarray | None = None) -> np.ndarray:
    """``y_k = phi * y_{k-1} + drive_k`` along axis 0, ``y_{-1} = start`` (zero if None)."""
    from scipy.linalg import solve_banded

    drive = np.asarray(drive, dtype=float)
    if drive.shape[0] == 0:
        return drive.copy()
    rhs = drive.copy()
    if start is not None:
        rhs[0] += phi * np.asarray(start, dtype=float).reshape(rhs.shape[1:])
    bands = np.ones((2, rhs.shape[0]))
    bands[1, :-1] = -phi
    return solve_banded((1, 0), bands, rhs, check_finite=False)
