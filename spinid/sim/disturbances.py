"""External disturbances of the robustness tests (paper Sec. VI-D), as per-tick plant inputs.

* :class:`Gust`: a "1 - cos" discrete wind gust (world frame, peak ``peak_mps``) with optional
  Gauss-Markov turbulence; the plant's drag acts on the air-relative velocity.
* :class:`Push`: a sustained world-frame force on the airframe with smooth on/off ramps
  (the "sustained airframe push").
* :class:`RotorImpact`: a brief blade strike on one rotor: for ``duration_s`` the rotor delivers
  only ``efficiency`` of its thrust and drag torque while its speed is unchanged, and the
  obstacle's drag on the blade, ``strike_torque_n_m`` against the rotor's spin, acts on the
  body about z (the "cloth-strip contact with a rotating propeller").

Each disturbance is a frozen, picklable dataclass; :func:`disturbance_inputs` turns a tuple
of them into the wind, force, moment and rotor-efficiency columns of the compiled loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spinid.errors import SpinidError
from spinid.sim.noise import gauss_markov


@dataclass(frozen=True)
class Gust:
    """Wind ``w(t) = peak (1 - cos(2 pi (t - t0) / T)) / 2`` on ``[t0, t0 + T]`` [m/s, world],
    plus turbulence of standard deviation ``turbulence_mps`` (per axis, correlation time
    ``turbulence_time_s``) over the whole run."""

    start_s: float = 5.0
    duration_s: float = 1.5
    peak_mps: tuple[float, float, float] = (0.0, 6.0, 0.0)
    turbulence_mps: float = 0.0
    turbulence_time_s: float = 0.5


@dataclass(frozen=True)
class Push:
    """World force ``force_n`` [N] held on ``[t0, t0 + T]`` with cosine ramps of ``ramp_s``."""

    start_s: float = 5.0
    duration_s: float = 2.5
    force_n: tuple[float, float, float] = (3.0, 0.0, 0.0)
    ramp_s: float = 0.3


@dataclass(frozen=True)
class RotorImpact:
    """Rotor ``rotor`` (1-based) delivers ``efficiency`` of its thrust on ``[t0, t0 + T]`` and
    the strike brakes it with ``strike_torque_n_m`` [N m] (a body moment ``-d_i tau e3``)."""

    start_s: float = 5.0
    duration_s: float = 0.25
    rotor: int = 2
    efficiency: float = 0.2
    strike_torque_n_m: float = 0.01


Disturbance = Gust | Push | RotorImpact
PRESETS = ("gust", "push", "impact")


def preset(name: str, start_s: float = 5.0) -> Disturbance:
    """The CLI's named disturbances (``gust``, ``push``, ``impact``) starting at ``start_s``."""
    if name == "gust":
        return Gust(start_s=start_s)
    if name == "push":
        return Push(start_s=start_s)
    if name == "impact":
        return RotorImpact(start_s=start_s)
    raise SpinidError(f"unknown disturbance {name!r} (choose {', '.join(PRESETS)})")


def onset_s(disturbances: tuple) -> float | None:
    """Start of the earliest disturbance, or ``None``."""
    return min((d.start_s for d in disturbances), default=None)


def _window(t: np.ndarray, start: float, duration: float) -> np.ndarray:
    return (t >= start) & (t < start + duration)


def _validate(d, n_rotors: int) -> None:
    if not isinstance(d, Gust | Push | RotorImpact):
        raise SpinidError(f"not a disturbance: {d!r} (use Gust, Push or RotorImpact)")
    if d.duration_s <= 0 or d.start_s < 0:
        raise SpinidError(f"{type(d).__name__}: start_s must be >= 0 and duration_s > 0")
    if isinstance(d, RotorImpact):
        if not 1 <= d.rotor <= n_rotors:
            raise SpinidError(f"RotorImpact.rotor must be 1..{n_rotors} (got {d.rotor})")
        if not 0.0 <= d.efficiency <= 1.0:
            raise SpinidError(f"RotorImpact.efficiency must lie in [0, 1] (got {d.efficiency})")


def disturbance_inputs(disturbances: tuple, t_s: np.ndarray, spin_directions: np.ndarray,
                       rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Per-tick ``wind_w`` (n, 3), ``force_w`` (n, 3), ``moment_b`` (n, 3) and ``efficiency``
    (n, N) for the disturbances (effects add; efficiencies multiply)."""
    n, n_rotors = t_s.size, len(spin_directions)
    out = {"wind_w": np.zeros((n, 3)), "force_w": np.zeros((n, 3)),
           "moment_b": np.zeros((n, 3)), "efficiency": np.ones((n, n_rotors))}
    dt = float(t_s[1] - t_s[0]) if n > 1 else 1.0
    for d in disturbances:
        _validate(d, n_rotors)
        m = _window(t_s, d.start_s, d.duration_s)
        if isinstance(d, Gust):
            shape = 0.5 * (1.0 - np.cos(2 * math.pi * (t_s[m] - d.start_s) / d.duration_s))
            out["wind_w"][m] += shape[:, None] * np.asarray(d.peak_mps, float)
            if d.turbulence_mps > 0:
                out["wind_w"] += gauss_markov(rng, n, 3, d.turbulence_mps,
                                              d.turbulence_time_s, dt, stationary=False)
        elif isinstance(d, Push):
            tau = t_s[m] - d.start_s
            r = max(min(d.ramp_s, 0.5 * d.duration_s), 1e-9)
            up = 0.5 * (1 - np.cos(math.pi * np.clip(tau / r, 0, 1)))
            down = 0.5 * (1 - np.cos(math.pi * np.clip((d.duration_s - tau) / r, 0, 1)))
            out["force_w"][m] += (up * down)[:, None] * np.asarray(d.force_n, float)
        else:
            out["efficiency"][m, d.rotor - 1] *= d.efficiency
            out["moment_b"][m, 2] -= spin_directions[d.rotor - 1] * d.strike_torque_n_m
    return out
