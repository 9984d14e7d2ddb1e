"""Motor command -> rotor thrust: the PX4 thrust curve and the PWM normalisation.

Logs of autopilots such as PX4 often carry motor commands but no rotor speeds. PX4 models
the static thrust of a rotor driven by the normalised output ``u`` in [0, 1] as

    f = f_max ((1 - a) u + a u^2),        a = THR_MDL_FAC in [0, 1],

(``a = 0``: thrust linear in the command, ``a = 1``: quadratic, i.e. ``u`` proportional to
rotor speed). A pulse-width output is normalised by the channel's range,
``u = (pwm - PWM_MIN) / (PWM_MAX - PWM_MIN)``. The rotor follows the thrust command with the
first-order lag of eq. (11) (``tau_m``), applied by the caller.
"""

from __future__ import annotations

import numpy as np


def normalise_pwm(pwm_us: np.ndarray, pwm_min_us: np.ndarray, pwm_max_us: np.ndarray
                  ) -> np.ndarray:
    """``u = (pwm - PWM_MIN) / (PWM_MAX - PWM_MIN)`` per channel (columns), clipped to
    [0, 1] (outputs below PWM_MIN are disarmed/idle pulses)."""
    lo = np.asarray(pwm_min_us, dtype=float)
    hi = np.asarray(pwm_max_us, dtype=float)
    return np.clip((np.asarray(pwm_us, dtype=float) - lo) / (hi - lo), 0.0, 1.0)


def thrust_curve(u: np.ndarray, factor: float) -> np.ndarray:
    """Relative thrust ``(1 - a) u + a u^2`` of the normalised command ``u`` (PX4's
    THR_MDL_FAC model, ``a = factor``); negative commands (reversible motors) give 0."""
    u = np.clip(np.asarray(u, dtype=float), 0.0, None)
    return (1.0 - factor) * u + factor * u**2


def command_thrusts(u: np.ndarray, factor: float, max_thrust_n: float) -> np.ndarray:
    """Static rotor thrusts [N] ``f_max * thrust_curve(u, a)`` of the commands ``u``."""
    return max_thrust_n * thrust_curve(u, factor)
