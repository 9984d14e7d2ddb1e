"""The named state layout of the prediction and truth models (paper eq. (11)).

``x = [p (3), q (4), v (3), omega (3), f (N)]``: world position [m], attitude quaternion
``[w, x, y, z]`` body -> world, world velocity [m/s], body rate [rad/s] and the rotors' actual
thrusts [N] (the motor-lag state of eq. (11)). Every backend indexes states through
:data:`P`, :data:`Q`, :data:`V`, :data:`W` and :func:`F` (numpy arrays, casadi vectors, or the
columns of a ``(n, 13 + N)`` trajectory with ``x[:, Q]``).
"""

from __future__ import annotations

import numpy as np

P = slice(0, 3)          #: world position p [m]
Q = slice(3, 7)          #: attitude quaternion q = [w, x, y, z], body -> world
V = slice(7, 10)         #: world velocity v [m/s]
W = slice(10, 13)        #: body angular rate omega [rad/s]
RIGID = slice(0, 13)     #: the rigid-body part [p, q, v, omega]
YAW_RATE = 12            #: index of omega_z [rad/s]
N_RIGID = 13


def F(n_rotors: int) -> slice:  # noqa: N802 - the paper's symbol
    """Rotor thrusts f [N] (the motor-lag state of eq. (11))."""
    return slice(N_RIGID, N_RIGID + n_rotors)


def state_size(n_rotors: int) -> int:
    """``13 + N``: p, q, v, omega and one thrust per rotor."""
    return N_RIGID + n_rotors


def hover_state(position_m, thrusts_n, spin_radps: float = 0.0) -> np.ndarray:
    """Level state at rest at ``position_m`` with rotor thrusts ``thrusts_n`` and yaw rate
    ``spin_radps``."""
    thrusts_n = np.asarray(thrusts_n, dtype=float)
    x = np.zeros(state_size(thrusts_n.size))
    x[P] = position_m
    x[Q] = (1.0, 0.0, 0.0, 0.0)
    x[YAW_RATE] = spin_radps
    x[F(thrusts_n.size)] = thrusts_n
    return x
