"""Static thrust-stand simulation: one rotor on a load cell, swept through its speed range.

The bench test of paper Sec. IV-B calibrates ``k_t`` (``f = k_t varpi^2``) and ``kappa_tau``
(reaction torque ``tau_z,i = -d_i kappa_tau f_i``, eq. 1) with the rotor clamped on a
six-axis or thrust/torque load cell. :func:`simulate_bench` reproduces such a sweep for one
rotor of an airframe (its ``k_t``, ``kappa_tau`` and spin direction are the truth) and
:func:`write_bench_csv` writes it in the CSV format :mod:`spinid.identify.bench` reads::

    rotor_speed_radps,thrust_n,torque_n_m

The sweep is stepped: ``n_steps`` thrust levels evenly spaced in rotor speed between
``thrust_range`` (fractions of ``thrust_max_n``), flown up then down, with
``readings_per_step`` readings logged per level. Each reading carries (1-sigma, independent,
per reading; assumptions typical of a hobby-grade stand with a 5 kg thrust cell, a 0.5 N m
torque cell and an optical tachometer, not identified values):

* thrust: ``thrust_noise_n`` white + ``thrust_noise_rel`` of the reading (propeller
  vibration grows with load);
* torque: ``torque_noise_n_m`` white + ``torque_noise_rel`` of the reading;
* rotor speed: ``speed_noise_radps`` white (the truth is evaluated at the true speed).

Deterministic: same airframe, config and seed give the same rows and the same file bytes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from spinid.atomic import atomic_write_bytes
from spinid.errors import SpinidError
from spinid.limits import check_count
from spinid.model.airframe import Airframe

BENCH_COLUMNS = ("rotor_speed_radps", "thrust_n", "torque_n_m")
MAX_STEPS = 10_000       #: thrust levels per direction (a real stand logs tens)
MAX_READINGS = 1_000     #: readings per level


@dataclass(frozen=True)
class BenchConfig:
    """Sweep and load-cell noise of :func:`simulate_bench` (module docstring)."""

    rotor: int = 1                       #: 1-based rotor index of the airframe
    n_steps: int = 12                    #: thrust levels per sweep direction
    readings_per_step: int = 4           #: readings logged per level
    thrust_range: tuple[float, float] = (0.05, 0.95)   #: fractions of thrust_max_n
    thrust_noise_n: float = 0.02
    thrust_noise_rel: float = 0.005
    torque_noise_n_m: float = 3e-4
    torque_noise_rel: float = 0.005
    speed_noise_radps: float = 2.0


@dataclass(frozen=True)
class BenchTruth:
    """The coefficients a bench sweep was drawn from."""

    thrust_coefficient_n_s2: float
    torque_coefficient_m: float
    spin_direction: int
    rotor: int


def bench_truth(airframe: Airframe, rotor: int = 1) -> BenchTruth:
    """``k_t``, ``kappa_tau`` and the spin direction of rotor ``rotor`` (1-based)."""
    if not 1 <= rotor <= airframe.n_rotors:
        raise SpinidError(f"{airframe.source}: rotor must be 1..{airframe.n_rotors} "
                          f"(got {rotor})")
    if airframe.thrust_coefficient_n_s2 is None:
        raise SpinidError(f"{airframe.source}: rotors.thrust_coefficient_n_s2 is missing; a "
                          "bench simulation needs the truth k_t")
    return BenchTruth(float(airframe.thrust_coefficient_n_s2),
                      float(airframe.torque_coefficient_m),
                      int(airframe.rotor_spin_directions[rotor - 1]), rotor)


def _check(cfg: BenchConfig) -> None:
    lo, hi = cfg.thrust_range
    if not 0.0 < lo < hi <= 1.0:
        raise SpinidError(f"bench thrust range must satisfy 0 < low < high <= 1 of "
                          f"thrust_max_n (got {lo}, {hi})")
    if cfg.n_steps < 2 or cfg.readings_per_step < 1:
        raise SpinidError(f"bench needs >= 2 steps and >= 1 reading per step (got "
                          f"{cfg.n_steps}, {cfg.readings_per_step})")
    check_count(cfg.n_steps, "--steps", 2, MAX_STEPS)
    check_count(cfg.readings_per_step, "--readings", 1, MAX_READINGS)
    noise = (cfg.thrust_noise_n, cfg.thrust_noise_rel, cfg.torque_noise_n_m,
             cfg.torque_noise_rel, cfg.speed_noise_radps)
    if min(noise) < 0.0:
        raise SpinidError("bench noise levels must be >= 0")


def simulate_bench(airframe: Airframe, cfg: BenchConfig = BenchConfig(),
                   seed: int = 0) -> pd.DataFrame:
    """Readings of one stepped up-down sweep, columns :data:`BENCH_COLUMNS`.

    Returns
    -------
    pandas.DataFrame
        ``rotor_speed_radps`` (measured) [rad/s], ``thrust_n`` [N] and ``torque_n_m`` [N m]
        (the reaction ``-d kappa_tau f`` about +z of the rotor axis), in sweep order.
    """
    _check(cfg)
    truth = bench_truth(airframe, cfg.rotor)
    k_t = truth.thrust_coefficient_n_s2
    lo, hi = (np.sqrt(np.array(cfg.thrust_range) * airframe.thrust_max_n / k_t))
    levels = np.linspace(lo, hi, cfg.n_steps)
    speed = np.repeat(np.concatenate([levels, levels[::-1]]), cfg.readings_per_step)
    thrust = k_t * speed**2
    torque = -truth.spin_direction * truth.torque_coefficient_m * thrust
    w_rng, f_rng, q_rng = np.random.default_rng(seed).spawn(3)
    n = speed.size
    return pd.DataFrame({
        "rotor_speed_radps": speed + w_rng.normal(0.0, cfg.speed_noise_radps, n),
        "thrust_n": thrust + f_rng.normal(0.0, 1.0, n) * np.hypot(
            cfg.thrust_noise_n, cfg.thrust_noise_rel * thrust),
        "torque_n_m": torque + q_rng.normal(0.0, 1.0, n) * np.hypot(
            cfg.torque_noise_n_m, cfg.torque_noise_rel * np.abs(torque)),
    })


def bench_csv_text(table: pd.DataFrame, comments: tuple[str, ...] = ()) -> str:
    """The CSV text (``#`` comment lines, header, fixed-precision rows; stable bytes)."""
    lines = [f"# {c}" for c in comments] + [",".join(BENCH_COLUMNS)]
    rows = table.loc[:, list(BENCH_COLUMNS)].to_numpy(dtype=float)
    lines += [f"{w:.3f},{f:.5f},{q:.7f}" for w, f, q in rows]
    return "\n".join(lines) + "\n"


def write_bench_csv(table: pd.DataFrame, path: str | Path,
                    comments: tuple[str, ...] = ()) -> Path:
    """Write :func:`bench_csv_text` to ``path`` atomically (temporary sibling + os.replace)."""
    target = Path(path)
    if target.is_dir():
        raise SpinidError(f"{target}: is a directory; give the CSV file to write")
    if not target.parent.is_dir():
        raise SpinidError(f"{target.parent}: output directory does not exist")
    atomic_write_bytes(target, bench_csv_text(table, comments).encode("utf-8"))
    return target
