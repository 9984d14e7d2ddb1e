"""Seeded sensor errors: IMU, rotor-speed telemetry and a LiDAR-inertial state estimate.

All errors are drawn up front from a :class:`numpy.random.Generator` (one independent child
stream per sensor, so adding a sensor never changes another's draws) and added to the truth
inside the compiled loop (IMU, rotor speeds) or at each NMPC tick (odometry):

* **gyro / accelerometer** (inner-loop rate): white noise plus a bias = constant offset drawn
  once + a random walk;
* **rotor speeds** (inner-loop rate): white noise [rad/s];
* **odometry** (NMPC rate, like FAST-LIVO2 + EKF, IMU-propagated so only a processing step
  behind): the truth delayed by ``odom_latency_s`` (default 4 ms; the runner can give the
  attitude and body rate their own latency) plus white noise on
  position, velocity, attitude (small rotation vector) and body rate, and a
  first-order Gauss-Markov position error (the slow drift of a LiDAR-inertial estimate).

Defaults are typical of a BMI088-class IMU, ESC telemetry and a LiDAR-inertial estimator;
they are assumptions, stated here, not identified values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spinid.errors import SpinidError
from spinid.model.rotations import quat_normalize
from spinid.sim.noise import gauss_markov


@dataclass(frozen=True)
class SensorConfig:
    """Noise levels (1-sigma, per sample unless a density is stated) and the estimator latency."""

    gyro_noise_radps: float = 0.005
    gyro_bias_radps: float = 0.003
    gyro_bias_walk_radps_sqrt_s: float = 2e-4
    accel_noise_mps2: float = 0.08
    accel_bias_mps2: float = 0.03
    accel_bias_walk_mps2_sqrt_s: float = 1e-3
    rotor_speed_noise_radps: float = 4.0
    odom_latency_s: float = 0.004
    odom_position_noise_m: float = 0.002
    odom_position_drift_m: float = 0.004
    odom_position_drift_time_s: float = 2.0
    odom_velocity_noise_mps: float = 0.015
    odom_attitude_noise_rad: float = 0.003
    odom_rate_noise_radps: float = 0.01

    def latency_ticks(self, tick_hz: float) -> int:
        """Odometry latency as a whole number of inner-loop ticks."""
        return latency_ticks(self.odom_latency_s, tick_hz)


def latency_ticks(latency_s: float, tick_hz: float) -> int:
    """A latency [s] as a whole number of inner-loop ticks (error off the tick grid)."""
    ticks = latency_s * tick_hz
    if latency_s < 0 or abs(ticks - round(ticks)) > 1e-6:
        raise SpinidError(f"odometry latency {latency_s} s must be a non-negative "
                          f"multiple of the inner-loop period {1e3 / tick_hz:g} ms")
    return int(round(ticks))


def _walk(rng: np.random.Generator, n: int, dims: int, offset: float, density: float,
          dt: float) -> np.ndarray:
    start = rng.normal(0.0, offset, dims)
    steps = rng.normal(0.0, density * math.sqrt(dt), (n, dims))
    return start + np.cumsum(steps, axis=0)


def imu_errors(cfg: SensorConfig, n: int, dt: float,
               rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Gyro [rad/s] and accelerometer [m/s^2] errors, each ``(n, 3)``: bias + white noise."""
    g_rng, a_rng = rng.spawn(2)
    gyro = (_walk(g_rng, n, 3, cfg.gyro_bias_radps, cfg.gyro_bias_walk_radps_sqrt_s, dt)
            + g_rng.normal(0.0, cfg.gyro_noise_radps, (n, 3)))
    accel = (_walk(a_rng, n, 3, cfg.accel_bias_mps2, cfg.accel_bias_walk_mps2_sqrt_s, dt)
             + a_rng.normal(0.0, cfg.accel_noise_mps2, (n, 3)))
    return gyro, accel


def rotor_speed_errors(cfg: SensorConfig, n: int, n_rotors: int,
                       rng: np.random.Generator) -> np.ndarray:
    """Rotor-speed measurement noise ``(n, N)`` [rad/s]."""
    return rng.normal(0.0, cfg.rotor_speed_noise_radps, (n, n_rotors))


@dataclass(frozen=True)
class OdometryErrors:
    """Per-sample odometry errors ``(n, .)`` of :func:`odometry_errors`."""

    position_m: np.ndarray
    velocity_mps: np.ndarray
    attitude_quat: np.ndarray
    rate_radps: np.ndarray


def odometry_errors(cfg: SensorConfig, n: int, dt: float,
                    rng: np.random.Generator) -> OdometryErrors:
    """Odometry errors at the NMPC rate: white + Gauss-Markov position, white velocity, attitude
    (as error quaternions) and body rate."""
    p_rng, v_rng, q_rng, w_rng = rng.spawn(4)
    drift = gauss_markov(p_rng, n, 3, cfg.odom_position_drift_m,
                         cfg.odom_position_drift_time_s, dt)
    position = drift + p_rng.normal(0.0, cfg.odom_position_noise_m, (n, 3))
    rot = q_rng.normal(0.0, cfg.odom_attitude_noise_rad, (n, 3))
    dq = quat_normalize(np.column_stack([np.ones(n), 0.5 * rot]))
    return OdometryErrors(position, v_rng.normal(0.0, cfg.odom_velocity_noise_mps, (n, 3)), dq,
                          w_rng.normal(0.0, cfg.odom_rate_noise_radps, (n, 3)))
