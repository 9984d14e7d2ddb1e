"""First-order Gauss-Markov noise: odometry drift, gyro bias walk, turbulence.

A first-order Gauss-Markov process of standard deviation :math:`\\sigma` and correlation time
:math:`\\tau`, sampled every :math:`\\Delta t`, is the AR(1) recursion

.. math:: y_k = \\varphi\\, y_{k-1} + w_k, \\qquad \\varphi = e^{-\\Delta t/\\tau},\\quad
          w_k \\sim \\mathcal N(0, \\sigma^2 (1 - \\varphi^2)),

stationary when :math:`y_{-1} \\sim \\mathcal N(0, \\sigma^2)`. The recursion is the
lower-bidiagonal system :math:`(I - \\varphi S)\\, y = w + \\varphi y_{-1} e_0` (:math:`S` the
shift), solved for all columns at once by LAPACK's banded solver in :math:`O(n)`: the same
floating-point operations as the recursion, without a Python loop.
"""

from __future__ import annotations

import math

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


def gauss_markov(rng: np.random.Generator, n: int, dims: int, sigma: float, tau_s: float,
                 dt_s: float, *, stationary: bool = True) -> np.ndarray:
    """``(n, dims)`` samples of a first-order Gauss-Markov process (module docstring).

    Draws the ``n`` driving samples, then (``stationary``) the start ``y_{-1}`` from the
    stationary law; without ``stationary`` the process starts at zero.
    """
    phi = math.exp(-dt_s / tau_s)
    drive = rng.normal(0.0, sigma * math.sqrt(1 - phi**2), (n, dims))
    start = rng.normal(0.0, sigma, (1, dims)) if stationary else None
    return ar1(drive, phi, start)
