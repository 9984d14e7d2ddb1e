"""First-order Gauss-Markov noise: odometry drift, gyro bias walk, turbulence.

A first-order Gauss-Markov process of standard deviation :math:`\\sigma` and correlation time
:math:`\\tau`, sampled every :math:`\\Delta t`, is the AR(1) recursion

.. math:: y_k = \\varphi\\, y_{k-1} + w_k, \\qquad \\varphi = e^{-\\Delta t/\\tau},\\quad
          w_k \\sim \\mathcal N(0, \\sigma^2 (1 - \\varphi^2)),

stationary when :math:`y_{-1} \\sim \\mathcal N(0, \\sigma^2)`, evaluated by
:func:`spinid.model.recursion.ar1`.

:func:`named_stream` gives every random mechanism its own generator by name, so adding one
never shifts the draws of another.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from spinid.model.recursion import ar1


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


#: the runner's streams, in the order of ``SeedSequence(seed).spawn``; a named stream of
#: another name is keyed by its name's hash (>= 2**32, never one of these)
STREAMS = ("imu", "rotor_speed", "odometry", "disturbance", "attitude", "rotor_thrust")


def named_stream(seed: int, name: str) -> np.random.Generator:
    """The generator of stream ``name`` of a run seeded ``seed``: the ``i``-th child of
    ``SeedSequence(seed)`` for the ``i``-th of :data:`STREAMS`, else the child keyed by
    ``2**32 +`` the first 4 bytes of the name's SHA-256 (stable across runs and platforms)."""
    key = (STREAMS.index(name) if name in STREAMS
           else 2**32 + int.from_bytes(hashlib.sha256(name.encode()).digest()[:4], "big"))
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,)))
