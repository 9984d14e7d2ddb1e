"""Closed-loop metrics of the paper's Table II and Sec. VI-D, computed from a flight table.

All are computed from what a log holds (the canonical table: estimated state, IMU, rotor
speeds, commands, reference), so they mean the same on simulated and real flights. A table
is a DataFrame or any mapping of column name to array (the simulator passes its columns
without building a DataFrame):

* ``e_rmse_m``: RMS of the Euclidean position error ``|p - p_ref|`` over the metric window;
* ``df_rms_n``: RMS of the Euclidean norm of the INDI correction, ``|u_INDI - u_NMPC|`` [N];
* ``u95``: 95th percentile over time of ``max_i f_i / u_max``, ``f_i = k_t varpi_i^2`` from the
  measured rotor speeds;
* ``omega_z_mean_radps``, ``omega_z_std_radps``: gyro yaw rate over the last 12 s;
* ``recovery_time_s``: after a disturbance starts, the time until ``|p - p_ref|`` is back
  within 0.15 m for good (0 if it never left, NaN if it never returns);
  ``recovery_after_peak_s`` counts from the displacement peak, ``max_displacement_m`` is the
  peak;
* ``solver_ms_*``: NMPC step wall time (median, p95, max; the first, initialising step
  excluded).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from spinid.config import SPIN_WINDOW_S
from spinid.logs import schema

RECOVERY_RADIUS_M = 0.15


def position_error(table: Mapping) -> np.ndarray:
    """``|p - p_ref|`` [m] per row."""
    return np.linalg.norm(schema.column_block(table, schema.POSITION)
                          - schema.column_block(table, schema.REFERENCE_POSITION), axis=1)


def rms(x: np.ndarray) -> float:
    """Root mean square (NaN for an empty array)."""
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def spin_statistics(table: Mapping, window_s: float = SPIN_WINDOW_S) -> tuple[float, float]:
    """Mean and standard deviation of the gyro yaw rate over the last ``window_s``."""
    t = np.asarray(table[schema.TIME])
    w = np.asarray(table[schema.ANGULAR_RATE[2]])[t >= t[-1] - window_s]
    return float(np.mean(w)), float(np.std(w))


def recovery(t: np.ndarray, err: np.ndarray, onset_s: float,
             radius_m: float = RECOVERY_RADIUS_M) -> dict[str, float]:
    """Recovery metrics after a disturbance starting at ``onset_s`` (module docstring)."""
    after = t >= onset_s
    ta, ea = t[after], err[after]
    if ta.size == 0:
        return {"recovery_time_s": float("nan"), "recovery_after_peak_s": float("nan"),
                "max_displacement_m": float("nan")}
    i_peak = int(np.argmax(ea))
    outside = np.flatnonzero(ea > radius_m)
    if outside.size == 0:
        back = onset_s
    elif outside[-1] == ea.size - 1:
        back = float("nan")
    else:
        back = float(ta[outside[-1] + 1])
    return {"recovery_time_s": back - onset_s,
            "recovery_after_peak_s": max(back - float(ta[i_peak]), 0.0) if outside.size
            else 0.0,
            "max_displacement_m": float(ea[i_peak])}


def solver_timing(timing_ms: np.ndarray) -> dict[str, float]:
    """Median, 95th percentile and maximum NMPC step time [ms] (first step excluded)."""
    t = np.asarray(timing_ms, dtype=float)[1:]
    if t.size == 0:
        return {"solver_ms_median": float("nan"), "solver_ms_p95": float("nan"),
                "solver_ms_max": float("nan")}
    return {"solver_ms_median": float(np.median(t)), "solver_ms_p95": float(np.percentile(t, 95)),
            "solver_ms_max": float(np.max(t))}


def indi_correction_rms(table: Mapping, mask: np.ndarray) -> float:
    """``Delta f_RMS`` [N]: RMS over ``mask`` rows of ``|u_INDI - u_NMPC|`` (Table II)."""
    n = schema.count_rotors(table, "thrust_cmd_")
    corr = (schema.column_block(table, schema.thrust_command(n))[mask]
            - schema.column_block(table, schema.nmpc_command(n))[mask])
    return rms(np.linalg.norm(corr, axis=1))


def thrust_utilisation_p95(table: Mapping, mask: np.ndarray, *, k_t: float,
                           u_max: float) -> float:
    """``U95``: 95th percentile over ``mask`` rows of ``max_i k_t varpi_i^2 / u_max``."""
    n = schema.count_rotors(table)
    thrust = k_t * np.square(schema.column_block(table, schema.rotor_speed(n))[mask])
    return (float(np.percentile(np.max(thrust, axis=1) / u_max, 95)) if mask.any()
            else float("nan"))


def flight_metrics(table: Mapping, *, k_t: float, u_max: float, metric_start_s: float,
                   onset_s: float | None = None) -> dict[str, float]:
    """Tracking, correction, utilisation and spin metrics of one flight table."""
    t = np.asarray(table[schema.TIME])
    err = position_error(table)
    win = t >= metric_start_s
    mean, std = spin_statistics(table)
    out = {
        "e_rmse_m": rms(err[win]),
        "e_max_m": float(np.max(err[win])) if win.any() else float("nan"),
        "df_rms_n": indi_correction_rms(table, win),
        "u95": thrust_utilisation_p95(table, win, k_t=k_t, u_max=u_max),
        "omega_z_mean_radps": mean,
        "omega_z_std_radps": std,
    }
    if onset_s is not None:
        out.update(recovery(t, err, onset_s))
    return out


def passage_metrics(table: Mapping, length_m: float, height_m: float) -> dict[str, float]:
    """Deviation from the passage centre line (``y = 0``, ``z = height``) inside the tunnel."""
    p = schema.column_block(table, schema.POSITION)
    inside = (p[:, 0] >= 0.0) & (p[:, 0] <= length_m)
    dev = np.hypot(p[inside, 1], p[inside, 2] - height_m)
    if dev.size == 0:
        return {"passage_mean_dev_m": float("nan"), "passage_max_dev_m": float("nan")}
    return {"passage_mean_dev_m": float(np.mean(dev)), "passage_max_dev_m": float(np.max(dev))}


#: measured/model spin-rate ratio beyond which the yaw-damping model is called out
SPIN_MODEL_FACTOR = 3.0


def spin_model_disagreement(measured_radps: float, model_radps: float, where: str,
                            factor: float = SPIN_MODEL_FACTOR) -> str | None:
    """A warning when a measured hover spin rate and the eq.-(3) yaw-damping model's steady
    rate differ by more than ``factor`` (either way), else None.

    Near alpha = 1 the residual yaw torque of eq. (3) vanishes, the model predicts almost no
    spin and what is measured is set by effects the model omits (noise, disturbances,
    attitude coupling); the model's Omega_z is then no guide.
    """
    m, p = abs(float(measured_radps)), abs(float(model_radps))
    if not (np.isfinite(m) and np.isfinite(p)) or max(m, p) < 1e-3:
        return None
    ratio = m / p if p > 0 else np.inf
    if 1.0 / factor <= ratio <= factor:
        return None
    times = f"{ratio:.3g}x" if np.isfinite(ratio) else "infinitely many times"
    return (f"{where}: the measured spin {m:.3g} rad/s is {times} the yaw-damping model's "
            f"{p:.3g} rad/s (eq. 3); the model does not describe this regime")
